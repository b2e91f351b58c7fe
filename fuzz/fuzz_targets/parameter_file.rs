//! A parameter file, as `maddpg train --config` and every node's `--params-file` read it.
#![no_main]
libfuzzer_sys::fuzz_target!(|bytes: &[u8]| {
    maddpg_learn::untrusted::parameter_file(bytes);
    maddpg_nodes::untrusted::node_parameter_file(bytes);
});
