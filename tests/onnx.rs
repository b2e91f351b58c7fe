//! The ONNX models of a run folder, checked with tools we did not write: `onnx.checker`
//! and onnxruntime (PyPI wheels in `$JAZZY_VENV`, `tests/onnx/check_models.py`) agree
//! with `maddpg act` for every agent, both heads, both games; `maddpg export` writes the
//! same files for a run. (The Rust runtime's check is `crates/learn/tests/onnx_tract.rs`.)

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{SMALL_RUN, maddpg, scratch, text, train};
use serde_json::json;

fn venv_python() -> PathBuf {
    match std::env::var_os("JAZZY_VENV") {
        Some(v) => PathBuf::from(v).join("bin/python"),
        None => panic!(
            "JAZZY_VENV is not set: make the venv with scripts/jazzy-venv (it installs onnx and onnxruntime) and export JAZZY_VENV=target/jazzy-venv"
        ),
    }
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Runs the Python check on `run` of `game`, trained with `head`, and asserts every
/// result; its timings.
fn check_models(run: &Path, game: maddpg_world::GameName, head: &str) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/onnx/check_models.py");
    let world = game.build();
    let speeds: serde_json::Map<String, serde_json::Value> = game
        .agent_names()
        .iter()
        .enumerate()
        .map(|(i, a)| (a.to_string(), json!(world.world().command_speed(i))))
        .collect();
    let expected = json!({"agents": game.agent_names(), "head": head, "speeds": speeds});
    let out = Command::new(venv_python())
        .arg(script)
        .arg(run)
        .arg(env!("CARGO_BIN_EXE_maddpg"))
        .arg(expected.to_string())
        .output()
        .expect("the venv's python runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "no report ({e}):\n{stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    let results = report["results"].as_array().expect("results");
    for r in results {
        println!(
            "{} {}: {}",
            if r[1].as_bool() == Some(true) {
                "PASS"
            } else {
                "FAIL"
            },
            r[0].as_str().unwrap_or_default(),
            r[2].as_str().unwrap_or_default()
        );
    }
    assert!(out.status.success(), "{}: checks failed", run.display());
    report["timings"].clone()
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (onnx and onnxruntime): scripts/jazzy-venv makes it"
)]
fn every_runs_onnx_models_agree_with_maddpg_act_under_onnxruntime() {
    let dir = scratch("onnx");
    use maddpg_world::GameName;
    for (game, head) in [
        (GameName::RangerPoacherUav, "gumbel"),
        (GameName::RangerPoacherUav, "tanh"),
        (GameName::Simple, "gumbel"),
        (GameName::Simple, "tanh"),
    ] {
        let run = dir.join(format!("{}-{head}", game.as_str()));
        let head_param = format!("actor_head={head}");
        let mut args = SMALL_RUN.to_vec();
        args.extend(["--scenario", game.as_str(), "-p", &head_param, "--quiet"]);
        train(&run, &args);
        let timings = check_models(&run, game, head);
        println!("{game} {head}: {timings}");
    }
}

#[test]
fn export_writes_the_models_training_wrote() {
    let dir = scratch("onnx-export");
    let run = dir.join("run");
    train(&run, &[SMALL_RUN, &["--quiet"]].concat());
    let out = dir.join("exported");
    let o = maddpg(&["export", path(&run), "--out", path(&out)]);
    assert!(o.status.success(), "{}", text(&o));
    for agent in ["poacher", "ranger", "uav"] {
        let trained = std::fs::read(run.join(format!("policy/{agent}.onnx"))).unwrap();
        let exported = std::fs::read(out.join(format!("policy/{agent}.onnx"))).unwrap();
        assert_eq!(
            trained, exported,
            "{agent}: export writes what training wrote"
        );
        assert!(text(&o).contains(&format!("{agent}.onnx")), "{}", text(&o));
    }
    // An older run without the models: export into the run folder itself.
    std::fs::remove_dir_all(run.join("policy")).unwrap();
    let o = maddpg(&["export", path(&run.join("policy.safetensors"))]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(run.join("policy/uav.onnx").is_file());
    let o = maddpg(&["export", path(&dir.join("no-such-run"))]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (rclpy, maddpg_msgs, onnxruntime): scripts/jazzy-venv makes it"
)]
fn the_onnx_example_encodes_observations_as_rust_does() {
    use maddpg_msgs::{AgentObservation, StepMeta};
    use maddpg_world::{AgentId, Control, Env, GameName, Vec2};
    let dir = scratch("onnx-encode");
    let mut cases = Vec::new();
    for game in [GameName::RangerPoacherUav, GameName::Simple] {
        let mut env = Env::new(game, 21, 25);
        let n = game.obs_dims().len();
        for step in 0..120u32 {
            // Turning controls, so agents come in and out of sight.
            let t = f64::from(step) * 0.3;
            let controls: Vec<Control> = (0..n)
                .map(|i| Control(Vec2::new((t + i as f64).sin(), (1.7 * t - i as f64).cos())))
                .collect();
            if env.step(&controls).episode_over {
                env.reset();
            }
            for i in 0..n {
                let meta = StepMeta {
                    stamp: Default::default(),
                    episode: env.episode(),
                    step,
                    stream_id: "s".into(),
                };
                let mut obs =
                    AgentObservation::from_observation(&env.game().observation(AgentId(i)), &meta);
                let input: Vec<f32> = obs.encode().unwrap().iter().map(|&v| v as f32).collect();
                cases.push(json!({"game": game.as_str(), "observation": obs, "input": input}));
                // The same observation with the others in another order encodes the same.
                if obs.others.len() > 1 {
                    obs.others.reverse();
                    cases.push(json!({"game": game.as_str(), "observation": obs, "input": input}));
                }
            }
        }
    }
    let file = dir.join("cases.json");
    std::fs::write(&file, serde_json::to_string(&cases).unwrap()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/onnx/encode_check.py");
    let venv = PathBuf::from(std::env::var_os("JAZZY_VENV").unwrap());
    let out = Command::new(venv_python())
        .arg(script)
        .arg(&file)
        .env("AMENT_PREFIX_PATH", &venv)
        .output()
        .expect("the venv's python runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
