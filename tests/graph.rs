//! End-to-end tests of the ROS 2 graph: the real `maddpg` program starts real node
//! processes that talk over DDS. Run them inside `../shared/tools/isolated-net` (CI does);
//! started elsewhere they keep to loopback and a domain id of their own.

mod common;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::{
    Reaped, interrupt, kill_after, kill_moments, number_after, number_before, scratch, text, train,
};

/// One graph at a time: each is several processes on a 2-core machine.
static GRAPH: Mutex<()> = Mutex::new(());

/// A DDS domain per test, so that graphs of different tests never meet.
fn dds_env(cmd: &mut Command, domain: u16) -> &mut Command {
    cmd.env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env_remove("ROS_LOCALHOST_ONLY")
}

fn maddpg_in(domain: u16, args: &[&str]) -> Output {
    dds_env(&mut Command::new(env!("CARGO_BIN_EXE_maddpg")), domain)
        .args(args)
        .output()
        .expect("the maddpg binary runs")
}

/// A node logging to `log`, killed if the test fails before it stops it.
fn spawn_node<S: AsRef<OsStr>>(domain: u16, args: &[S], log: &Path) -> Reaped {
    let file = std::fs::File::create(log).unwrap();
    Reaped(
        dds_env(&mut Command::new(env!("CARGO_BIN_EXE_maddpg")), domain)
            .arg("node")
            .args(args)
            .stdout(Stdio::null())
            .stderr(file)
            .spawn()
            .expect("a node starts"),
    )
}

/// A policy node for each agent of ranger_poacher_uav, each logging to `dir/<agent>.log`.
fn spawn_policies(domain: u16, dir: &Path) -> Vec<Reaped> {
    ["poacher", "ranger", "uav"]
        .iter()
        .map(|a| {
            let ns = format!("__ns:=/{a}");
            spawn_node(
                domain,
                &["policy", "--ros-args", "-r", &ns],
                &dir.join(format!("{a}.log")),
            )
        })
        .collect()
}

