//! The interop suite: real ROS 2 Jazzy rclpy (Fast DDS, from PyPI) against the real
//! graph. Each test starts rclpy's side (`tests/interop/rclpy_checks.py`), waits until
//! its subscriptions exist, starts the `maddpg` nodes, and asserts every check rclpy
//! reports. Needs `$JAZZY_VENV`, a venv with rclpy and `maddpg_msgs` built into it
//! (`scripts/jazzy-venv` makes one; `scripts/interop` runs this suite inside
//! `../shared/tools/isolated-net`). Built without it, the tests are ignored with that
//! command as the reason (build.rs); built under `CI`, they always run and a missing
//! venv fails them.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, channel};
use std::time::Duration;

use common::{SmallDisk, Watched, interrupt, number_after, number_before, scratch, text, train};
use maddpg_msgs::{AgentObservation, StepMeta};
use maddpg_world::{AgentId, Env, GameName};
use serde_json::{Value, json};

/// One graph at a time: each is several processes on a 2-core machine.
static GRAPH: Mutex<()> = Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    GRAPH.lock().unwrap_or_else(|p| p.into_inner())
}

/// The Jazzy venv: the tests are ignored without one (build.rs), so a test that runs
/// without it was asked for (`--ignored`, or CI) and fails with what to do.
fn venv() -> PathBuf {
    match std::env::var_os("JAZZY_VENV") {
        Some(v) => PathBuf::from(v),
        None => panic!(
            "JAZZY_VENV is not set: make the venv with scripts/jazzy-venv and export \
             JAZZY_VENV=target/jazzy-venv (.ci/run does), or run scripts/interop"
        ),
    }
}

/// The DDS environment of a test: its own domain, loopback only.
fn dds_env(cmd: &mut Command, domain: u16) -> &mut Command {
    cmd.env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env_remove("ROS_LOCALHOST_ONLY")
}

fn maddpg_cmd(domain: u16) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_maddpg"));
    dds_env(&mut c, domain);
    c
}

