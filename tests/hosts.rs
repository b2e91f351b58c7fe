//! Hosts apart (issue 15, items 3 and 4): `scripts/hosts-apart` runs the training graph of
//! `maddpg launch --streams 2` with the trainer, each stream's simulator and its policy
//! nodes on three simulated hosts (network namespaces inside `../shared/tools/isolated-net`,
//! veth pairs to a bridge, 10.77.0.0/24, DDS discovery by multicast across the bridge), and
//! compares each simulator's steps with what the trainer learned from that stream. CI runs
//! the short version here: a clean bridge and 10% random loss on host B's link.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

use common::{scratch, text};
use maddpg_nodes::launch::{LaunchSpec, plan};

/// One graph at a time: each is nine processes on a 2-core machine.
static GRAPH: Mutex<()> = Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    GRAPH.lock().unwrap_or_else(|p| p.into_inner())
}

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn script() -> PathBuf {
    repo().join("scripts/hosts-apart")
}

/// The training settings of the short runs: 10-step episodes, small networks, updates
/// (and so weights on the wire) from the second episode block on. No spaces: the script
/// passes each as one `-p` argument, as `maddpg launch --set` does.
const SMALL: [&str; 5] = [
    "max_episode_len:=10",
    "batch_size:=16",
    "update_every:=10",
    "save_rate:=10",
    "hidden:=[16,16]",
];

/// The script's `NAME=VALUE` fields of its `RESULT config=<config> ...` line.
fn result(out: &str, config: &str) -> std::collections::BTreeMap<String, String> {
    let line = out
        .lines()
        .find(|l| l.starts_with(&format!("RESULT config={config} ")))
        .unwrap_or_else(|| panic!("no RESULT line for {config} in:\n{out}"));
    line.split_whitespace()
        .skip(1)
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

#[test]
fn the_script_starts_each_node_with_the_arguments_launch_gives_it() {
    let dir = scratch("hosts-plan");
    let run = dir.join("run");
    let mut args = vec![
        "--print-plan".to_string(),
        "--episodes".into(),
        "41".into(),
        "--seed".into(),
        "3".into(),
        "--out".into(),
        dir.display().to_string(),
    ];
    let sets = [&SMALL[..], &["gamma:=0.9", "tanh_noise_std:=0.2"]].concat();
    for s in &sets {
        args.extend(["--set".into(), s.to_string()]);
    }
    let o = Command::new(script()).args(&args).output().unwrap();
    let printed = text(&o);
    assert!(o.status.success(), "{printed}");
    // What `maddpg launch --streams 2 --worlds 1 --episodes 41 --seed 3 --out DIR/run --set ...`
    // starts (src/graph_cmd.rs orders the overrides: --set, --out, --seed, --episodes).
    let mut overrides: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    overrides.extend([
        format!("run_dir:={}", run.display()),
        "seed:=3".into(),
        "episodes:=41".into(),
    ]);
    let spec = LaunchSpec {
        params_file: repo().join("params/graph_ranger_poacher_uav.yaml"),
        streams: 2,
        worlds: Some(1),
        weights: None,
        trainer_overrides: overrides,
        deploy_episodes: 0,
        record: None,
        keystore: None,
    };
    let (children, _) = plan(&spec).unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), children.len(), "{printed}");
    let canonical = |p: &str| std::fs::canonicalize(p).unwrap();
    for (line, child) in lines.iter().zip(&children) {
        let mut words: Vec<String> = line.split_whitespace().map(String::from).collect();
        let host = words.remove(0);
        let want_host = match child.label.split('/').nth(1) {
            Some("s1") => "B",
            Some("s2") => "C",
            _ => "A",
        };
        assert_eq!(
            host, want_host,
            "{} runs on host {want_host}: {line}",
            child.label
        );
        let mut want = child.args.clone();
        // The same file, named from the script's folder or from the manifest's.
        let at = want.iter().position(|a| a == "--params-file").unwrap() + 1;
        assert_eq!(canonical(&words[at]), canonical(&want[at]), "{line}");
        want[at] = words[at].clone();
        assert_eq!(words, want, "{}", child.label);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[cfg_attr(
    not_root,
    ignore = "needs root (network namespaces, a bridge): run inside ../shared/tools/isolated-net as root"
)]
fn three_hosts_over_a_bridge_and_a_lossy_link_train_on_every_step_exactly_once() {
    let _g = lock();
    let dir = scratch("hosts-apart");
    let mut cmd = Command::new(script());
    cmd.env("MADDPG", env!("CARGO_BIN_EXE_maddpg"))
        .env("ROS_DOMAIN_ID", "81")
        // Deadlines only a hung run reaches; the script stops it there and says so.
        .env("DEADLINE", "300")
        .env("STALL", "60")
        .args(["--configs", "bridge,loss", "--episodes", "200", "--out"])
        .arg(&dir);
    for s in SMALL {
        cmd.args(["--set", s]);
    }
    let o = cmd.output().expect("bash runs the script");
    let out = text(&o);
    eprintln!("{out}");
    assert!(o.status.success(), "scripts/hosts-apart failed:\n{out}");
    for config in ["bridge", "loss"] {
        let r = result(&out, config);
        let n = |k: &str| -> u64 {
            r[k].parse()
                .unwrap_or_else(|_| panic!("{config}: {k}={} in:\n{out}", r[k]))
        };
        assert_eq!(r["ok"], "1", "{config}:\n{out}");
        assert_eq!(n("refused"), 0, "{config}:\n{out}");
        // Each simulator's steps, each learned from once: episodes end at 10 steps or
        // earlier with a capture, 100 episodes a stream.
        for (sim, trainer) in [("b_sim", "b_trainer"), ("c_sim", "c_trainer")] {
            assert_eq!(n(sim), n(trainer), "{config} {sim}:\n{out}");
            assert!((100..=1000).contains(&n(sim)), "{config} {sim}:\n{out}");
        }
        assert_eq!(
            n("b_sim") + n("c_sim"),
            n("trainer_steps"),
            "{config}:\n{out}"
        );
    }
    // The loss rule was there and dropped packets.
    let dropped = out
        .lines()
        .find(|l| l.contains("loss fault:"))
        .and_then(|l| common::number_before(l, " packets dropped"))
        .unwrap_or_else(|| panic!("no loss counts in:\n{out}"));
    assert!(dropped > 0, "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}