/// The exit status of `child`, which must end within five minutes, a deadline no loaded
/// machine comes near (else `what` fails the test).
fn wait_for_exit(child: &mut Child, what: &str) -> std::process::ExitStatus {
    let deadline = Instant::now() + Duration::from_secs(300);
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(Instant::now() < deadline, "{what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits until the node logging to `log` has written `needle` there (else fails the test
/// with the log after a generous deadline).
fn wait_in_log(log: &Path, needle: &str) {
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        let text = std::fs::read_to_string(log).unwrap_or_default();
        if text.contains(needle) {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "no {needle:?} in {}:\n{text}",
            log.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Blocks in a run folder's curve so far (0 before the first).
fn curve_blocks(run: &Path) -> usize {
    std::fs::read_to_string(run.join("curve.csv"))
        .map(|c| c.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

/// A finished in-process run of 4 short episodes, `dir/trained`, whose weights nodes play.
fn trained(dir: &Path) -> PathBuf {
    let run = dir.join("trained");
    train(&run, &["--episodes", "4", "--max-episode-len", "5"]);
    run
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn lock() -> std::sync::MutexGuard<'static, ()> {
    GRAPH.lock().unwrap_or_else(|p| p.into_inner())
}

/// The `(stream, transitions)` pairs of the trainer's final log line.
fn stream_counts(log: &str) -> Vec<(String, u64)> {
    let line = log
        .lines()
        .find(|l| l.contains("transitions per stream"))
        .unwrap_or_else(|| panic!("no trainer summary in:\n{log}"));
    let inner = line
        .split('{')
        .nth(1)
        .and_then(|r| r.split('}').next())
        .unwrap();
    inner
        .split(", ")
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (k, v) = p.split_once(": ").unwrap();
            (k.trim_matches('"').to_string(), v.parse().unwrap())
        })
        .collect()
}

/// The `(simulator, steps)` pairs of the simulators' final log lines, by name.
fn simulator_steps(log: &str) -> Vec<(String, u64)> {
    let mut steps: Vec<(String, u64)> = log
        .lines()
        .filter_map(|l| {
            let (node, _) = l.strip_prefix('[')?.split_once("] stopped after ")?;
            Some((node.to_string(), number_after(l, "] stopped after ")?))
        })
        .collect();
    steps.sort();
    steps
}

/// The latest weights version each policy node reported when it stopped.
fn final_versions(log: &str) -> Vec<(String, Option<u64>)> {
    log.lines()
        .filter(|l| l.contains("/policy] stopped:"))
        .map(|l| {
            let node = l
                .split(']')
                .next()
                .unwrap()
                .trim_start_matches('[')
                .to_string();
            let v = l
                .split("latest version ")
                .nth(1)
                .and_then(|r| r.split(')').next())
                .and_then(|v| v.parse().ok());
            (node, v)
        })
        .collect()
}

/// The settings of a small, quick launch: 10-step episodes, blocks of 10, 16-unit networks.
const SMALL: [&str; 5] = [
    "max_episode_len:=10",
    "batch_size:=16",
    "update_every:=10",
    "save_rate:=10",
    "hidden:=[16, 16]",
];

/// `maddpg launch` with `args`, which must succeed; everything it printed.
fn launch(domain: u16, args: &[&str]) -> String {
    let mut all = vec!["launch"];
    all.extend_from_slice(args);
    let o = maddpg_in(domain, &all);
    let log = text(&o);
    assert!(o.status.success(), "{log}");
    log
}

/// [`launch`] with `args` and the [`SMALL`] settings.
fn launch_small(domain: u16, args: &[&str]) -> String {
    let mut all = args.to_vec();
    for p in SMALL {
        all.extend(["--set", p]);
    }
    launch(domain, &all)
}

/// The command line of a `kind` node (`trainer`, `simulator`) with `-p` for each of
/// `params`.
fn node_args(kind: &str, params: &[&str]) -> Vec<String> {
    let mut a = vec![kind.to_string(), "--ros-args".to_string()];
    for p in params {
        a.extend(["-p".to_string(), p.to_string()]);
    }
    a
}

/// A trainer node's command line for a small, quick run of `episodes` into the folder
/// `run` in blocks of `save_rate`: 10-step episodes, 16-unit networks; then the `extra`
/// parameters.
fn small_trainer(episodes: u32, save_rate: u32, run: &Path, extra: &[&str]) -> Vec<String> {
    let episodes = format!("episodes:={episodes}");
    let save_rate = format!("save_rate:={save_rate}");
    let run_dir = format!("run_dir:={}", path(run));
    let small = [
        "max_episode_len:=10",
        &episodes,
        "batch_size:=16",
        "update_every:=10",
        &save_rate,
        "hidden:=[16, 16]",
        &run_dir,
    ];
    node_args("trainer", &[&small[..], extra].concat())
}

#[test]
fn a_short_lockstep_training_run_writes_its_folder_and_weights_reach_every_policy() {
    let _g = lock();
    let dir = scratch("graph-train");
    let run = dir.join("run");
    // One world: the per-robot topics (the vectorized mode has its own test below).
    let log = launch_small(
        61,
        &["--worlds", "1", "--episodes", "40", "--out", path(&run)],
    );
    for f in [
        "params.yaml",
        "curve.csv",
        "curve.png",
        "checkpoint.json",
        "policy.safetensors",
        "policy/poacher.onnx",
        "policy/ranger.onnx",
        "policy/uav.onnx",
        "ranger_poacher_uav_rewards.pkl",
    ] {
        assert!(run.join(f).is_file(), "{f} missing; log:\n{log}");
    }
    let curve = std::fs::read_to_string(run.join("curve.csv")).unwrap();
    assert_eq!(
        curve.lines().count(),
        1 + 4,
        "4 blocks of 10 episodes:\n{curve}"
    );
    assert!(log.contains("finished after 40 episodes"), "{log}");
    let versions = final_versions(&log);
    assert_eq!(versions.len(), 3, "{log}");
    // Up to 400 steps, warm-up 160, an update every 10: each round a weights version.
    for (node, v) in versions {
        assert!(
            v.is_some_and(|v| v >= 10),
            "{node} saw weights {v:?}:\n{log}"
        );
    }
    let params = std::fs::read_to_string(run.join("params.yaml")).unwrap();
    assert!(params.contains("batch_size: 16"), "{params}");
}

#[test]
fn two_vectorized_simulators_feed_one_trainer_and_every_world_is_learned_from() {
    let _g = lock();
    let dir = scratch("graph-streams");
    let run = dir.join("run");
    let log = launch_small(
        62,
        &[
            "--streams",
            "2",
            "--worlds",
            "3",
            "--episodes",
            "30",
            "--out",
            path(&run),
        ],
    );
    // Every world of each simulator is a stream of its own, and every step each
    // simulator took (over its worlds) reached the trainer exactly once (an episode may
    // end before its 10 steps when the poacher is caught).
    let counts = stream_counts(&log);
    let names: Vec<&str> = counts.iter().map(|(s, _)| s.as_str()).collect();
    let want = [
        "/s1/simulator",
        "/s1/simulator/1",
        "/s1/simulator/2",
        "/s2/simulator",
        "/s2/simulator/1",
        "/s2/simulator/2",
    ];
    assert_eq!(names, want, "{log}");
    let per_simulator: Vec<(String, u64)> = ["/s1/simulator", "/s2/simulator"]
        .iter()
        .map(|sim| {
            let of_sim = |s: &str| s == *sim || s.starts_with(&format!("{sim}/"));
            let n = counts
                .iter()
                .filter(|(s, _)| of_sim(s))
                .map(|(_, n)| n)
                .sum();
            (sim.to_string(), n)
        })
        .collect();
    assert_eq!(per_simulator, simulator_steps(&log), "{log}");
    for (stream, steps) in &per_simulator {
        assert!(
            (15..=150).contains(steps),
            "{stream}: {steps} steps for 15 episodes"
        );
    }
    for (stream, steps) in &counts {
        assert!(*steps >= 1, "{stream} played no step:\n{log}");
    }
    assert!(log.contains("finished after 30 episodes"), "{log}");
    // Every policy node of both streams got the same trainer's weights.
    let versions = final_versions(&log);
    assert_eq!(versions.len(), 6, "{log}");
    assert!(
        versions.iter().all(|(_, v)| v.is_some_and(|v| v >= 5)),
        "{versions:?}"
    );
    assert!(run.join("policy.safetensors").is_file());
}

#[test]
fn a_deployment_plays_episodes_with_weights_from_a_finished_run() {
    let _g = lock();
    let dir = scratch("graph-deploy");
    let run = trained(&dir);
    let params = dir.join("deploy.yaml");
    std::fs::write(
        &params,
        "/**/simulator:\n  ros__parameters:\n    scenario: ranger_poacher_uav\n    mode: realtime\n    rate: 100.0\n    command_timeout: 0.5\n    max_episode_len: 20\n    episodes: 3\n/**/policy:\n  ros__parameters:\n    scenario: ranger_poacher_uav\n    explore: false\n",
    )
    .unwrap();
    let log = launch(
        63,
        &[
            "deploy",
            "--params-file",
            path(&params),
            "--weights",
            path(&run),
        ],
    );
    assert!(log.contains(" 3 episodes in "), "{log}");
    let sim = log
        .lines()
        .find(|l| l.contains("[/simulator] stopped after"))
        .unwrap_or_else(|| panic!("no simulator summary:\n{log}"));
    let steps = number_after(sim, "stopped after ").unwrap();
    // The weights came from the file, not from a trainer; every policy answered (most of
    // its observations: a best-effort reader may lose one, and the last may come as the
    // launcher stops it).
    let policies: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("/policy] stopped:"))
        .collect();
    assert_eq!(policies.len(), 3, "{log}");
    for line in policies {
        assert!(line.contains("0 weight messages"), "{line}");
        let commands = number_after(line, "stopped: ").unwrap();
        assert!(
            2 * commands >= steps && commands > 0,
            "{steps} steps: {line}"
        );
    }
}

#[test]
fn a_composed_lockstep_deployment_plays_the_episodes_separate_processes_play() {
    let _g = lock();
    let dir = scratch("graph-composed");
    let run = trained(&dir);
    let params = dir.join("lockstep.yaml");
    std::fs::write(
        &params,
        "/**/simulator:\n  ros__parameters:\n    scenario: ranger_poacher_uav\n    mode: lockstep\n    command_timeout: 5.0\n    max_episode_len: 25\n    episodes: 12\n/**/policy:\n  ros__parameters:\n    scenario: ranger_poacher_uav\n    explore: false\n",
    )
    .unwrap();
    let args = [
        "deploy",
        "--params-file",
        path(&params),
        "--weights",
        path(&run),
    ];
    // Deterministic actions in lock-step: the same episodes whichever way samples travel.
    let episodes = |log: &str| -> Vec<String> {
        log.lines()
            .filter(|l| l.starts_with("[/simulator] episode "))
            .map(|l| l.to_string())
            .collect()
    };
    let apart = launch(73, &args);
    let composed = launch(73, &[&args[..], &["--composed"]].concat());
    assert!(composed.contains("4 nodes in one process"), "{composed}");
    assert_eq!(episodes(&apart).len(), 12, "{apart}");
    assert_eq!(
        episodes(&composed),
        episodes(&apart),
        "{composed}\n---\n{apart}"
    );
    assert_eq!(simulator_steps(&composed), simulator_steps(&apart));
    assert!(composed.contains("0 commands missed"), "{composed}");
    // A policy answers an observation of a stamp it has answered with its command again
    // ("repeated"). Without duplicates that happens only when the simulator sent the
    // observation again (an agent silent for 50 ms: a lost command, or a slow thread); an
    // observation handed over in process and also taken from DDS would be one every step.
    let sim = composed
        .lines()
        .find(|l| l.contains("[/simulator] stopped after"))
        .unwrap_or_else(|| panic!("{composed}"));
    let resent = number_before(sim, " observations sent again").unwrap();
    let repeated: Vec<u64> = composed
        .lines()
        .filter(|l| l.contains("/policy] stopped:"))
        .map(|l| number_after(l, " commands (").unwrap())
        .collect();
    assert_eq!(repeated.len(), 3, "{composed}");
    assert!(repeated.iter().sum::<u64>() <= resent, "{composed}");
}

#[test]
fn a_composed_training_launch_writes_its_run_and_a_failing_node_fails_it() {
    let _g = lock();
    let dir = scratch("graph-composed-train");
    let run = dir.join("run");
    let log = launch_small(
        74,
        &[
            "--composed",
            "--worlds",
            "1",
            "--episodes",
            "30",
            "--out",
            path(&run),
        ],
    );
    assert!(log.contains("5 nodes in one process"), "{log}");
    assert!(log.contains("finished after 30 episodes"), "{log}");
    assert_eq!(curve_blocks(&run), 3, "{log}");
    for (node, v) in final_versions(&log) {
        assert!(
            v.is_some_and(|v| v >= 5),
            "{node} saw weights {v:?}:\n{log}"
        );
    }
    let o = maddpg_in(
        74,
        &[
            "launch",
            "simple",
            "--composed",
            "--episodes",
            "20",
            "--out",
            "/proc/maddpg-graph/run",
        ],
    );
    let failed = text(&o);
    assert_eq!(
        o.status.code(),
        Some(1),
        "a failure while running:\n{failed}"
    );
    assert!(failed.contains("/trainer failed: "), "{failed}");
    assert!(failed.contains("/proc/maddpg-graph/run"), "{failed}");
}

#[test]
fn a_policy_node_killed_mid_run_rejoins_and_gets_the_latest_weights() {
    let _g = lock();
    let domain = 64;
    let dir = scratch("graph-restart");
    let run = dir.join("run");
    let trainer_args = small_trainer(1500, 50, &run, &["progress:=true"]);
    let mut trainer = spawn_node(domain, &trainer_args, &dir.join("trainer.log"));
    let sim_args = node_args(
        "simulator",
        &[
            "max_episode_len:=10",
            "episodes:=1500",
            "wait_for_trainer:=true",
            "command_timeout:=0.2",
        ],
    );
    let mut sim = spawn_node(domain, &sim_args, &dir.join("simulator.log"));
    let policy = |agent: &str, log: &str| {
        let ns = format!("__ns:=/{agent}");
        spawn_node(domain, &["policy", "--ros-args", "-r", &ns], &dir.join(log))
    };
    let mut poacher = policy("poacher", "poacher.log");
    let mut ranger = policy("ranger", "ranger1.log");
    let mut uav = policy("uav", "uav.log");

    // Mid-run: the first curve block is written once 50 episodes are done.
    let start = Instant::now();
    while !run.join("curve.csv").is_file() {
        assert!(start.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(50));
    }
    ranger.kill().unwrap();
    ranger.wait().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let mut ranger2 = policy("ranger", "ranger2.log");
    let status = wait_for_exit(&mut trainer, "the trainer did not finish");
    let _ = sim.wait();
    for c in [&mut poacher, &mut ranger2, &mut uav] {
        interrupt(c);
    }
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    let (tlog, slog, r2) = (
        read("trainer.log"),
        read("simulator.log"),
        read("ranger2.log"),
    );
    assert!(status.success(), "{tlog}");
    assert!(tlog.contains("finished after 1500 episodes"), "{tlog}");
    assert!(run.join("policy.safetensors").is_file());
    // The new node ends with the trainer's latest weights, as the nodes that never left.
    let latest = |log: &str| final_versions(log).first().and_then(|(_, v)| *v);
    let (p, u) = (read("poacher.log"), read("uav.log"));
    assert!(latest(&r2).is_some_and(|v| v > 0), "{r2}");
    assert_eq!(latest(&r2), latest(&p), "{r2}\n{p}");
    assert_eq!(latest(&r2), latest(&u), "{r2}\n{u}");
    let commands = number_after(&r2, "stopped: ").unwrap_or_else(|| panic!("{r2}"));
    assert!(commands > 100, "the restarted ranger drove: {r2}");
    assert!(slog.contains(" 1500 episodes in "), "{slog}");
}

#[test]
fn a_realtime_simulator_keeps_running_through_a_dead_policy_and_picks_it_up_again() {
    let _g = lock();
    let domain = 65;
    let dir = scratch("graph-realtime-death");
    let run = trained(&dir);
    let weights = format!("weights_file:={}", path(&run));
    let policy = |agent: &str, log: &str| {
        let ns = format!("__ns:=/{agent}");
        spawn_node(
            domain,
            &["policy", "--ros-args", "-r", &ns, "-p", &weights],
            &dir.join(log),
        )
    };
    let mut poacher = policy("poacher", "poacher.log");
    let mut ranger = policy("ranger", "ranger1.log");
    let mut uav = policy("uav", "uav.log");
    // Real time at 50 steps/s, until stopped: every stage below waits for the line that
    // says it happened, so a loaded machine only makes the test slower.
    let sim_log = dir.join("simulator.log");
    let sim_args = node_args(
        "simulator",
        &[
            "mode:=realtime",
            "rate:=50.0",
            "command_timeout:=0.2",
            "max_episode_len:=50",
            "episodes:=0",
        ],
    );
    let mut sim = spawn_node(domain, &sim_args, &sim_log);
    let slog = || std::fs::read_to_string(&sim_log).unwrap_or_default();
    // The simulator warns of an agent that falls silent, so the ranger must have been
    // heard before it is killed.
    wait_in_log(&sim_log, "first cmd_vel from ranger");
    ranger.kill().unwrap();
    ranger.wait().unwrap();
    wait_in_log(&sim_log, "no cmd_vel from ranger");
    assert!(
        sim.try_wait().unwrap().is_none(),
        "the simulator kept running without the ranger:\n{}",
        slog()
    );
    let mut ranger2 = policy("ranger", "ranger2.log");
    wait_in_log(&sim_log, "ranger is commanding again");
    assert!(
        sim.try_wait().unwrap().is_none(),
        "the simulator ran on with the new ranger:\n{}",
        slog()
    );
    interrupt(&mut sim);
    let status = sim.wait().unwrap();
    for c in [&mut poacher, &mut ranger2, &mut uav] {
        interrupt(c);
    }
    let log = slog();
    assert!(status.success(), "{log}");
    let steps = number_after(&log, "stopped after ").unwrap_or(0);
    assert!(steps > 0, "{log}");
    let r2 = std::fs::read_to_string(dir.join("ranger2.log")).unwrap_or_default();
    let commands = number_after(&r2, "stopped: ").unwrap_or(0);
    assert!(commands > 0, "the restarted ranger drove again: {r2}");
}

#[test]
fn a_trainer_killed_again_and_again_resumes_from_its_checkpoint_and_the_curve_has_no_gap() {
    let _g = lock();
    let domain = 66;
    let dir = scratch("graph-trainer-resume");
    let run = dir.join("run");
    let first = small_trainer(400, 20, &run, &[]);
    let mut trainer = spawn_node(domain, &first, &dir.join("trainer0.log"));
    // The simulator plays until stopped; the trainer decides when the run is over. In
    // real time at 400 steps/s the run's 400 episodes take 10 s however fast the machine
    // is (load only slows it), so the three kills below come well inside it.
    let sim_args = node_args(
        "simulator",
        &[
            "max_episode_len:=10",
            "wait_for_trainer:=true",
            "mode:=realtime",
            "rate:=400.0",
        ],
    );
    let mut sim = spawn_node(domain, &sim_args, &dir.join("simulator.log"));
    let mut policies = spawn_policies(domain, &dir);
    let blocks = || curve_blocks(&run);
    // Each trainer is killed at a random moment once it has written a block more than
    // the one before it left, then started again with resume:=true.
    let mut kills = 0;
    let mut at_kills = Vec::new();
    for delay_ms in kill_moments(3, 400) {
        let before = blocks();
        let start = Instant::now();
        while blocks() <= before && trainer.try_wait().unwrap().is_none() {
            assert!(start.elapsed() < Duration::from_secs(60), "no progress");
            std::thread::sleep(Duration::from_millis(10));
        }
        if !kill_after(&mut trainer, delay_ms) {
            break;
        }
        kills += 1;
        at_kills.push(blocks());
        let again = small_trainer(400, 20, &run, &["resume:=true"]);
        let log = dir.join(format!("trainer{kills}.log"));
        trainer = spawn_node(domain, &again, &log);
    }
    let status = wait_for_exit(&mut trainer, "the last trainer did not finish");
    interrupt(&mut sim);
    for p in policies.iter_mut() {
        interrupt(p);
    }
    let last = std::fs::read_to_string(dir.join(format!("trainer{kills}.log"))).unwrap_or_default();
    assert!(status.success(), "{last}");
    assert!(
        kills >= 2,
        "killed {kills} times (blocks at each kill {at_kills:?})"
    );
    assert!(
        last.contains("resumed") && last.contains("finished after 400 episodes"),
        "{last}"
    );
    // One row per block of 20 episodes, 20 to 400: the blocks before each kill kept,
    // none repeated, none missing.
    let curve = std::fs::read_to_string(run.join("curve.csv")).unwrap();
    let episodes: Vec<u64> = curve
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(
        episodes,
        (1..=20).map(|k| 20 * k).collect::<Vec<_>>(),
        "after {kills} kills at blocks {at_kills:?}: {curve}"
    );
    assert!(run.join("policy.safetensors").is_file());
}

#[test]
fn a_simulator_killed_mid_run_is_replaced_and_the_trainer_takes_the_new_one() {
    let _g = lock();
    let domain = 67;
    let dir = scratch("graph-simulator-restart");
    let run = dir.join("run");
    let args = small_trainer(300, 20, &run, &["stream_handover:=0.5"]);
    let mut trainer = spawn_node(domain, &args, &dir.join("trainer.log"));
    let sim_args = node_args(
        "simulator",
        &["max_episode_len:=10", "wait_for_trainer:=true"],
    );
    // The first simulator plays 100 of the 300 episodes and can never finish the run
    // alone, so it is killed mid-run however late this test gets to it.
    let first = [&sim_args[..], &["-p".into(), "episodes:=100".into()]].concat();
    let mut sim = spawn_node(domain, &first, &dir.join("simulator1.log"));
    let mut policies = spawn_policies(domain, &dir);
    let blocks = || curve_blocks(&run);
    let start = Instant::now();
    while blocks() < 2 {
        assert!(start.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(10));
    }
    // Mid-episode, or lingering after its 100: the new simulator plays the same stream id
    // from its first episode, and the trainer drops a dead one's open episode.
    sim.kill().unwrap();
    sim.wait().unwrap();
    let at_kill = blocks();
    let mut sim2 = spawn_node(domain, &sim_args, &dir.join("simulator2.log"));
    let status = wait_for_exit(&mut trainer, "the trainer did not finish");
    interrupt(&mut sim2);
    for p in policies.iter_mut() {
        interrupt(p);
    }
    let log = std::fs::read_to_string(dir.join("trainer.log")).unwrap_or_default();
    assert!(status.success(), "{log}");
    assert!(log.contains("finished after 300 episodes"), "{log}");
    assert!(log.contains("has a new publisher"), "{log}");
    assert!(
        at_kill <= 5,
        "the first simulator's 100 episodes made {at_kill} of the 15 blocks"
    );
    let curve = std::fs::read_to_string(run.join("curve.csv")).unwrap();
    assert_eq!(curve.lines().count(), 16, "{curve}");
}

#[test]
fn a_launch_whose_node_fails_while_running_exits_1() {
    let _g = lock();
    // The plan is sound, so the nodes start; the trainer cannot make its run folder.
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_maddpg"));
    dds_env(&mut cmd, 69).args([
        "launch",
        "simple",
        "--episodes",
        "20",
        "--out",
        "/proc/maddpg-graph/run",
    ]);
    let (status, log) = common::Watched::spawn(&mut cmd).wait();
    assert_eq!(status.code(), Some(1), "a failure while running:\n{log}");
    assert!(log.contains("/proc/maddpg-graph/run"), "{log}");
}

#[test]
fn a_launch_with_a_bad_value_or_missing_weights_starts_nothing_and_says_so_once() {
    let dir = scratch("graph-bad-launch");
    let missing = dir.join("no-such-run");
    for (args, says) in [
        (
            vec!["launch", "deploy", "--weights", path(&missing)],
            "/poacher/policy: parameter 'weights_file'",
        ),
        (
            vec!["launch", "--set", "gamma=2.0"],
            "command line: invalid configuration: gamma must be in [0, 1]",
        ),
        (vec!["launch", "--set", "lr 0.5"], "expected NAME:=VALUE"),
    ] {
        let o = maddpg_in(68, &args);
        let log = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}:\n{log}");
        assert!(log.contains(says), "{args:?}:\n{log}");
        assert_eq!(log.matches("error:").count(), 1, "one error:\n{log}");
        // No node ran: each would have printed a line under its name.
        assert!(!log.contains("[/"), "a node started:\n{log}");
    }
}