/// A command that runs its first argument (a program) and the rest in the environment
/// `setup` (a colcon install's `setup.bash`) makes, as in a shell that sourced it.
fn sourced(setup: &Path) -> Command {
    let mut c = Command::new("bash");
    c.args(["-c", r#". "$0" && exec "$@""#]).arg(setup);
    c
}

/// rclpy's side of one check, running.
struct Rclpy {
    child: Child,
    lines: Receiver<String>,
    stderr: PathBuf,
}

impl Rclpy {
    /// Starts `check` with `args` and waits until it says its subscriptions exist.
    fn start(venv: &Path, domain: u16, check: &str, args: Value, dir: &Path) -> Self {
        Self::start_with(
            Command::new(venv.join("bin/python")),
            venv,
            domain,
            check,
            args,
            dir,
        )
    }

    /// As [`Rclpy::start`], with what `setup` (a colcon install's `setup.bash`) adds to
    /// the venv's environment, as a user who sourced it has.
    fn start_sourced(
        venv: &Path,
        setup: &Path,
        domain: u16,
        check: &str,
        args: Value,
        dir: &Path,
    ) -> Self {
        let mut python = sourced(setup);
        python.arg(venv.join("bin/python"));
        Self::start_with(python, venv, domain, check, args, dir)
    }

    fn start_with(
        mut python: Command,
        venv: &Path,
        domain: u16,
        check: &str,
        args: Value,
        dir: &Path,
    ) -> Self {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/rclpy_checks.py");
        let stderr = dir.join(format!("rclpy-{check}.log"));
        let home = std::env::var_os("HOME").unwrap_or_else(|| dir.as_os_str().to_owned());
        let mut child = dds_env(&mut python, domain)
            .arg(script)
            .arg(check)
            .arg(args.to_string())
            .env("AMENT_PREFIX_PATH", venv)
            .env("HOME", home)
            // Fast DDS's shared-memory transport only serves other Fast DDS processes,
            // and segments left by a killed one can stall discovery: UDP only.
            .env("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&stderr).unwrap())
            .spawn()
            .expect("the venv's python runs");
        let out = child.stdout.take().unwrap();
        let (tx, lines) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let me = Self {
            child,
            lines,
            stderr,
        };
        let first = me.lines.recv_timeout(Duration::from_secs(60));
        assert_eq!(
            first.as_deref(),
            Ok("ready"),
            "rclpy's {check} did not start:\n{}",
            me.stderr_text()
        );
        me
    }

    fn stderr_text(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// Waits for the report and asserts every check in it; `context` goes with a failure.
    fn assert_all(mut self, timeout: Duration, context: &str) -> Vec<(String, bool, String)> {
        let line = self.lines.recv_timeout(timeout);
        interrupt(&mut self.child);
        let line = line.unwrap_or_else(|_| {
            panic!(
                "rclpy sent no report within {timeout:?}:\n{}\n{context}",
                self.stderr_text()
            )
        });
        assert_report(&line, &self.stderr_text(), context)
    }
}

/// Prints every check of rclpy's (or a reader's) JSON report and asserts that all passed.
fn assert_report(line: &str, stderr: &str, context: &str) -> Vec<(String, bool, String)> {
    let report: Value = serde_json::from_str(line)
        .unwrap_or_else(|e| panic!("the report is not JSON ({e}): {line}\n{stderr}"));
    let results: Vec<(String, bool, String)> = report["results"]
        .as_array()
        .expect("results")
        .iter()
        .map(|r| {
            (
                r[0].as_str().unwrap_or_default().to_string(),
                r[1].as_bool().unwrap_or(false),
                r[2].as_str().unwrap_or_default().to_string(),
            )
        })
        .collect();
    for (name, ok, detail) in &results {
        println!("{} {name}: {detail}", if *ok { "PASS" } else { "FAIL" });
    }
    let failed: Vec<_> = results.iter().filter(|r| !r.1).collect();
    assert!(
        !results.is_empty() && failed.is_empty(),
        "checks failed: {failed:#?}\n--- python stderr:\n{stderr}\n--- graph:\n{context}"
    );
    results
}

/// A launch parameter file for a training graph in real time at 100 steps/s, odometry
/// every step: slow enough that rclpy (Python) takes every message and, in real time,
/// its commands are used as they come.
/// A real-time graph's parameter file; `paused`: the simulator holds before its first step.
fn realtime_graph(dir: &Path, paused: bool) -> PathBuf {
    let params = dir.join("graph.yaml");
    std::fs::write(
        &params,
        format!(
            "trainer:\n  ros__parameters:\n    scenario: ranger_poacher_uav\n    status_period: 0.2\n\
             /**/simulator:\n  ros__parameters:\n    mode: realtime\n    rate: 100.0\n    command_timeout: 0.5\n    visualization_every: 1\n    paused: {paused}\n\
             /**/policy:\n  ros__parameters:\n    explore: true\n"
        ),
    )
    .unwrap();
    params
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// How long a graph may take to come up on a loaded machine.
const STARTUP: Duration = Duration::from_secs(120);

/// A 40-episode training launch of the graph in `params` on `domain`, writing `dir/run`,
/// once it is up: the simulator has matched every policy node and the trainer.
fn start_short_training(domain: u16, params: &Path, dir: &Path) -> Watched {
    start_short_training_with(domain, params, dir, &[])
}

/// [`start_short_training`] with more `launch` options.
fn start_short_training_with(domain: u16, params: &Path, dir: &Path, more: &[&str]) -> Watched {
    let mut launch = Watched::spawn(
        maddpg_cmd(domain)
            .args(["launch", "--params-file", path(params), "--episodes", "40"])
            .args(more)
            .args(["--out", path(&dir.join("run"))])
            .args(["--set", "max_episode_len:=10", "--set", "batch_size:=16"])
            .args(["--set", "update_every:=10", "--set", "save_rate:=10"]),
    );
    launch.wait_for("agents connected", STARTUP);
    launch
}

/// A small trained run folder to deploy (trained in process: a second or two).
fn small_run(dir: &Path) -> PathBuf {
    let run = dir.join("weights");
    train(&run, common::SMALL_RUN);
    run
}

fn stop(c: Watched) -> String {
    c.stop()
}

/// Rust policy nodes for `agents`, playing the weights of `run`, each with its
/// subscriptions and publisher made (it says "driving").
fn spawn_policies(domain: u16, run: &Path, agents: &[&str]) -> Vec<Watched> {
    let mut nodes: Vec<Watched> = agents
        .iter()
        .map(|agent| {
            spawn(maddpg_cmd(domain).args([
                "node",
                "policy",
                "--ros-args",
                "-r",
                &format!("__ns:=/{agent}"),
                "-p",
                &format!("weights_file:={}", path(run)),
            ]))
        })
        .collect();
    for n in nodes.iter_mut() {
        n.wait_for("driving", STARTUP);
    }
    nodes
}

/// Every parameter's descriptor in `table`, as rclpy's check reads them back from
/// `describe_parameters`: what the node itself declares, so the two cannot drift.
fn descriptors(table: &maddpg_nodes::ParamTable) -> Value {
    let mut out = serde_json::Map::new();
    for name in table.names() {
        let d = table
            .describe(&name)
            .expect("a declared parameter has a descriptor");
        assert!(!d.description.is_empty(), "{name} has no description");
        out.insert(
            name,
            json!({
                "type": d.parameter_type.code(),
                "description": d.description,
                "read_only": d.read_only,
                "float_range": d.floating_point_range.map(|r| vec![json!([r.from_value, r.to_value, r.step])]).unwrap_or_default(),
                "int_range": d.integer_range.map(|r| vec![json!([r.from_value, r.to_value, r.step])]).unwrap_or_default(),
                "additional_constraints": d.additional_constraints,
            }),
        );
    }
    Value::Object(out)
}

fn spawn(cmd: &mut Command) -> Watched {
    Watched::spawn(cmd)
}

/// rclpy's `watch` check on a 40-episode training launch with `more` options, on
/// `domain`: the launch's log.
fn watch_training(domain: u16, name: &str, more: &[&str], every_step: bool) -> String {
    let venv = venv();
    let _g = lock();
    let dir = scratch(name);
    // rclpy is up first, as a user's monitor is, and the graph starts paused: rclpy
    // sets `paused` false once it sees every node, so it sees the run from its first step
    // however slowly the machine starts the nodes.
    let params = realtime_graph(&dir, true);
    let nodes = [
        "/simulator",
        "/trainer",
        "/poacher/policy",
        "/ranger/policy",
        "/uav/policy",
    ];
    let rclpy = Rclpy::start(
        &venv,
        domain,
        "watch",
        json!({"nodes": nodes, "episodes": 40, "timeout": 120, "every_step": every_step}),
        &dir,
    );
    let launch = start_short_training_with(domain, &params, &dir, more);
    let (status, log) = launch.wait();
    assert!(status.success(), "{log}");
    rclpy.assert_all(Duration::from_secs(30), &log);
    log
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn rclpy_watches_a_training_run_and_every_topic_agrees_with_the_others() {
    watch_training(71, "interop-watch", &[], true);
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn rclpy_watches_a_composed_training_run_as_it_watches_separate_processes() {
    // The nodes of a composed launch hand their samples over in process, and write to DDS
    // too once a reader elsewhere is discovered: rclpy is that reader, up before the graph,
    // and must see every topic, every step, as it sees the separate processes'.
    let log = watch_training(86, "interop-watch-composed", &["--composed"], true);
    assert!(log.contains("5 nodes in one process"), "{log}");
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn rclpy_lists_reads_and_sets_every_nodes_parameters_and_a_set_takes_effect() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-params");
    let run = small_run(&dir);
    let mut children = vec![spawn(maddpg_cmd(72).args([
        "node",
        "simulator",
        "--ros-args",
        "-p",
        "mode:=realtime",
        "-p",
        "rate:=20.0",
    ]))];
    children.extend(spawn_policies(72, &run, &["poacher", "ranger", "uav"]));
    children.push(spawn(maddpg_cmd(72).args([
        "node",
        "trainer",
        "--ros-args",
        "-p",
        &format!("run_dir:={}", path(&dir.join("trainer-run"))),
    ])));
    // As a user runs `ros2 param` against a graph that is up: the simulator has matched
    // every policy, and the trainer has published its first weights.
    children[0].wait_for("agents connected", STARTUP);
    children[4].wait_for("initial weights published", STARTUP);
    let rclpy = Rclpy::start(
        &venv,
        72,
        "params",
        json!({
            "nodes": ["/simulator", "/poacher/policy", "/ranger/policy", "/uav/policy", "/trainer"],
            "expect": {
                "/simulator": ["scenario", "seed", "mode", "rate", "command_timeout", "episodes"],
                "/poacher/policy": ["scenario", "explore", "weights_file"],
                "/ranger/policy": ["scenario", "explore", "weights_file"],
                "/uav/policy": ["scenario", "explore", "weights_file"],
                "/trainer": ["scenario", "lr", "gamma", "batch_size", "episodes", "run_dir"],
            },
            "describe": {
                "/simulator": descriptors(&maddpg_nodes::simulator::params()),
                "/poacher/policy": descriptors(&maddpg_nodes::policy::params()),
                "/ranger/policy": descriptors(&maddpg_nodes::policy::params()),
                "/uav/policy": descriptors(&maddpg_nodes::policy::params()),
                "/trainer": descriptors(&maddpg_nodes::trainer::params(GameName::DEFAULT)),
            },
        }),
        &dir,
    );
    let report = rclpy.lines.recv_timeout(Duration::from_secs(120));
    let logs: Vec<String> = children.into_iter().map(stop).collect();
    let context = logs.join("\n");
    // Put the line back for the common assertion.
    let (tx, rx) = channel();
    if let Ok(l) = report {
        tx.send(l).unwrap();
    }
    let rclpy = Rclpy { lines: rx, ..rclpy };
    rclpy.assert_all(Duration::from_secs(1), &context);
    // The policy saw the set: it logs parameter changes nowhere else, so check behaviour
    // in the world test; here, the simulator ran at the new rate (rclpy measured it).
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn an_rclpy_node_is_the_uav_policy_and_the_simulator_plays_with_it() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-policy");
    let run = small_run(&dir);
    let speed = GameName::RangerPoacherUav.build().world().command_speed(2);
    let velocity = [0.5 * speed, -0.3 * speed];
    // The Rust nodes first, rclpy joining them (see the intruder test for why); the
    // simulator waits for every agent's policy before its first step.
    let rust = spawn_policies(73, &run, &["poacher", "ranger"]);
    let mut sim = spawn(
        maddpg_cmd(73)
            .args(["node", "simulator", "--ros-args"])
            .args(["-p", "mode:=lockstep", "-p", "episodes:=3"])
            .args(["-p", "command_timeout:=2.0", "-p", "visualization_every:=1"]),
    );
    sim.wait_for("waiting for", STARTUP);
    let rclpy = Rclpy::start(
        &venv,
        73,
        "policy",
        json!({"agent": "uav", "velocity": velocity, "episodes": 3, "timeout": 120}),
        &dir,
    );
    let (sim_status, sim_log) = sim.wait();
    let logs: Vec<String> = rust.into_iter().map(stop).collect();
    let context = format!("{sim_log}\n{}", logs.join("\n"));
    assert!(sim_status.success(), "{context}");
    assert!(
        sim_log.contains("3 episodes") && sim_log.contains("0 commands missed"),
        "the simulator played 3 episodes with rclpy answering every step:\n{context}"
    );
    rclpy.assert_all(Duration::from_secs(30), &context);
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn a_rust_policy_node_answers_observations_published_by_rclpy() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-world");
    let run = small_run(&dir);
    // A real observation of the poacher, as another robot stack would fill it in.
    let env = Env::new(GameName::RangerPoacherUav, 7, 50);
    let meta = StepMeta {
        stamp: Default::default(),
        episode: 0,
        step: 0,
        stream_id: "rclpy-world".into(),
    };
    let obs = AgentObservation::from_observation(&env.game().observation(AgentId(0)), &meta);
    let input = obs.encode().expect("a valid observation");
    let speed = env.game().world().command_speed(0);
    let mut policy = spawn(maddpg_cmd(74).args([
        "node",
        "policy",
        "--ros-args",
        "-r",
        "__ns:=/poacher",
        "-p",
        &format!("weights_file:={}", path(&run)),
        "-p",
        "explore:=true",
    ]));
    policy.wait_for("driving", STARTUP);
    let rclpy = Rclpy::start(
        &venv,
        74,
        "world",
        json!({
            "agent": "poacher",
            "observation": serde_json::to_value(&obs).unwrap(),
            "network_input": input,
            "command_speed": speed,
            "weights": path(&run),
        }),
        &dir,
    );
    let report = rclpy.lines.recv_timeout(Duration::from_secs(60));
    let log = stop(policy);
    let (tx, rx) = channel();
    if let Ok(l) = report {
        tx.send(l).unwrap();
    }
    let rclpy = Rclpy { lines: rx, ..rclpy };
    rclpy.assert_all(Duration::from_secs(1), &log);
    assert!(log.contains("0 messages refused"), "{log}");
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn the_simulator_records_a_rosbag2_bag_that_readers_we_did_not_write_decode() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-bag");
    let run = small_run(&dir);
    let bag = dir.join("bag");
    let agents = ["poacher", "ranger", "uav"];
    let policies = spawn_policies(75, &run, &agents);
    let sim = maddpg_cmd(75)
        .args(["node", "simulator", "--ros-args"])
        .args(["-p", "mode:=lockstep", "-p", "episodes:=3"])
        .args([
            "-p",
            "visualization_every:=1",
            "-p",
            "clock_rate_limit:=0.0",
        ])
        .args(["-p", &format!("record:={}", path(&bag))])
        .output()
        .expect("simulator runs");
    let log = text(&sim);
    let logs: Vec<String> = policies.into_iter().map(stop).collect();
    let context = format!("{log}\n{}", logs.join("\n"));
    assert!(sim.status.success(), "{context}");
    assert!(log.contains("(rosbag2, MCAP)"), "{context}");
    let steps =
        number_after(&log, "stopped after ").unwrap_or_else(|| panic!("no step count in:\n{log}"));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/read_bag.py");
    let out = Command::new(venv.join("bin/python"))
        .arg(script)
        .arg(
            json!({"bag": path(&bag), "steps": steps, "episodes": 3, "agents": agents}).to_string(),
        )
        .env("AMENT_PREFIX_PATH", &venv)
        .output()
        .expect("the venv's python runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or_default();
    assert_report(line, &String::from_utf8_lossy(&out.stderr), &context);
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn foreign_nan_and_too_fast_commands_and_replayed_transitions_do_not_corrupt_training() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-hostile");
    // The intruder joins a graph that is up, as a foreign publisher on a robot's domain
    // would (the watch and tools-first tests start rclpy first). The graph starts paused
    // and the intruder lets it go once its endpoints are matched, so the whole run is
    // exposed to it however slowly the machine runs.
    let params = realtime_graph(&dir, true);
    let launch = start_short_training(76, &params, &dir);
    let status_out = dir.join("simulator_status.json");
    let rclpy = Rclpy::start(
        &venv,
        76,
        "hostile",
        json!({"timeout": 120, "status_out": path(&status_out)}),
        &dir,
    );
    let (status, log) = launch.wait();
    std::fs::write(dir.join("launch.log"), &log).unwrap();
    assert!(status.success(), "{log}");
    rclpy.assert_all(Duration::from_secs(30), &log);
    // Every step the simulator took was learned from once: the replayed copies were refused.
    let sim = log
        .lines()
        .find(|l| l.contains("[/simulator] stopped after"))
        .unwrap_or_else(|| panic!("no simulator summary:\n{log}"));
    let steps = number_after(sim, "stopped after ").unwrap();
    assert!(
        log.contains(&format!(
            "transitions per stream {{\"/simulator\": {steps}}}"
        )),
        "{log}"
    );
    let count = |what: &str| number_before(sim, &format!(" {what}")).unwrap_or(0);
    assert!(count("refused (NaN/inf)") > 0, "{sim}");
    assert!(count("clamped") > 0, "{sim}");
    // The UAV's policy refused the NaN weights and kept the trainer's: its latest
    // version is one the trainer sent, not the intruder's 10^9.
    let uav = log
        .lines()
        .find(|l| l.contains("[/uav/policy] stopped:"))
        .unwrap_or_else(|| panic!("no UAV policy summary:\n{log}"));
    let refused = number_before(uav, " messages refused").unwrap_or(0);
    assert!(refused > 0, "{uav}");
    assert!(!uav.contains("latest version 1000000000"), "{uav}");
    assert!(log.contains("refused weights"), "{log}");
    // The last /maddpg/simulator_status rclpy read holds the simulator's own final counts.
    let status: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&status_out).unwrap()).unwrap();
    for (field, what) in [
        ("steps", "steps"),
        ("refused_commands", "refused (NaN/inf)"),
        ("clamped_commands", "clamped"),
    ] {
        let want = if field == "steps" { steps } else { count(what) };
        assert_eq!(
            status[field].as_u64(),
            Some(want),
            "{field}: {status} vs {sim}"
        );
    }
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn a_graph_started_beside_a_running_rclpy_tool_reaches_it_every_time() {
    // The short version of scripts/tools-first (50 of each there): rclpy subscribed to
    // every cmd_vel, odom and /rosout, with a parameter client per node, before the
    // launch starts; and once with the graph first. Every topic and every parameter
    // service must reach it: within 5 s of the graph being up there, within a minute
    // here, where a loaded machine may be slow but nothing may be lost for good.
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-tools-first");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/tools_first.py");
    let home = std::env::var_os("HOME").unwrap_or_else(|| dir.as_os_str().to_owned());
    let out = dds_env(&mut Command::new(venv.join("bin/python")), 77)
        .arg(script)
        .args([
            "run",
            env!("CARGO_BIN_EXE_maddpg"),
            path(&dir),
            "3",
            "2",
            "2",
        ])
        .env("AMENT_PREFIX_PATH", &venv)
        .env("HOME", home)
        .env("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
        .env("TOOLS_FIRST_LIMIT", "60")
        .env("PROBE_SECONDS", "180")
        .output()
        .expect("the venv's python runs");
    let report = text(&out);
    assert!(out.status.success(), "{report}");
    assert!(report.contains("\"summary\""), "{report}");
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn a_tool_that_stops_acknowledging_does_not_stop_the_graph() {
    // A reliable rclpy subscriber of every agent's cmd_vel, odom and observation that
    // hangs (SIGSTOP: Ctrl-Z on `ros2 topic echo`, or a reader whose DDS never matched
    // ours). RustDDS refuses a reliable writer's samples once 8192 wait for one reader's
    // acknowledgement, which used to end the policy nodes ("WouldBlock") after that many
    // steps; the publishers are made again instead and training finishes.
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-hung");
    let rclpy = Rclpy::start(
        &venv,
        70,
        "hung",
        json!({"timeout": 120, "linger": 5}),
        &dir,
    );
    // 2000 episodes of 25 steps: 50 000 commands and observations per agent, far more
    // than 8192 of them after the tool hangs, however slowly it saw the first ones.
    let mut launch = Watched::spawn(
        maddpg_cmd(70)
            .args([
                "launch",
                "--worlds",
                "1",
                "--episodes",
                "2000",
                "--out",
                path(&dir.join("run")),
            ])
            .args(["--set", "max_episode_len:=25", "--set", "batch_size:=16"])
            .args(["--set", "update_every:=100", "--set", "save_rate:=100"]),
    );
    launch.wait_for("agents connected", STARTUP);
    let seen = rclpy.lines.recv_timeout(STARTUP);
    assert_eq!(seen.as_deref(), Ok("seen"), "{}", rclpy.stderr_text());
    let pid = rclpy.child.id().to_string();
    let signal = |s: &str| Command::new("kill").args([s, &pid]).status().unwrap();
    assert!(signal("-STOP").success());
    let (status, log) = launch.wait_within(Duration::from_secs(600));
    assert!(signal("-CONT").success());
    assert!(status.success(), "{log}");
    assert!(log.contains("after 2000 episodes"), "{log}");
    assert!(log.contains("made the publisher again"), "{log}");
    rclpy.assert_all(Duration::from_secs(30), &log);
}

/// A real-time training graph whose every node runs on the simulator's clock, with the
/// world frame called `map`.
fn sim_time_graph(dir: &Path) -> PathBuf {
    let params = realtime_graph(dir, false);
    let text = std::fs::read_to_string(&params).unwrap();
    std::fs::write(
        &params,
        format!(
            "/**:\n  ros__parameters:\n    use_sim_time: true\n/simulator:\n  ros__parameters:\n    world_frame: map\n{text}"
        ),
    )
    .unwrap();
    params
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn a_training_graph_speaks_tf_diagnostics_and_sim_time_to_rclpy() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-conventions");
    let params = sim_time_graph(&dir);
    let rclpy = Rclpy::start(
        &venv,
        63,
        "conventions",
        json!({"timeout": 300, "world_frame": "map"}),
        &dir,
    );
    let launch = start_short_training(63, &params, &dir);
    let results = rclpy.assert_all(Duration::from_secs(400), "");
    let log = stop(launch);
    assert!(results.len() >= 20, "{log}");
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn rclpy_drives_simulators_with_twists_in_each_frame_and_with_its_services() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-control");
    let world = GameName::RangerPoacherUav.build();
    let speed = |i: usize| world.world().command_speed(i);
    // The root simulator reads TwistStamped; each command's frame_id says its frame.
    let stamped = json!({
        "sim": "", "plain": false, "default_frame": "world", "sim_time": true,
        "services": true, "timeout": 240, "idle_policy": "/spare/policy",
        "commands": {
            "poacher": ["poacher/base_link", 0.6 * speed(0), 0.0],
            "ranger": ["", 0.5 * speed(1), -0.3 * speed(1)],
            "uav": ["world", -0.4 * speed(2), 0.4 * speed(2)],
        },
    });
    // The one in /s2 reads plain Twist in base_link, stamped with the system clock.
    let plain = json!({
        "sim": "/s2", "plain": true, "default_frame": "base_link", "sim_time": false,
        "services": false, "timeout": 240,
        "commands": {
            "poacher": ["", 0.5 * speed(0), 0.0],
            "ranger": ["", 0.7 * speed(1), 0.0],
            "uav": ["", 0.4 * speed(2), 0.0],
        },
    });
    let first = Rclpy::start(&venv, 64, "control", stamped, &dir);
    let second = Rclpy::start(&venv, 64, "control", plain, &dir);
    let sim = |extra: &[&str]| {
        spawn(
            maddpg_cmd(64)
                .args(["node", "simulator", "--ros-args"])
                .args(["-p", "mode:=lockstep", "-p", "command_timeout:=2.0"])
                .args(["-p", "visualization_every:=1"])
                .args(extra),
        )
    };
    let root = sim(&["-p", "paused:=true"]);
    let s2 = sim(&[
        "-r",
        "__ns:=/s2",
        "-p",
        "command_type:=twist",
        "-p",
        "command_frame:=base_link",
        "-p",
        "use_sim_time:=false",
    ]);
    // A policy node with no trainer and no weights file: it cannot act.
    let idle = spawn(maddpg_cmd(64).args([
        "node",
        "policy",
        "--ros-args",
        "-r",
        "__ns:=/spare",
        "-p",
        "agent:=uav",
    ]));
    let a = first.assert_all(Duration::from_secs(300), "");
    let b = second.assert_all(Duration::from_secs(300), "");
    let logs = format!("{}\n{}\n{}", stop(root), stop(s2), stop(idle));
    assert!(a.len() >= 15 && b.len() >= 8, "{logs}");
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn rclpy_reads_a_vectorized_training_run_and_its_counts_cover_every_world() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-batches");
    // The default training preset, paused, so that rclpy sees the run from its first
    // step whenever it joins; rclpy joins after the graph (the Fast DDS race of
    // docs/upstream-discovery.md is not this test's subject).
    let preset = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("params/graph_ranger_poacher_uav.yaml"),
    )
    .unwrap();
    let params = dir.join("graph.yaml");
    let paused = preset.replace(
        "    mode: lockstep\n",
        "    mode: lockstep\n    paused: true\n",
    );
    assert_ne!(
        paused, preset,
        "the preset's simulator entry sets mode: lockstep"
    );
    std::fs::write(&params, paused).unwrap();
    let mut launch = Watched::spawn(
        maddpg_cmd(82)
            .args(["launch", "--params-file", path(&params), "--worlds", "4"])
            .args(["--episodes", "60", "--out", path(&dir.join("run"))])
            .args(["--set", "max_episode_len:=10", "--set", "batch_size:=16"])
            .args(["--set", "update_every:=10", "--set", "save_rate:=20"])
            .args(["--set", "status_period:=0.2"]),
    );
    launch.wait_for("of 4 worlds: 3 agents connected", STARTUP);
    let rclpy = Rclpy::start(
        &venv,
        82,
        "batches",
        json!({"worlds": 4, "episodes": 60, "timeout": 300}),
        &dir,
    );
    let (status, log) = launch.wait_within(Duration::from_secs(600));
    assert!(status.success(), "{log}");
    rclpy.assert_all(Duration::from_secs(60), &log);
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
#[cfg_attr(not_root, ignore = "mounts a small tmpfs: run as root (CI does)")]
fn a_trainer_whose_disk_fills_says_error_on_diagnostics_before_it_stops() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-full-disk");
    // Room for the first block's files and checkpoint (1.7 MB), not for the second
    // checkpoint beside it (the CLI's full-disk test has the figures).
    let disk = SmallDisk::mount(&dir, "3300k");
    let rclpy = Rclpy::start(
        &venv,
        65,
        "health_error",
        json!({"node": "/trainer", "says": "No space left", "timeout": 300}),
        &dir,
    );
    let (status, log) = Watched::spawn(
        maddpg_cmd(65)
            .args(["launch", "--episodes", "100", "--set", "save_rate:=20"])
            .args(["--out", path(&disk.0.join("run"))]),
    )
    .wait();
    assert_eq!(status.code(), Some(1), "a failure while running:\n{log}");
    rclpy.assert_all(Duration::from_secs(60), &log);
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn the_onnx_example_node_drives_the_uav_as_the_rust_policy_would() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-onnx-node");
    let run = small_run(&dir);
    let pairs_file = dir.join("uav-answers.json");
    let rclpy = Rclpy::start(
        &venv,
        66,
        "answers",
        json!({"agent": "uav", "out": path(&pairs_file), "timeout": 240}),
        &dir,
    );
    let rust = spawn_policies(66, &run, &["poacher", "ranger"]);
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/onnx_policy_node.py");
    let mut uav = spawn(
        dds_env(&mut Command::new(venv.join("bin/python")), 66)
            .arg(&example)
            .arg(run.join("policy/uav.onnx"))
            .args(["--ros-args", "-r", "__node:=onnx_policy"])
            .env("AMENT_PREFIX_PATH", &venv)
            .env("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4"),
    );
    uav.wait_for("driving uav", STARTUP);
    // Paused until rclpy has matched the observations and the example's commands.
    let (sim_status, sim_log) = spawn(
        maddpg_cmd(66)
            .args(["node", "simulator", "--ros-args"])
            .args([
                "-p",
                "mode:=lockstep",
                "-p",
                "episodes:=2",
                "-p",
                "paused:=true",
            ])
            .args(["-p", "command_timeout:=2.0", "-p", "visualization_every:=0"]),
    )
    .wait();
    let results = rclpy.assert_all(Duration::from_secs(60), &sim_log);
    let logs: Vec<String> = rust.into_iter().map(stop).collect();
    let context = format!("{sim_log}\n{}\n{}", logs.join("\n"), stop(uav));
    assert!(sim_status.success(), "{context}");
    assert!(
        sim_log.contains("2 episodes") && sim_log.contains("0 commands missed"),
        "the example answered every step:\n{context}"
    );
    // Every command the example sent is the Rust policy's for the same observation.
    let pairs: Vec<Value> =
        serde_json::from_str(&std::fs::read_to_string(&pairs_file).unwrap()).unwrap();
    let set = maddpg_learn::policy_file::read_policy_file(&run).unwrap();
    let speed = GameName::RangerPoacherUav.build().world().command_speed(2);
    let mut worst = 0.0f64;
    for p in &pairs {
        let obs: AgentObservation = serde_json::from_value(p["observation"].clone()).unwrap();
        let input: Vec<f32> = obs.encode().unwrap().iter().map(|&v| v as f32).collect();
        let u = set.control("uav", &input).unwrap();
        for (d, &ud) in u.iter().enumerate() {
            let sent = p["command"][d].as_f64().unwrap();
            worst = worst.max((sent - f64::from(ud) * speed).abs());
        }
        assert_eq!(p["frame"], "world", "answered in the observation's frame");
    }
    println!(
        "{} commands; largest difference from the Rust policy: {worst:e} m/s ({} checks)",
        pairs.len(),
        results.len()
    );
    assert!(
        pairs.len() >= 50 && worst <= 1e-5,
        "{worst} over {} pairs",
        pairs.len()
    );
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn a_policy_fed_odometry_and_poses_answers_as_one_fed_the_observation() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-odometry-inputs");
    let run = small_run(&dir);
    // A real state: the game after some steps, as rclpy will publish it.
    let mut env = Env::new(GameName::RangerPoacherUav, 9, 50);
    for _ in 0..12 {
        env.step(&[maddpg_world::Control(maddpg_world::Vec2::new(0.4, 0.6)); 3]);
    }
    let world = env.game().world();
    let agents: Vec<[[f64; 2]; 2]> = world.bodies[..3]
        .iter()
        .map(|b| [[b.pos.x, b.pos.y], [b.vel.x, b.vel.y]])
        .collect();
    let landmarks: Vec<[f64; 2]> = world
        .landmarks()
        .iter()
        .map(|b| [b.pos.x, b.pos.y])
        .collect();
    let meta = StepMeta {
        stamp: Default::default(),
        episode: 0,
        step: 12,
        stream_id: "rclpy".into(),
    };
    let obs = AgentObservation::from_observation(&env.game().observation(AgentId(2)), &meta);
    let node = |args: &[&str]| {
        spawn(
            maddpg_cmd(67)
                .args(["node", "policy", "--ros-args"])
                .args(["-p", &format!("weights_file:={}", path(&run))])
                .args(["-p", "explore:=false"])
                .args(args),
        )
    };
    let mut fed_odometry = node(&[
        "-r",
        "__ns:=/uav",
        "-p",
        "inputs:=odometry",
        "-p",
        "rate:=20.0",
    ]);
    let mut fed_observation = node(&["-r", "__ns:=/ref/uav", "-p", "agent:=uav"]);
    fed_odometry.wait_for("driving", STARTUP);
    fed_observation.wait_for("driving", STARTUP);
    let rclpy = Rclpy::start(
        &venv,
        67,
        "odometry_inputs",
        json!({
            "agent": "uav",
            "state": {"agents": agents, "landmarks": landmarks},
            "observation": serde_json::to_value(&obs).unwrap(),
            "timeout": 120,
        }),
        &dir,
    );
    let results = rclpy.assert_all(Duration::from_secs(180), "");
    let logs = format!("{}\n{}", stop(fed_odometry), stop(fed_observation));
    assert!(results.len() >= 3, "{logs}");
    assert_eq!(logs.matches("0 messages refused").count(), 2, "{logs}");
}

/// Builds a colcon workspace holding this repository as README "Building with colcon"
/// says, and returns its install folder. Cargo builds into this test's own target
/// folder (`build/maddpg_nodes` is a link to it), so that only what a package build
/// compiles differently from the test build is compiled again: the clean build's time
/// is a figure of the README, not of every test run.
fn colcon_build(venv: &Path, ws: &Path) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let profile_dir = exe.parent().and_then(Path::parent).unwrap();
    let target = profile_dir.parent().unwrap();
    // Cargo's dev profile builds into debug/, where cargo-ament-build looks when given
    // no profile; any other is named as README says (`--profile release`).
    let cargo_args = match profile_dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") => String::new(),
        Some(p) => format!("--cargo-args --profile {p}"),
        None => panic!("no profile in {}", exe.display()),
    };
    std::fs::create_dir_all(ws.join("src")).unwrap();
    std::fs::create_dir_all(ws.join("build")).unwrap();
    std::os::unix::fs::symlink(env!("CARGO_MANIFEST_DIR"), ws.join("src/maddpg")).unwrap();
    std::os::unix::fs::symlink(target, ws.join("build/maddpg_nodes")).unwrap();
    let script = format!(
        ". {venv}/bin/activate && export AMENT_PREFIX_PATH=$VIRTUAL_ENV CMAKE_PREFIX_PATH=$VIRTUAL_ENV \
         && colcon build --packages-up-to maddpg_nodes {cargo_args}",
        venv = path(venv)
    );
    let out = Command::new("bash")
        .args(["-c", &script])
        .current_dir(ws)
        .output()
        .expect("bash runs");
    assert!(out.status.success(), "colcon build failed:\n{}", text(&out));
    ws.join("install")
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn colcon_builds_both_packages_and_their_installed_nodes_join_rclpy() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-colcon");
    let run = small_run(&dir);
    let install = colcon_build(&venv, &dir.join("ws"));
    let setup = install.join("setup.bash");

    // ros2 run's lookup: the package's prefix from the ament index, then lib/<package>/.
    let lookup = r#"
import json, os
from ament_index_python.packages import get_package_prefix, get_package_share_directory
import maddpg_msgs.msg
prefix = get_package_prefix("maddpg_nodes")
share = get_package_share_directory("maddpg_nodes")
print(json.dumps({
    "prefix": prefix,
    "share": share,
    "executables": sorted(os.listdir(os.path.join(prefix, "lib", "maddpg_nodes"))),
    "params": sorted(os.listdir(os.path.join(share, "params"))),
    "msgs_prefix": get_package_prefix("maddpg_msgs"),
    "msgs_python": maddpg_msgs.msg.__file__,
}))
"#;
    let found = sourced(&setup)
        .arg(venv.join("bin/python"))
        .args(["-c", lookup])
        .env("AMENT_PREFIX_PATH", &venv)
        .output()
        .unwrap();
    assert!(found.status.success(), "{}", text(&found));
    let found: Value = serde_json::from_slice(&found.stdout).unwrap();
    let prefix = PathBuf::from(found["prefix"].as_str().unwrap());
    let share = PathBuf::from(found["share"].as_str().unwrap());
    assert_eq!(prefix, install.join("maddpg_nodes"), "{found}");
    assert_eq!(share, prefix.join("share/maddpg_nodes"), "{found}");
    assert_eq!(
        found["executables"],
        json!(["policy", "simulator", "trainer"])
    );
    let mut presets: Vec<String> =
        std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("params"))
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
    presets.sort();
    assert_eq!(found["params"], json!(presets), "every preset is installed");
    assert_eq!(
        found["msgs_prefix"],
        json!(install.join("maddpg_msgs")),
        "{found}"
    );
    assert!(
        found["msgs_python"]
            .as_str()
            .unwrap()
            .starts_with(path(&install.join("maddpg_msgs"))),
        "rclpy imports the maddpg_msgs colcon built: {found}"
    );

    let bin = |name: &str| prefix.join("lib/maddpg_nodes").join(name);
    let help = Command::new(bin("simulator"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(
        help.status.success() && text(&help).contains("Usage: simulator [--list-params]"),
        "{}",
        text(&help)
    );
    let listed = dds_env(&mut Command::new(bin("policy")), 78)
        .args(["--list-params", "--ros-args", "-r", "__ns:=/ranger"])
        .output()
        .unwrap();
    assert!(
        listed.status.success() && text(&listed).contains("weights_file"),
        "{}",
        text(&listed)
    );
    let wrong = dds_env(&mut Command::new(bin("trainer")), 78)
        .args(["--ros-args", "-p", "episodes:=-3"])
        .output()
        .unwrap();
    assert_eq!(wrong.status.code(), Some(2), "{}", text(&wrong));
    assert!(
        text(&wrong).contains("trainer: error: "),
        "{}",
        text(&wrong)
    );

    let deploy = share.join("params/graph_deploy.yaml");
    let mut sim = spawn(
        dds_env(&mut sourced(&setup), 78)
            .arg(bin("simulator"))
            .args(["--ros-args", "--params-file", path(&deploy)])
            // Until stopped, so that rclpy joining late on a loaded machine still sees it play.
            .args(["-p", "episodes:=0"]),
    );
    // The simulator steps once every agent has its policy.
    let mut policies: Vec<Watched> = ["poacher", "ranger", "uav"]
        .into_iter()
        .map(|agent| {
            spawn(
                dds_env(&mut sourced(&setup), 78)
                    .arg(bin("policy"))
                    .args(["--ros-args", "--params-file", path(&deploy)])
                    .arg("-r")
                    .arg(format!("__ns:=/{agent}"))
                    .arg("-p")
                    .arg(format!("weights_file:={}", path(&run))),
            )
        })
        .collect();
    for p in policies.iter_mut() {
        p.wait_for("driving", STARTUP);
    }
    sim.wait_for("agents connected", STARTUP);
    // rclpy joins the running nodes (see the intruder test for why).
    let rclpy = Rclpy::start_sourced(
        &venv,
        &setup,
        78,
        "installed",
        json!({"agent": "ranger", "nodes": [["/", "simulator"], ["/poacher", "policy"], ["/ranger", "policy"], ["/uav", "policy"]], "timeout": 120}),
        &dir,
    );
    let context = || {
        let logs: Vec<String> = policies.iter().map(Watched::text).collect();
        format!("{}\n{}", sim.text(), logs.join("\n"))
    };
    let report = rclpy.assert_all(STARTUP, &context());
    assert_eq!(report.len(), 3, "{report:?}");
    for (status, log) in std::iter::once(sim)
        .chain(policies)
        .map(Watched::stop_with_status)
    {
        assert!(
            status.success(),
            "Ctrl-C ends an installed node cleanly:\n{log}"
        );
    }
}

#[test]
#[cfg_attr(
    no_jazzy,
    ignore = "needs JAZZY_VENV (a ROS 2 Jazzy venv): scripts/interop runs it"
)]
fn an_unsecured_rclpy_node_gets_nothing_from_a_secured_graph_and_nothing_in() {
    let venv = venv();
    let _g = lock();
    let dir = scratch("interop-outsider");
    // Once beside a secured graph, once (the control: the same node sees and disturbs it)
    // beside an unsecured one.
    for (domain, secured) in [(84, true), (85, false)] {
        let stop = dir.join(format!("stop-{secured}"));
        // The outsider is up (subscriptions made, timer publishing) before the graph.
        let rclpy = Rclpy::start(
            &venv,
            domain,
            "outsider",
            json!({"timeout": 600, "stop_file": path(&stop), "secured": secured}),
            &dir,
        );
        // One world: the per-robot cmd_vel the outsider forges is what the simulator reads.
        let mut launch = maddpg_cmd(domain);
        launch
            .args(["launch", "--episodes", "100", "--worlds", "1"])
            .args(["--out", path(&dir.join(format!("run-{secured}")))]);
        if secured {
            launch.args(["--keystore", path(&dir.join("keystore"))]);
        }
        let o = launch.output().unwrap();
        std::fs::write(&stop, "").unwrap();
        let log = text(&o);
        assert!(o.status.success(), "{log}");
        rclpy.assert_all(Duration::from_secs(60), &log);
        let line = |who: &str| {
            log.lines()
                .find(|l| {
                    l.contains(&format!("[{who}] stopped"))
                        || l.contains(&format!("[{who}] finished"))
                })
                .unwrap_or_else(|| panic!("no summary of {who}:\n{log}"))
                .to_string()
        };
        let sim = line("/simulator");
        let steps = number_after(&sim, "stopped after ").unwrap();
        let trainer = line("/trainer");
        let uav = line("/uav/policy");
        if secured {
            // Nothing it sent was taken: no command refused or clamped, no weights or
            // transitions refused, and the trainer learned from the simulator's steps alone.
            assert!(sim.contains("0 refused (NaN/inf), 0 clamped"), "{sim}");
            assert!(
                trainer.contains(&format!(
                    "transitions per stream {{\"/simulator\": {steps}}}; 0 refused"
                )),
                "{trainer}"
            );
            assert_eq!(number_before(&uav, " messages refused"), Some(0), "{uav}");
            assert!(!uav.contains("latest version 1000000000"), "{uav}");
        } else {
            // Beside an unsecured graph the same outsider's messages arrive (and are
            // refused): the checks above could fail.
            assert!(
                number_before(&sim, " refused (NaN/inf)").unwrap_or(0) > 0,
                "{sim}"
            );
            assert!(!trainer.contains("; 0 refused"), "{trainer}");
            assert!(
                number_before(&uav, " messages refused").unwrap_or(0) > 0,
                "{uav}"
            );
        }
    }
}
