//! `maddpg launch`: the graph as separate processes (trainer, simulators, one policy node
//! per agent and stream) on the local DDS domain, started from a preset parameter file,
//! watched until the run is done, and every child stopped at the end or on Ctrl-C.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use maddpg_learn::settings::{TrainParams, resolve_values};
use maddpg_params::Params;
use maddpg_world::GameName;
use serde_json::Value;

use crate::security::{self, GraphRole};
use crate::{NodeKind, RosEnv};

/// The presets in `params/`: name, file, what it is.
pub const PRESETS: &[(&str, &str, &str)] = &[
    (
        "ranger_poacher_uav",
        "graph_ranger_poacher_uav.yaml",
        "train ranger_poacher_uav with the original reward (3000 episodes)",
    ),
    (
        "shaped",
        "graph_shaped.yaml",
        "train ranger_poacher_uav with the shaped reward",
    ),
    ("simple", "graph_simple.yaml", "train simple (1 agent)"),
    (
        "deploy",
        "graph_deploy.yaml",
        "play a finished run's policies, no trainer (give --weights RUN)",
    ),
];

/// Worlds each simulator steps at once when training, unless `--worlds` says otherwise:
/// the fastest measured on 2 cores for the same learning (README, Speed). Deployment,
/// real time and recording play one world per simulator, on the per-robot topics.
pub const TRAINING_WORLDS: usize = 64;

/// Why a launch failed.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// A bad preset, file or option.
    #[error("{0}")]
    Setup(String),
    /// A child could not start or failed.
    #[error("{0}")]
    Child(String),
}

/// What to start.
#[derive(Debug, Clone)]
pub struct LaunchSpec {
    /// The parameter file with entries for `trainer` (absent: deployment), `simulator` and `policy`.
    pub params_file: PathBuf,
    /// Simulator streams, each with its own policy nodes.
    pub streams: usize,
    /// Worlds per simulator (training; `None`: [`TRAINING_WORLDS`], deployment 1).
    pub worlds: Option<usize>,
    /// Deployment: the run folder or policy file the policy nodes load.
    pub weights: Option<PathBuf>,
    /// `-p name:=value` for the trainer (training parameters, `run_dir`).
    pub trainer_overrides: Vec<String>,
    /// Episodes to play per simulator in deployment (0: the file's).
    pub deploy_episodes: u64,
    /// Record each simulator's run as a rosbag2 bag: this folder, or `<folder>_s<k>` per
    /// stream when there are several.
    pub record: Option<PathBuf>,
    /// Run every node secured (SROS2, Enforce) with its enclave from this keystore.
    pub keystore: Option<PathBuf>,
}

/// One process of the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct ChildPlan {
    /// What it is, e.g. `/s2/ranger/policy`.
    pub label: String,
    /// The arguments after the program: `node <kind> --ros-args ...`.
    pub args: Vec<String>,
    /// The run is over when every process marked `main` has exited.
    pub main: bool,
    /// What it is in the graph (its SROS2 enclave and permissions follow from it).
    pub role: GraphRole,
    /// Environment variables it gets on top of the launcher's (security's).
    pub env: Vec<(String, String)>,
    /// The launcher's variables it does not get (an enclave override, which would give
    /// every secured node the same identity).
    pub env_remove: Vec<String>,
}

/// The worlds each simulator of `spec` steps: `--worlds`, else [`TRAINING_WORLDS`] when
/// `training` (one in real time or recording), else one (a deployment).
pub fn worlds_per_simulator(spec: &LaunchSpec, training: bool) -> Result<usize, LaunchError> {
    let file = spec.params_file.display();
    Ok(match (spec.worlds, training) {
        (Some(0), _) => {
            return Err(LaunchError::Setup("--worlds must be at least 1".into()));
        }
        (Some(n), false) if n > 1 => {
            return Err(LaunchError::Setup(format!(
                "{file} is a deployment (no trainer entry), which plays one world per simulator on the per-robot topics: --worlds is for training"
            )));
        }
        (Some(n), _) => n,
        // Real time and recording take one world's per-robot topics.
        (None, true) if spec.record.is_some() || simulators_in_real_time(&spec.params_file) => 1,
        (None, true) => TRAINING_WORLDS,
        (None, false) => 1,
    })
}

