//! A trained policy leaves the project: `examples/policy_numpy.py` (numpy alone) computes
//! the same control as the Rust policy for the same observation, to 1e-5.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{maddpg, scratch, text};

/// A Python with numpy: the Jazzy venv CI builds (`JAZZY_VENV`), else `python3`.
fn python_with_numpy() -> Option<PathBuf> {
    let mut candidates = Vec::new();
    if let Some(v) = std::env::var_os("JAZZY_VENV") {
        candidates.push(Path::new(&v).join("bin/python"));
    }
    candidates.push(PathBuf::from("python3"));
    candidates.into_iter().find(|py| {
        Command::new(py)
            .args(["-c", "import numpy"])
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

#[test]
fn numpy_example_computes_the_rust_policys_control() {
    let Some(py) = python_with_numpy() else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must provide numpy (the Jazzy venv of .ci/run)"
        );
        eprintln!("NOTICE: no Python with numpy here; the policy example check did not run");
        return;
    };
    let d = scratch("policy-example");
    for (game, agents, dim) in [
        ("ranger_poacher_uav", &["poacher", "ranger", "uav"][..], 34),
        ("simple", &["agent 0"][..], 4),
    ] {
        let run = d.join(game);
        let o = maddpg(&[
            "train",
            "--scenario",
            game,
            "--episodes",
            "40",
            "--max-episode-len",
            "10",
            "--save-rate",
            "20",
            "--batch-size",
            "32",
            "--out",
            run.to_str().unwrap(),
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", text(&o));
        for (k, agent) in agents.iter().enumerate() {
            for trial in 0..5 {
                let obs: Vec<String> = (0..dim)
                    .map(|i| {
                        format!(
                            "{:.6}",
                            ((i * 7 + k * 13 + trial * 29) % 41) as f64 / 20.0 - 1.0
                        )
                    })
                    .collect();
                let obs = obs.join(",");
                let rust = maddpg(&[
                    "act",
                    "--policy",
                    run.to_str().unwrap(),
                    "--agent",
                    agent,
                    "--obs",
                    &obs,
                ]);
                assert!(rust.status.success(), "{}", text(&rust));
                let example =
                    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/policy_numpy.py");
                let python = Command::new(&py)
                    .arg(&example)
                    .args([run.to_str().unwrap(), agent, &obs])
                    .output()
                    .unwrap();
                assert!(python.status.success(), "{}", text(&python));
                let parse = |b: &[u8]| -> Vec<f64> {
                    let v: serde_json::Value = serde_json::from_slice(b).unwrap();
                    v["control"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_f64().unwrap())
                        .collect()
                };
                let (r, p) = (parse(&rust.stdout), parse(&python.stdout));
                assert_eq!(r.len(), 2);
                for (a, b) in r.iter().zip(&p) {
                    assert!(
                        (a - b).abs() <= 1e-5,
                        "{game} {agent}: rust {r:?} numpy {p:?}"
                    );
                }
            }
        }
    }
}
