//! A DDS sample's bytes, as every message type the nodes read.
#![no_main]
libfuzzer_sys::fuzz_target!(|bytes: &[u8]| maddpg_nodes::untrusted::message(bytes));
