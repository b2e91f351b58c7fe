//! `maddpg eval`: episodes with trained or built-in teams, outcome rates and returns.

use std::path::PathBuf;

use maddpg_experiments::eval::{EvalSpec, PolicySource, evaluate};
use maddpg_learn::policy_file::read_policy_file;

use anyhow::Result;
use clap::Args;
use maddpg_world::GameName;
use maddpg_world::policy::BuiltinPolicy;

#[derive(Args)]
pub(crate) struct EvalArgs {
    /// Game (default: the game of --run, else ranger_poacher_uav).
    #[arg(long)]
    pub(crate) scenario: Option<GameName>,
    /// Run folder or policy file whose policies play every agent not named below.
    #[arg(long)]
    pub(crate) run: Option<PolicySource>,
    /// Poacher: scripted, random, idle, or a run folder / policy file.
    #[arg(long)]
    pub(crate) poacher: Option<PolicySource>,
    /// Ranger and UAV together (the team), like --ranger X --uav X.
    #[arg(long)]
    pub(crate) rangers: Option<PolicySource>,
    /// Ranger alone.
    #[arg(long)]
    pub(crate) ranger: Option<PolicySource>,
    /// UAV alone.
    #[arg(long)]
    pub(crate) uav: Option<PolicySource>,
    /// Episodes to play.
    #[arg(long, default_value_t = 1000)]
    pub(crate) episodes: usize,
    /// Seed of the episodes.
    #[arg(long, default_value_t = 12345)]
    pub(crate) seed: u64,
    /// Time limit (default 50 for ranger_poacher_uav, 25 for simple).
    #[arg(long)]
    pub(crate) max_episode_len: Option<u32>,
    /// Sample actions with exploration noise, as in training.
    #[arg(long)]
    pub(crate) explore: bool,
    /// Also write the first episodes as a GIF here.
    #[arg(long)]
    pub(crate) gif: Option<PathBuf>,
    /// Episodes in the GIF.
    #[arg(long, default_value_t = 5)]
    pub(crate) gif_episodes: usize,
    /// Print the report as JSON.
    #[arg(long)]
    pub(crate) json: bool,
}

impl EvalArgs {
    /// The policy agent `name`'s own flag gives, if any (the flags are named after
    /// ranger_poacher_uav's agents).
    fn named(&self, name: &str) -> Option<PolicySource> {
        match name {
            "poacher" => self.poacher.clone(),
            "ranger" => self.ranger.clone().or_else(|| self.rangers.clone()),
            "uav" => self.uav.clone().or_else(|| self.rangers.clone()),
            _ => None,
        }
    }
}

pub(crate) fn eval(args: &EvalArgs) -> Result<()> {
    let scenario = match (args.scenario, &args.run) {
        (Some(g), _) => g,
        (None, Some(PolicySource::Run(p))) => read_policy_file(p)?.scenario,
        (None, _) => GameName::DEFAULT,
    };
    let fallback = args
        .run
        .clone()
        .unwrap_or(PolicySource::Builtin(BuiltinPolicy::Scripted));
    let sources: Vec<PolicySource> = scenario
        .agent_names()
        .iter()
        .map(|name| args.named(name).unwrap_or_else(|| fallback.clone()))
        .collect();
    let spec = EvalSpec {
        scenario,
        sources: sources.clone(),
        episodes: args.episodes,
        seed: args.seed,
        max_episode_len: args
            .max_episode_len
            .unwrap_or(scenario.spec().defaults.max_episode_len),
        explore: args.explore,
        gif: args.gif.clone(),
        gif_episodes: args.gif_episodes,
    };
    let report = evaluate(&spec)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let names = scenario.agent_names();
    for (n, s) in names.iter().zip(&sources) {
        println!("{n:>8}: {s}");
    }
    println!(
        "{} episodes of {scenario} (seed {}, {}), mean length {:.1} steps; 95% intervals in brackets",
        report.episodes,
        args.seed,
        if args.explore {
            "exploring"
        } else {
            "deterministic"
        },
        report.mean_steps
    );
    if scenario.spec().ends_early {
        println!("  poacher caught   {}", report.caught);
        println!("  animal captured  {}", report.captured);
        println!("  time-out         {}", report.timeout);
    }
    for (n, r) in names.iter().zip(&report.returns) {
        println!("  return {n:<9} {r}");
    }
    if let Some(d) = report.final_distance {
        println!("  final distance   {d}");
    }
    if let Some(g) = &args.gif {
        println!("wrote {}", g.display());
    }
    Ok(())
}