/// The file of preset `name`, looked for in each of `dirs`.
pub fn preset_file(name: &str, dirs: &[PathBuf]) -> Result<PathBuf, LaunchError> {
    let known = || {
        PRESETS
            .iter()
            .map(|(n, _, what)| format!("{n} ({what})"))
            .collect::<Vec<_>>()
            .join("; ")
    };
    let (_, file, _) = PRESETS.iter().find(|(n, _, _)| *n == name).ok_or_else(|| {
        LaunchError::Setup(format!("unknown preset '{name}'; presets: {}", known()))
    })?;
    dirs.iter()
        .map(|d| d.join(file))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            LaunchError::Setup(format!(
                "preset file {file} not found in {:?}; run from the repository or give --params-file",
                dirs
            ))
        })
}

fn entries(path: &Path) -> Result<Vec<String>, LaunchError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| LaunchError::Setup(format!("{}: cannot read: {e}", path.display())))?;
    let doc: Value = serde_norway::from_str(&text)
        .map_err(|e| LaunchError::Setup(format!("{}: not valid YAML: {e}", path.display())))?;
    match doc {
        Value::Object(m) => Ok(m.keys().cloned().collect()),
        _ => Err(LaunchError::Setup(format!(
            "{}: expected a table of nodes",
            path.display()
        ))),
    }
}

/// Whether the file's simulators run in real time (`mode: realtime`), which steps one
/// world. A file without a simulator entry has them in lockstep, their default.
fn simulators_in_real_time(path: &Path) -> bool {
    maddpg_learn::settings::read_ros_params(path, "simulator")
        .is_ok_and(|p| p.get("mode").and_then(Value::as_str) == Some("realtime"))
}

fn simulator_scenario(path: &Path) -> Result<GameName, LaunchError> {
    let p = maddpg_learn::settings::read_ros_params(path, "simulator")
        .map_err(|e| LaunchError::Setup(e.to_string()))?;
    let s = p
        .get("scenario")
        .and_then(Value::as_str)
        .unwrap_or(GameName::DEFAULT.as_str());
    s.parse()
        .map_err(|e| LaunchError::Setup(format!("{}: simulator scenario: {e}", path.display())))
}

