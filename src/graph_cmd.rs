//! `maddpg node` and `maddpg launch`: the ROS 2 graph. The nodes and the launcher are in
//! the `maddpg_nodes` crate; this file only reads the command line.

use std::ffi::OsString;
use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use maddpg_nodes::NodeKind;
use maddpg_nodes::executable::stop_on_signal;
use maddpg_nodes::launch::{
    ChildPlan, LaunchSpec, check, plan, preset_file, ros_override, run_composed, supervise,
};

/// Which node.
#[derive(Clone, Copy, ValueEnum)]
pub enum Kind {
    /// Steps the game; publishes observations, odometry, markers, transitions, episodes.
    Simulator,
    /// Drives one agent: observation in, cmd_vel out.
    Policy,
    /// Learns from the transitions; publishes weights and a status; writes the run folder.
    Trainer,
}

#[derive(Args)]
pub struct NodeArgs {
    /// The node to run.
    kind: Kind,
    /// Print every parameter with the value it would run with (a commented ROS 2
    /// parameter file) and exit.
    #[arg(long)]
    list_params: bool,
    /// ROS 2 arguments: --ros-args -p name:=value -r __ns:=/x -r __node:=y --params-file F.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    ros_args: Vec<OsString>,
}

pub fn node(args: &NodeArgs) -> Result<()> {
    let kind = match args.kind {
        Kind::Simulator => NodeKind::Simulator,
        Kind::Policy => NodeKind::Policy,
        Kind::Trainer => NodeKind::Trainer,
    };
    maddpg_nodes::executable::run(kind, args.list_params, args.ros_args.clone())?;
    Ok(())
}

#[derive(Args)]
pub struct LaunchArgs {
    /// Preset in params/: ranger_poacher_uav (default), shaped, simple, deploy.
    #[arg(default_value = "ranger_poacher_uav")]
    preset: String,
    /// Use this parameter file instead of the preset's.
    #[arg(long)]
    params_file: Option<PathBuf>,
    /// Simulator streams feeding the one trainer (each with its own policy nodes).
    #[arg(long, default_value_t = 1)]
    streams: usize,
    /// Worlds each simulator steps at once when training (one message per agent and step
    /// for all; default 64, 1 in real time or recording); 1: the per-robot topics.
    /// Deployment plays one.
    #[arg(long)]
    worlds: Option<usize>,
    /// Deployment: the run folder (or policy.safetensors) whose policies play.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Training: the run folder to write (default: a new runs/<scenario>-NNN), as `train --out`.
    #[arg(long, visible_alias = "run-dir")]
    out: Option<PathBuf>,
    /// Training: episodes in all; deployment: episodes per simulator.
    #[arg(long)]
    episodes: Option<u64>,
    /// Training: the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Training: any other trainer parameter, `name:=value` or `name=value` (repeatable).
    #[arg(long = "set", value_name = "NAME:=VALUE")]
    set: Vec<String>,
    /// Record the run as a rosbag2 bag (MCAP) in this new folder (`<folder>_s<k>` per
    /// stream): what `ros2 bag play` and Foxglove open.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Run every node secured (SROS2 DDS Security, enforced), each with its own enclave
    /// from this keystore; the keystore and any enclave it lacks are made first.
    #[arg(long)]
    keystore: Option<PathBuf>,
    /// Run every node in this one process, as a ROS 2 component container: the same nodes
    /// and topics, with samples between them handed over in process (faster lock-step).
    #[arg(long, conflicts_with = "keystore")]
    composed: bool,
}

pub fn launch(args: &LaunchArgs) -> Result<()> {
    let spec = launch_spec(args)?;
    let (children, train) = plan(&spec)?;
    // Every process checked first, so that a bad value is one error and nothing starts.
    check(&children, maddpg_nodes::RosEnv::from_env()?)?;
    if let Some(keystore) = &spec.keystore {
        secure_enclaves(keystore, &children)?;
    }
    let stop = stop_on_signal().map_err(|e| anyhow::anyhow!("cannot catch Ctrl-C: {e}"))?;
    let nodes = match args.composed {
        true => format!("{} nodes in one process", children.len()),
        false => format!("{} processes", children.len()),
    };
    match &train {
        Some(p) => eprintln!(
            "launch: training {} for {} episodes through the graph: {nodes} ({} stream(s) of {} world(s)); Ctrl-C stops all",
            p.scenario,
            p.episodes,
            spec.streams,
            maddpg_nodes::launch::worlds_per_simulator(&spec, true)?
        ),
        None => eprintln!(
            "launch: deployment of {}: {nodes}; Ctrl-C stops all",
            spec.weights
                .as_ref()
                .map(|w| w.display().to_string())
                .unwrap_or_default(),
        ),
    }
    let start = std::time::Instant::now();
    match args.composed {
        true => run_composed(children, stop)?,
        false => supervise(&std::env::current_exe()?, children, stop)?,
    }
    eprintln!("launch: done in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}

/// The launch `args` describe.
pub fn launch_spec(args: &LaunchArgs) -> Result<LaunchSpec> {
    if args.streams == 0 {
        bail!("--streams must be at least 1");
    }
    let params_file = match &args.params_file {
        Some(p) => p.clone(),
        None => preset_file(
            &args.preset,
            &[
                PathBuf::from("params"),
                PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("params"),
            ],
        )?,
    };
    let mut trainer_overrides = args
        .set
        .iter()
        .map(|s| ros_override(s))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(d) = &args.out {
        trainer_overrides.push(format!("run_dir:={}", d.display()));
    }
    if let Some(s) = args.seed {
        trainer_overrides.push(format!("seed:={s}"));
    }
    let deploy = args.weights.is_some();
    if let (Some(e), false) = (args.episodes, deploy) {
        trainer_overrides.push(format!("episodes:={e}"));
    }
    let spec = LaunchSpec {
        params_file,
        streams: args.streams,
        worlds: args.worlds,
        weights: args.weights.clone(),
        trainer_overrides,
        deploy_episodes: if deploy {
            args.episodes.unwrap_or(0)
        } else {
            0
        },
        record: args.record.clone(),
        keystore: args.keystore.clone(),
    };
    Ok(spec)
}

/// Makes the enclaves of `children` that `keystore` lacks and checks them all.
pub fn secure_enclaves(keystore: &std::path::Path, children: &[ChildPlan]) -> Result<()> {
    let roles: Vec<_> = children.iter().map(|c| c.role.clone()).collect();
    let made = maddpg_nodes::security::ensure_graph_enclaves(keystore, &roles)
        .map_err(|e| anyhow::anyhow!("keystore {}: {e}", keystore.display()))?;
    if !made.is_empty() {
        eprintln!(
            "launch: made {} enclave(s) in {}: {}",
            made.len(),
            keystore.display(),
            made.join(" ")
        );
    }
    Ok(())
}
