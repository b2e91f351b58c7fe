//! A checkpoint.json, as `--resume` and the trainer node's `resume` read it.
#![no_main]
libfuzzer_sys::fuzz_target!(|bytes: &[u8]| maddpg_learn::untrusted::checkpoint(bytes));