/// The processes to start for `spec`. In training the simulators take the trainer's game,
/// seed, episode length, reward and share of the episodes, so they cannot disagree.
pub fn plan(spec: &LaunchSpec) -> Result<(Vec<ChildPlan>, Option<TrainParams>), LaunchError> {
    let file = spec.params_file.display().to_string();
    let keys = entries(&spec.params_file)?;
    let training = keys.iter().any(|k| k == "trainer" || k == "/trainer");
    let streams = spec.streams.max(1);
    let worlds = worlds_per_simulator(spec, training)?;
    let mut out = Vec::new();
    let security_env = match &spec.keystore {
        Some(k) => security::launch_env(
            &std::path::absolute(k)
                .map_err(|e| LaunchError::Setup(format!("--keystore {}: {e}", k.display())))?,
        ),
        None => Vec::new(),
    };
    let node = |kind: &str, ns: &str, extra: Vec<String>, main: bool, role: GraphRole| {
        let label = role.fully_qualified_name();
        let mut args = vec![
            "node".to_string(),
            kind.to_string(),
            "--ros-args".to_string(),
            "--params-file".to_string(),
            file.clone(),
        ];
        if ns != "/" {
            args.extend(["-r".into(), format!("__ns:={ns}")]);
        }
        if spec.keystore.is_some() {
            args.extend(["--enclave".into(), role.enclave()]);
        }
        for p in extra {
            args.extend(["-p".into(), p]);
        }
        ChildPlan {
            label,
            args,
            main,
            role,
            env: security_env.clone(),
            env_remove: match spec.keystore {
                Some(_) => vec![security::ENCLAVE_OVERRIDE_VAR.to_string()],
                None => Vec::new(),
            },
        }
    };
    let (game, train) = if training {
        // The training parameters settle the simulators' game, seed and shares; the
        // trainer node's own (run_dir, resume, ...) are checked with the node (`check`).
        let training_names = TrainParams::names();
        let overrides = spec
            .trainer_overrides
            .iter()
            .map(|o| maddpg_learn::settings::parse_override(o))
            .filter(|o| {
                o.as_ref()
                    .map_or(true, |(name, _)| training_names.iter().any(|n| n == name))
            })
            .collect::<Result<_, _>>()
            .map_err(|e| LaunchError::Setup(e.to_string()))?;
        let from_file: std::collections::BTreeMap<String, Value> =
            maddpg_learn::settings::read_ros_params(&spec.params_file, "trainer")
                .map_err(|e| LaunchError::Setup(e.to_string()))?
                .into_iter()
                .filter(|(name, _)| training_names.iter().any(|n| n == name))
                .collect();
        let p = resolve_values(&from_file, &file, &overrides)
            .map_err(|e| LaunchError::Setup(e.to_string()))?;
        let mut extra = spec.trainer_overrides.clone();
        extra.push("progress:=true".into());
        out.push(node("trainer", "/", extra, true, GraphRole::Trainer));
        (p.scenario, Some(p))
    } else {
        if spec.weights.is_none() {
            return Err(LaunchError::Setup(format!(
                "{file} has no trainer entry (a deployment): give --weights RUN_FOLDER"
            )));
        }
        (simulator_scenario(&spec.params_file)?, None)
    };
    for s in 0..streams {
        let ns = if streams == 1 {
            "/".to_string()
        } else {
            format!("/s{}", s + 1)
        };
        let mut sim = vec![format!("scenario:={game}"), format!("stream_index:={s}")];
        if let Some(p) = &train {
            let share =
                p.episodes / streams as u64 + u64::from((s as u64) < p.episodes % streams as u64);
            sim.extend([
                format!("seed:={}", p.seed),
                format!("max_episode_len:={}", p.max_episode_len),
                format!("reward:={}", p.reward),
                format!("gamma:={}", p.gamma),
                format!("episodes:={share}"),
                "wait_for_trainer:=true".into(),
                format!("worlds:={worlds}"),
            ]);
        } else {
            // A deployment plays for a minute or so with nothing else to say: a line per
            // episode, unless the file says otherwise (the speed benchmark does).
            let sim_fqn = if ns == "/" {
                "simulator".to_string()
            } else {
                format!("{}/simulator", ns.trim_start_matches('/'))
            };
            let file_sets_progress =
                maddpg_learn::settings::read_ros_params(&spec.params_file, &sim_fqn)
                    .is_ok_and(|v| v.contains_key("progress"));
            if !file_sets_progress {
                sim.push("progress:=true".into());
            }
            if spec.deploy_episodes > 0 {
                sim.push(format!("episodes:={}", spec.deploy_episodes));
            }
        }
        if let Some(dir) = &spec.record {
            let dir = if streams == 1 {
                dir.display().to_string()
            } else {
                format!("{}_s{}", dir.display(), s + 1)
            };
            sim.push(format!("record:={dir}"));
        }
        let stream = GraphRole::Simulator {
            stream: ns.clone(),
            agents: game.agent_names().iter().map(|a| a.to_string()).collect(),
        };
        // In deployment the simulators end the run; in training the trainer does.
        out.push(node("simulator", &ns, sim, !training, stream));
        for agent in game.agent_names() {
            let pns = if ns == "/" {
                format!("/{agent}")
            } else {
                format!("{ns}/{agent}")
            };
            let mut p = vec![format!("scenario:={game}"), format!("agent:={agent}")];
            if let Some(w) = &spec.weights {
                p.push(format!("weights_file:={}", w.display()));
                p.push("explore:=false".into());
            }
            if let Some(t) = &train {
                p.push(format!("seed:={}", t.seed.wrapping_add(1000 * s as u64)));
                // The exploration noise is the policies' to draw: the trainer's value
                // (file or --set) reaches them as it reaches the trainer.
                p.push(format!("tanh_noise_std:={}", t.tanh_noise_std));
                if worlds > 1 {
                    p.push("inputs:=observation_batch".into());
                }
            }
            let role = GraphRole::Policy {
                stream: ns.clone(),
                agent: agent.to_string(),
            };
            out.push(node("policy", &pns, p, false, role));
        }
    }
    Ok((out, train))
}

