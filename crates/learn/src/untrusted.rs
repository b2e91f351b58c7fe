//! Entry points for fuzzers: each takes the bytes of a file from outside and checks them
//! as `maddpg train`, `--resume` and `maddpg eval --run` would, keeping nothing. None may
//! panic, hang or allocate more than the bytes justify. `fuzz/` drives them with
//! libFuzzer; the test suite replays the seed corpus `fuzz/corpus/` through them.

use std::collections::BTreeMap;
use std::path::Path;

use crate::policy_file::policy_set_from_bytes;
use crate::run::{check_compatible, checkpoint_from_bytes};
use crate::settings::{TrainParams, parse_ros_params, resolve_values};
use crate::train::Learning;
use maddpg_world::GameName;

/// A parameter file, as `maddpg train --config` reads it for the trainer.
pub fn parameter_file(bytes: &[u8]) {
    for node in ["trainer", "uav/policy"] {
        let Ok(values) = parse_ros_params(bytes, "fuzz.yaml", node) else {
            continue;
        };
        if let Ok(params) = resolve_values(&values, "fuzz.yaml", &BTreeMap::new()) {
            let _ = params.validate();
        }
    }
}

/// A checkpoint, as `--resume` reads it: loaded, checked, then resumed and asked for an
/// action from every agent.
pub fn checkpoint(bytes: &[u8]) {
    let file = Path::new("checkpoint.json");
    let Ok(ck) = checkpoint_from_bytes(bytes, file) else {
        return;
    };
    // `--resume` checks the checkpoint against the run's settings: here each game's.
    for game in [GameName::RangerPoacherUav, GameName::Simple] {
        let _ = check_compatible(&ck, &TrainParams::for_game(game), file);
    }
    if ck.params.validate().is_err() {
        return;
    }
    let dims = ck.obs_dims.clone();
    let Ok(mut learning) =
        Learning::resume(ck.params, ck.learner, ck.log, ck.shaped_log, ck.train_step)
    else {
        return;
    };
    if let Some(selection) = ck.selection {
        let _ = learning.restore_selection(selection);
    }
    for (i, d) in dims.iter().enumerate() {
        let _ = learning.act(i, &vec![0.0; *d], false);
    }
}

/// A policy file, as `maddpg eval --run` and the policy node's `weights_file` read it:
/// loaded, then asked for a control for every agent.
pub fn policy_file(bytes: &[u8]) {
    let Ok(set) = policy_set_from_bytes(bytes, "policy.safetensors") else {
        return;
    };
    for (name, dim) in set
        .scenario
        .agent_names()
        .iter()
        .zip(set.scenario.obs_dims())
    {
        let _ = set.control(name, &vec![0.0; *dim]);
    }
}
