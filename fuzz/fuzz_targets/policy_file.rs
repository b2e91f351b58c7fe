//! A policy.safetensors, as `maddpg eval --run` and the policy node's `weights_file` read it.
#![no_main]
libfuzzer_sys::fuzz_target!(|bytes: &[u8]| maddpg_learn::untrusted::policy_file(bytes));