/// A `--set` value as the `-p` argument a node takes: `name:=value` as it is, or
/// `name=value` (the `maddpg train -p` spelling) turned into it.
pub fn ros_override(text: &str) -> Result<String, LaunchError> {
    let is_name = |n: &str| {
        !n.is_empty()
            && n.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.')
    };
    if let Some((name, _)) = text.split_once(":=").filter(|(n, _)| is_name(n)) {
        return Ok(format!("{name}:={}", &text[name.len() + 2..]));
    }
    if let Some((name, value)) = text.split_once('=').filter(|(n, _)| is_name(n)) {
        return Ok(format!("{name}:={value}"));
    }
    Err(LaunchError::Setup(format!(
        "--set {text:?}: expected NAME:=VALUE (or NAME=VALUE), e.g. --set lr:=0.005"
    )))
}

/// Checks every process of `plan` as it would check itself at start (parameters, files,
/// weights, a checkpoint to resume), without starting any or opening DDS: the first
/// refusal, named with its process.
pub fn check(plan: &[ChildPlan], env: RosEnv) -> Result<(), LaunchError> {
    for c in plan {
        let (kind, args) = c.node()?;
        kind.check(args, env)
            .map_err(|e| LaunchError::Setup(format!("{}: {e}", c.label)))?;
    }
    Ok(())
}

impl ChildPlan {
    /// The node this process runs and its arguments after `node <kind>`.
    fn node(&self) -> Result<(NodeKind, Vec<OsString>), LaunchError> {
        let kind = self
            .args
            .get(1)
            .and_then(|k| NodeKind::from_name(k))
            .ok_or_else(|| {
                LaunchError::Setup(format!("{}: not a node: {:?}", self.label, self.args))
            })?;
        Ok((kind, self.args[2..].iter().map(OsString::from).collect()))
    }
}

struct Running {
    plan: ChildPlan,
    child: Child,
    status: Option<ExitStatus>,
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on a pid this process spawned and has not reaped yet.
    unsafe {
        libc::kill(child.id() as libc::pid_t, sig);
    }
}

