//! `maddpg`: the one command-line program. Subcommands only; the work is in the crates.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use maddpg_world::play::record_gif;
use maddpg_world::policy::{BuiltinPolicy, Policy};
use maddpg_world::render::{Camera, DEFAULT_FRAME_DELAY_CS};
use maddpg_world::{AgentId, Ending, Env, GameName};

#[derive(Parser)]
#[command(
    name = "maddpg",
    version,
    about = "MADDPG for the particle-world games: train, evaluate, render"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Play episodes with built-in policies and write them as an animated GIF.
    Render(RenderArgs),
}

/// Which policy drives each agent.
#[derive(Args)]
struct Roster {
    /// Policy for every agent not named below: scripted, random or idle.
    #[arg(long, default_value = "scripted")]
    policy: BuiltinPolicy,
    /// Policy of the poacher (ranger_poacher_uav).
    #[arg(long)]
    poacher: Option<BuiltinPolicy>,
    /// Policy of the ranger (ranger_poacher_uav).
    #[arg(long)]
    ranger: Option<BuiltinPolicy>,
    /// Policy of the UAV (ranger_poacher_uav).
    #[arg(long)]
    uav: Option<BuiltinPolicy>,
}

impl Roster {
    fn policies(&self, game: GameName, seed: u64) -> Vec<Box<dyn Policy>> {
        let roles = match game {
            GameName::RangerPoacherUav => vec![self.poacher, self.ranger, self.uav],
            GameName::Simple => vec![None],
        };
        roles
            .into_iter()
            .enumerate()
            .map(|(i, p)| {
                p.unwrap_or(self.policy)
                    .build(game, AgentId(i), seed.wrapping_add(1 + i as u64))
            })
            .collect()
    }
}

#[derive(Args)]
struct RenderArgs {
    /// Game to play: simple or ranger_poacher_uav.
    #[arg(long, default_value = "ranger_poacher_uav")]
    scenario: GameName,
    #[command(flatten)]
    roster: Roster,
    /// Number of episodes in the GIF.
    #[arg(long, default_value_t = 3)]
    episodes: usize,
    /// Seed of the episodes' starting positions (and of random policies).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Time limit of an episode in steps.
    #[arg(long, default_value_t = 50)]
    max_episode_len: u32,
    /// Image side in pixels.
    #[arg(long, default_value_t = 700)]
    size: u32,
    /// Delay between frames in hundredths of a second.
    #[arg(long, default_value_t = DEFAULT_FRAME_DELAY_CS)]
    frame_delay: u16,
    /// Where to write the GIF.
    #[arg(long, default_value = "episode.gif")]
    out: PathBuf,
}

fn render(args: &RenderArgs) -> Result<()> {
    let mut env = Env::new(args.scenario, args.seed, args.max_episode_len);
    let mut policies = args.roster.policies(args.scenario, args.seed);
    let camera = Camera {
        width: args.size,
        height: args.size,
        ..Camera::default()
    };
    let outcomes = record_gif(
        &mut env,
        &mut policies,
        args.episodes,
        &args.out,
        camera,
        args.frame_delay,
    )
    .with_context(|| format!("rendering {} episodes", args.episodes))?;
    for o in &outcomes {
        let how = match o.ending {
            Ending::PoacherCaught { step } => format!("poacher caught at step {step}"),
            Ending::AnimalCaptured { animal, step } => {
                format!("animal {animal} captured at step {step}")
            }
            Ending::TimeOut { steps } => format!("time-out after {steps} steps"),
        };
        let returns: Vec<String> = o.returns.iter().map(|r| format!("{r:.3}")).collect();
        let distance = o
            .final_distance
            .map(|d| format!(", final distance {d:.3}"))
            .unwrap_or_default();
        println!(
            "episode {}: {how}; returns [{}]{distance}",
            o.episode,
            returns.join(", ")
        );
    }
    println!("wrote {}", args.out.display());
    Ok(())
}

/// The error and its causes, leaving out a cause whose text the message before it already holds.
fn error_chain(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if !text.contains(&part) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&part);
        }
    }
    text
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(args) => render(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            ExitCode::from(2)
        }
    }
}
