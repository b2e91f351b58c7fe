//! A trained policy leaves the project: `examples/policy_numpy.py` (numpy alone) computes
//! the same control as the Rust policy for the same observation, to 1e-5.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{maddpg, scratch, text};

/// A Python with numpy: the Jazzy venv CI builds (`JAZZY_VENV`), else `python3`. The
/// test is ignored where build.rs found neither.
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
#[cfg_attr(
    no_numpy,
    ignore = "needs a Python with numpy: python3 -m pip install numpy, or JAZZY_VENV (scripts/jazzy-venv)"
)]
fn numpy_example_computes_the_rust_policys_control() {
    let py = python_with_numpy().expect(
        "no Python with numpy (JAZZY_VENV's or python3): python3 -m pip install numpy, \
         or make the venv with scripts/jazzy-venv (CI does)",
    );
    let d = scratch("policy-example");
    for (game, agents, dim) in [
        ("ranger_poacher_uav", &["poacher", "ranger", "uav"][..], 34),
        // agent_0 is the name users type; the original's `agent 0` still works.
        ("simple", &["agent_0", "agent 0"][..], 4),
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

#[test]
fn numpy_example_without_numpy_says_how_to_get_it() {
    // A numpy that fails to import stands in for a Python without one, wherever the test
    // runs (a stock python3 may or may not have numpy).
    let d = scratch("policy-example-no-numpy");
    std::fs::create_dir_all(d.join("numpy")).unwrap();
    std::fs::write(
        d.join("numpy/__init__.py"),
        "raise ImportError('No module named numpy')\n",
    )
    .unwrap();
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/policy_numpy.py");
    let o = Command::new("python3")
        .arg(&example)
        .args(["runs/none", "ranger", "0"])
        .env("PYTHONPATH", &d)
        .output()
        .expect("python3 is needed to run the numpy example");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert_eq!(err.lines().count(), 1, "one line, no traceback: {err}");
    assert!(err.contains("needs numpy"), "{err}");
    assert!(err.contains("python3 -m pip install numpy"), "{err}");
}