fn stop_all(running: &mut [Running]) {
    for r in running.iter().filter(|r| r.status.is_none()) {
        signal(&r.child, libc::SIGINT);
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        let mut alive = false;
        for r in running.iter_mut().filter(|r| r.status.is_none()) {
            match r.child.try_wait() {
                Ok(Some(s)) => r.status = Some(s),
                _ => alive = true,
            }
        }
        if !alive {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    for r in running.iter_mut().filter(|r| r.status.is_none()) {
        let _ = r.child.kill();
        r.status = r.child.wait().ok();
    }
}

/// Starts every child of `plan` (program `exe`), waits until the main ones exit (or one
/// fails, or `stop` is set), then stops the others. Every child is stopped on return.
pub fn supervise(exe: &Path, plan: Vec<ChildPlan>, stop: &AtomicBool) -> Result<(), LaunchError> {
    let mut running: Vec<Running> = Vec::with_capacity(plan.len());
    for p in plan {
        let mut command = Command::new(exe);
        command
            .args(p.args.iter().map(OsString::from))
            .envs(p.env.iter().map(|(k, v)| (k, v)));
        for var in &p.env_remove {
            command.env_remove(var);
        }
        match command.spawn() {
            Ok(child) => running.push(Running {
                plan: p,
                child,
                status: None,
            }),
            Err(e) => {
                stop_all(&mut running);
                return Err(LaunchError::Child(format!("cannot start {}: {e}", p.label)));
            }
        }
    }
    let result = loop {
        if stop.load(Ordering::Relaxed) {
            break Err(LaunchError::Child("stopped by Ctrl-C".into()));
        }
        let mut failed = None;
        for r in running.iter_mut().filter(|r| r.status.is_none()) {
            if let Ok(Some(s)) = r.child.try_wait() {
                r.status = Some(s);
                if !s.success() && failed.is_none() {
                    failed = Some(format!("{} exited with {s}", r.plan.label));
                }
            }
        }
        if let Some(f) = failed {
            break Err(LaunchError::Child(f));
        }
        let mains_done = running
            .iter()
            .filter(|r| r.plan.main)
            .all(|r| r.status.is_some());
        if mains_done {
            break Ok(());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    stop_all(&mut running);
    result
}

/// Runs every node of `plan` on a thread of this process, like the nodes of a ROS 2
/// component container (`maddpg launch --composed`): each node keeps its own participant, name, topics and
/// parameters, and samples between them are handed over in process ([`crate::intra`])
/// instead of crossing loopback UDP. Waits as [`supervise`] does: until the main nodes are
/// done (or one fails, or `stop` is set), then stops the others.
pub fn run_composed(plan: Vec<ChildPlan>, stop: &AtomicBool) -> Result<(), LaunchError> {
    let mut nodes = Vec::with_capacity(plan.len());
    for p in plan {
        if !p.env.is_empty() {
            return Err(LaunchError::Setup(format!(
                "{}: a composed launch runs every node in one process, which has one DDS Security identity, and a secured launch gives each node its own enclave: leave out --composed or --keystore",
                p.label
            )));
        }
        let (kind, args) = p.node()?;
        nodes.push((p, kind, args, AtomicBool::new(false)));
    }
    crate::intra::enable();
    std::thread::scope(|scope| {
        let mut running = Vec::with_capacity(nodes.len());
        for (p, kind, args, own_stop) in &nodes {
            let thread = std::thread::Builder::new()
                .name(p.label.clone())
                .spawn_scoped(scope, move || kind.run(args.clone(), own_stop));
            match thread {
                Ok(t) => running.push(Some(t)),
                Err(e) => {
                    nodes
                        .iter()
                        .for_each(|n| n.3.store(true, Ordering::Relaxed));
                    return Err(LaunchError::Child(format!("cannot start {}: {e}", p.label)));
                }
            }
        }
        let result = loop {
            if stop.load(Ordering::Relaxed) {
                break Err(LaunchError::Child("stopped by Ctrl-C".into()));
            }
            let mut failed = None;
            for (slot, (p, ..)) in running.iter_mut().zip(&nodes) {
                if !slot.as_ref().is_some_and(|t| t.is_finished()) {
                    continue;
                }
                let outcome = slot.take().map(|t| t.join());
                let why = match outcome {
                    Some(Ok(Err(e))) => {
                        let chain = crate::executable::error_chain(&e);
                        eprintln!("{}: error: {chain}", p.label);
                        Some(format!("{} failed: {chain}", p.label))
                    }
                    Some(Err(_)) => Some(format!("{} panicked", p.label)),
                    _ => None,
                };
                failed = failed.or(why);
            }
            if let Some(f) = failed {
                break Err(LaunchError::Child(f));
            }
            let mains_done = running
                .iter()
                .zip(&nodes)
                .all(|(slot, (p, ..))| !p.main || slot.is_none());
            if mains_done {
                break Ok(());
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        nodes
            .iter()
            .for_each(|n| n.3.store(true, Ordering::Relaxed));
        // As `supervise` kills a child that outlives its SIGINT by 5 s: a node stuck in DDS
        // must not hold the launch (a thread cannot be killed; the process ends instead).
        let deadline = Instant::now() + Duration::from_secs(5);
        while running.iter().flatten().any(|t| !t.is_finished()) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        let stuck: Vec<&str> = running
            .iter()
            .zip(&nodes)
            .filter(|(t, _)| t.as_ref().is_some_and(|t| !t.is_finished()))
            .map(|(_, (p, ..))| p.label.as_str())
            .collect();
        if !stuck.is_empty() {
            eprintln!(
                "launch: {} did not stop within 5 s of being told to; ending the process",
                stuck.join(", ")
            );
            if let Err(e) = &result {
                eprintln!("launch: error: {e}");
            }
            std::process::exit(if result.is_ok() { 0 } else { 1 });
        }
        for t in running.into_iter().flatten() {
            let _ = t.join();
        }
        result
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo_params() -> Vec<PathBuf> {
        vec![Path::new(env!("CARGO_MANIFEST_DIR")).join("../params")]
    }

    /// A launch of the shipped preset `preset` as `maddpg launch PRESET` plans it: one
    /// stream, no option given.
    fn spec_of(preset: &str) -> LaunchSpec {
        LaunchSpec {
            params_file: preset_file(preset, &repo_params()).unwrap(),
            streams: 1,
            worlds: None,
            weights: None,
            trainer_overrides: vec![],
            deploy_episodes: 0,
            record: None,
            keystore: None,
        }
    }

    #[test]
    fn training_steps_many_worlds_unless_told_or_in_real_time_or_recording() {
        let spec = spec_of("ranger_poacher_uav");
        let worlds_of = |spec: &LaunchSpec| {
            let (plan, _) = plan(spec).unwrap();
            let arg = |label: &str, prefix: &str| {
                let child = plan.iter().find(|c| c.label == label).unwrap();
                child.args.iter().find(|a| a.starts_with(prefix)).cloned()
            };
            (
                arg("/simulator", "worlds:="),
                arg("/uav/policy", "inputs:="),
            )
        };
        let batch = Some("inputs:=observation_batch".to_string());
        let default = format!("worlds:={TRAINING_WORLDS}");
        assert_eq!(worlds_of(&spec), (Some(default), batch.clone()));
        let told = LaunchSpec {
            worlds: Some(3),
            ..spec.clone()
        };
        assert_eq!(worlds_of(&told), (Some("worlds:=3".into()), batch));
        let one = LaunchSpec {
            worlds: Some(1),
            ..spec.clone()
        };
        assert_eq!(worlds_of(&one), (Some("worlds:=1".into()), None));
        let recording = LaunchSpec {
            record: Some(PathBuf::from("bags/run")),
            ..spec.clone()
        };
        assert_eq!(worlds_of(&recording), (Some("worlds:=1".into()), None));
        let dir = std::env::temp_dir().join(format!("maddpg-launch-rt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let realtime = dir.join("realtime.yaml");
        std::fs::write(
            &realtime,
            "trainer:\n  ros__parameters:\n    episodes: 10\n/**/simulator:\n  ros__parameters:\n    mode: realtime\n",
        )
        .unwrap();
        let rt = LaunchSpec {
            params_file: realtime,
            ..spec.clone()
        };
        assert_eq!(worlds_of(&rt), (Some("worlds:=1".into()), None));
        let _ = std::fs::remove_dir_all(&dir);
        let zero = LaunchSpec {
            worlds: Some(0),
            ..spec.clone()
        };
        assert!(plan(&zero).unwrap_err().to_string().contains("at least 1"));
        let deploy = LaunchSpec {
            weights: Some(PathBuf::from("runs/x")),
            worlds: Some(4),
            ..spec_of("deploy")
        };
        let e = plan(&deploy).unwrap_err().to_string();
        assert!(e.contains("--worlds is for training"), "{e}");
    }

    #[test]
    fn training_plan_gives_simulators_the_trainers_game_and_shares() {
        let spec = LaunchSpec {
            streams: 2,
            trainer_overrides: vec!["episodes:=11".into(), "seed:=5".into()],
            record: Some(PathBuf::from("bags/run")),
            ..spec_of("ranger_poacher_uav")
        };
        let (plan, train) = plan(&spec).unwrap();
        let train = train.unwrap();
        assert_eq!((train.episodes, train.seed), (11, 5));
        let labels: Vec<&str> = plan.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(labels.len(), 1 + 2 * 4, "{labels:?}");
        assert!(labels.contains(&"/s2/uav/policy") && labels.contains(&"/s1/simulator"));
        let sims: Vec<&ChildPlan> = plan
            .iter()
            .filter(|c| c.label.ends_with("simulator"))
            .collect();
        assert!(sims[0].args.contains(&"episodes:=6".to_string()));
        assert!(sims[1].args.contains(&"episodes:=5".to_string()));
        assert!(sims[1].args.contains(&"stream_index:=1".to_string()));
        assert!(sims[1].args.contains(&"record:=bags/run_s2".to_string()));
        assert!(
            sims.iter()
                .all(|s| s.args.contains(&"seed:=5".to_string()) && !s.main)
        );
        assert!(plan[0].main && plan[0].label == "/trainer");
        let noisy = LaunchSpec {
            trainer_overrides: vec!["tanh_noise_std:=0.3".into()],
            ..spec
        };
        let (plan, _) = super::plan(&noisy).unwrap();
        let policies: Vec<&ChildPlan> = plan
            .iter()
            .filter(|c| c.label.ends_with("/policy"))
            .collect();
        assert_eq!(policies.len(), 6);
        assert!(
            policies
                .iter()
                .all(|p| p.args.contains(&"tanh_noise_std:=0.3".to_string()))
        );
    }

    #[test]
    fn a_deployment_prints_its_episodes_unless_its_file_says_not_to() {
        let deploy = |preset: &str| LaunchSpec {
            params_file: repo_params()[0].join(preset),
            streams: 2,
            worlds: None,
            weights: Some(PathBuf::from("runs/x")),
            trainer_overrides: vec![],
            deploy_episodes: 0,
            record: None,
            keystore: None,
        };
        let sims = |file: &str| -> Vec<bool> {
            let (plan, _) = plan(&deploy(file)).unwrap();
            plan.iter()
                .filter(|c| c.label.ends_with("simulator"))
                .map(|c| c.args.contains(&"progress:=true".to_string()))
                .collect()
        };
        assert_eq!(sims("graph_deploy.yaml"), [true, true]);
        assert_eq!(sims("graph_speed.yaml"), [false, false]);
    }

    #[test]
    fn set_takes_both_spellings_and_names_the_expected_one() {
        assert_eq!(ros_override("lr:=0.005").unwrap(), "lr:=0.005");
        assert_eq!(ros_override("lr=0.005").unwrap(), "lr:=0.005");
        assert_eq!(ros_override("run_dir:=/a=b").unwrap(), "run_dir:=/a=b");
        assert_eq!(ros_override("hidden=[32, 32]").unwrap(), "hidden:=[32, 32]");
        for bad in ["lr", "lr 0.5", "=3", ":=3", "a b=3"] {
            let e = ros_override(bad).unwrap_err().to_string();
            assert!(e.contains("expected NAME:=VALUE"), "{bad}: {e}");
        }
    }

    #[test]
    fn a_composed_launch_refuses_a_secured_plan_before_any_node_starts() {
        let (mut nodes, _) = plan(&spec_of("ranger_poacher_uav")).unwrap();
        nodes[1]
            .env
            .push(("ROS_SECURITY_ENABLE".into(), "true".into()));
        let stop = AtomicBool::new(false);
        let e = run_composed(nodes, &stop).unwrap_err().to_string();
        assert!(
            e.contains("one DDS Security identity") && e.contains("--composed or --keystore"),
            "{e}"
        );
        // Refused before intra-process delivery is turned on for this process.
        assert!(!crate::intra::enabled());
    }

    #[test]
    fn every_process_is_checked_before_any_starts() {
        let env = RosEnv {
            domain_id: 0,
            discovery_range: crate::DiscoveryRange::Localhost,
            localhost_only_deprecated: false,
            static_peers_unsupported: false,
        };
        let training = |overrides: &[&str]| LaunchSpec {
            trainer_overrides: overrides.iter().map(|o| o.to_string()).collect(),
            ..spec_of("ranger_poacher_uav")
        };
        let (ok, _) = plan(&training(&["lr:=0.005"])).unwrap();
        check(&ok, env).unwrap();
        // A node parameter of the trainer's, not a training one: the plan passes it on and
        // the check judges it as the node would.
        // The same for a node parameter in the file's trainer entry.
        let dir = std::env::temp_dir().join(format!("launch-check-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let with_node_params = dir.join("graph.yaml");
        std::fs::write(
            &with_node_params,
            "trainer:\n  ros__parameters:\n    status_period: 0.2\n    lr: 0.02\n/**/simulator:\n  ros__parameters:\n    mode: lockstep\n/**/policy:\n  ros__parameters:\n    explore: true\n",
        )
        .unwrap();
        let (plan_of_file, train) = plan(&LaunchSpec {
            params_file: with_node_params.clone(),
            ..training(&[])
        })
        .unwrap();
        assert_eq!(train.unwrap().lr, 0.02);
        check(&plan_of_file, env).unwrap();
        std::fs::write(
            &with_node_params,
            "trainer:\n  ros__parameters:\n    status_period: -1.0\n",
        )
        .unwrap();
        let (bad_file, _) = plan(&LaunchSpec {
            params_file: with_node_params,
            ..training(&[])
        })
        .unwrap();
        let e = check(&bad_file, env).unwrap_err().to_string();
        assert!(
            e.starts_with("/trainer: ") && e.contains("status_period"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
        let (resume, _) = plan(&training(&["resume:=true"])).unwrap();
        let e = check(&resume, env).unwrap_err().to_string();
        assert!(
            e.starts_with("/trainer: ") && e.contains("resume needs run_dir"),
            "{e}"
        );
        let (typo, _) = plan(&training(&["stream_handover:=-1.0"])).unwrap();
        let e = check(&typo, env).unwrap_err().to_string();
        assert!(e.contains("stream_handover"), "{e}");

        let deploy = LaunchSpec {
            params_file: preset_file("deploy", &repo_params()).unwrap(),
            weights: Some(PathBuf::from("/nonexistent/run")),
            ..training(&[])
        };
        let (missing, _) = plan(&deploy).unwrap();
        let e = check(&missing, env).unwrap_err().to_string();
        assert!(
            e.starts_with("/poacher/policy: parameter 'weights_file': /nonexistent/run"),
            "{e}"
        );
    }

    #[test]
    fn deployment_needs_weights_and_unknown_presets_are_named() {
        let spec = spec_of("deploy");
        let e = plan(&spec).unwrap_err().to_string();
        assert!(e.contains("--weights"), "{e}");
        let e = preset_file("tag", &repo_params()).unwrap_err().to_string();
        assert!(
            e.contains("unknown preset 'tag'") && e.contains("deploy"),
            "{e}"
        );
    }
}
