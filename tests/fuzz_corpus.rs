//! The fuzzers' seed corpus, `fuzz/corpus/<target>/`, through the entry points the
//! libFuzzer targets call, on the stable toolchain. Every seed is a real input its loader
//! accepts, so the fuzzers start inside each format rather than from noise; every seed
//! and every input in `fuzz/regressions/<target>/` (what the fuzzers once found, since
//! fixed) is taken without a panic.

use std::path::{Path, PathBuf};

use maddpg_learn::policy_file::policy_set_from_bytes;
use maddpg_learn::run::checkpoint_from_bytes;
use maddpg_learn::settings::parse_ros_params;
use maddpg_msgs::geometry_msgs::TwistStamped;
use maddpg_msgs::{AgentObservation, PolicyWeights, TransitionBatch};
use maddpg_nodes::untrusted::decode;

const TARGETS: [&str; 4] = ["message", "parameter_file", "checkpoint", "policy_file"];

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz")
}

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<(PathBuf, Vec<u8>)> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect();
    out.sort();
    out
}

/// What the libFuzzer target of `target` does with one input.
fn run_target(target: &str, bytes: &[u8]) {
    match target {
        "message" => maddpg_nodes::untrusted::message(bytes),
        "parameter_file" => {
            maddpg_learn::untrusted::parameter_file(bytes);
            maddpg_nodes::untrusted::node_parameter_file(bytes);
        }
        "checkpoint" => maddpg_learn::untrusted::checkpoint(bytes),
        "policy_file" => maddpg_learn::untrusted::policy_file(bytes),
        other => panic!("no fuzz target {other}"),
    }
}

/// Whether the loader behind `target` accepts `bytes` as a real input.
fn accepted(target: &str, bytes: &[u8]) -> Result<(), String> {
    match target {
        "message" => {
            let any = decode::<AgentObservation>(bytes).is_some_and(|o| o.encode().is_ok())
                || decode::<TransitionBatch>(bytes).is_some_and(|b| !b.transitions.is_empty())
                || decode::<PolicyWeights>(bytes).is_some_and(|w| w.validate().is_ok())
                || decode::<TwistStamped>(bytes).is_some();
            any.then_some(())
                .ok_or("decodes as none of the node messages".into())
        }
        "parameter_file" => ["trainer", "simulator", "uav/policy", "poacher/policy"]
            .iter()
            .any(|node| parse_ros_params(bytes, "seed", node).is_ok())
            .then_some(())
            .ok_or("has parameters for no node".into()),
        "checkpoint" => checkpoint_from_bytes(bytes, Path::new("seed"))
            .map(|_| ())
            .map_err(|e| e.to_string()),
        "policy_file" => policy_set_from_bytes(bytes, "seed")
            .map(|_| ())
            .map_err(|e| e.to_string()),
        other => Err(format!("no fuzz target {other}")),
    }
}

#[test]
fn every_seed_is_a_real_input_its_loader_accepts() {
    for target in TARGETS {
        let seeds = files(&fuzz_dir().join("corpus").join(target));
        assert!(!seeds.is_empty(), "fuzz/corpus/{target} has no seeds");
        for (path, bytes) in &seeds {
            if let Err(e) = accepted(target, bytes) {
                panic!("seed {} is refused: {e}", path.display());
            }
        }
    }
}

#[test]
fn every_seed_and_regression_input_is_taken_without_a_panic() {
    for target in TARGETS {
        for dir in ["corpus", "regressions"] {
            for (_, bytes) in files(&fuzz_dir().join(dir).join(target)) {
                run_target(target, &bytes);
            }
        }
    }
}
