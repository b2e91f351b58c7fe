//! `maddpg render`: episodes of built-in or trained policies as an animated GIF.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use maddpg_world::play::record_gif;
use maddpg_world::policy::{BuiltinPolicy, Policy};
use maddpg_world::render::{Camera, DEFAULT_FRAME_DELAY_CS};
use maddpg_world::{AgentId, Env, GameName};

/// Which policy drives each agent.
#[derive(Args)]
pub(crate) struct Roster {
    /// Policy for every agent not named below: scripted, random or idle.
    #[arg(long, default_value = "scripted")]
    pub(crate) policy: BuiltinPolicy,
    /// Policy of the poacher (ranger_poacher_uav).
    #[arg(long)]
    pub(crate) poacher: Option<BuiltinPolicy>,
    /// Policy of the ranger (ranger_poacher_uav).
    #[arg(long)]
    pub(crate) ranger: Option<BuiltinPolicy>,
    /// Policy of the UAV (ranger_poacher_uav).
    #[arg(long)]
    pub(crate) uav: Option<BuiltinPolicy>,
}

impl Roster {
    /// The policy agent `name`'s own flag gives, if any (the flags are named after
    /// ranger_poacher_uav's agents).
    fn named(&self, name: &str) -> Option<BuiltinPolicy> {
        match name {
            "poacher" => self.poacher,
            "ranger" => self.ranger,
            "uav" => self.uav,
            _ => None,
        }
    }

    fn policies(&self, game: GameName, seed: u64) -> Vec<Box<dyn Policy>> {
        game.agent_names()
            .iter()
            .enumerate()
            .map(|(i, name)| {
                self.named(name).unwrap_or(self.policy).build(
                    game,
                    AgentId(i),
                    seed.wrapping_add(1 + i as u64),
                )
            })
            .collect()
    }
}

#[derive(Args)]
pub(crate) struct RenderArgs {
    /// Game to play: simple or ranger_poacher_uav.
    #[arg(long, default_value_t = GameName::DEFAULT)]
    pub(crate) scenario: GameName,
    #[command(flatten)]
    pub(crate) roster: Roster,
    /// Number of episodes in the GIF.
    #[arg(long, default_value_t = 3)]
    pub(crate) episodes: usize,
    /// Seed of the episodes' starting positions (and of random policies).
    #[arg(long, default_value_t = 0)]
    pub(crate) seed: u64,
    /// Time limit of an episode in steps (default: the game's, 25 for simple, 50 for
    /// ranger_poacher_uav).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    pub(crate) max_episode_len: Option<u32>,
    /// Image side in pixels.
    #[arg(long, default_value_t = 700)]
    pub(crate) size: u32,
    /// Delay between frames in hundredths of a second.
    #[arg(long, default_value_t = DEFAULT_FRAME_DELAY_CS)]
    pub(crate) frame_delay: u16,
    /// Where to write the GIF.
    #[arg(long, default_value = "episode.gif")]
    pub(crate) out: PathBuf,
}

pub(crate) fn render(args: &RenderArgs) -> Result<()> {
    // The game's own time limit unless asked otherwise, as train and eval use.
    let limit = args
        .max_episode_len
        .unwrap_or(args.scenario.spec().defaults.max_episode_len);
    let mut env = Env::new(args.scenario, args.seed, limit);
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
        let returns: Vec<String> = o.returns.iter().map(|r| format!("{r:.3}")).collect();
        let distance = o
            .final_distance
            .map(|d| format!(", final distance {d:.3}"))
            .unwrap_or_default();
        println!(
            "episode {}: {}; returns [{}]{distance}",
            o.episode,
            o.ending,
            returns.join(", ")
        );
    }
    println!("wrote {}", args.out.display());
    Ok(())
}
