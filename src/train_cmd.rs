//! `maddpg train`: MADDPG in process, with its progress display (shared with `benchmark`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use maddpg_learn::curve::Block;
use maddpg_learn::train::TrainObserver;
use maddpg_learn::{Maddpg, run, settings};
use maddpg_world::EpisodeOutcome;

use anyhow::Result;
use clap::Args;
use maddpg_world::{EndingCounts, GameName};

#[derive(Args)]
pub(crate) struct TrainArgs {
    /// ROS 2 parameter file for the trainer node (`trainer: ros__parameters: ...`), e.g. params/trainer.yaml.
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    /// Game: simple or ranger_poacher_uav (default ranger_poacher_uav).
    #[arg(long)]
    pub(crate) scenario: Option<GameName>,
    /// Episodes to train.
    #[arg(long)]
    pub(crate) episodes: Option<u64>,
    /// Time limit of an episode in steps.
    #[arg(long)]
    pub(crate) max_episode_len: Option<u32>,
    /// Episodes per learning-curve block and checkpoint.
    #[arg(long)]
    pub(crate) save_rate: Option<usize>,
    /// Seed of resets and learner.
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Adam learning rate.
    #[arg(long)]
    pub(crate) lr: Option<f32>,
    /// Discount factor.
    #[arg(long)]
    pub(crate) gamma: Option<f32>,
    /// Mini-batch size.
    #[arg(long)]
    pub(crate) batch_size: Option<usize>,
    /// Soft target update rate.
    #[arg(long)]
    pub(crate) tau: Option<f32>,
    /// Units in each of the two hidden layers.
    #[arg(long)]
    pub(crate) num_units: Option<usize>,
    /// Agents (from id 0) in the adversary team.
    #[arg(long)]
    pub(crate) num_adversaries: Option<usize>,
    /// maddpg or ddpg for the good team.
    #[arg(long)]
    pub(crate) good_policy: Option<String>,
    /// maddpg or ddpg for the adversaries.
    #[arg(long)]
    pub(crate) adv_policy: Option<String>,
    /// Reward to train on: original or shaped.
    #[arg(long)]
    pub(crate) reward: Option<String>,
    /// Any parameter by name, as name=value (repeatable); `maddpg train --list-params` lists them.
    #[arg(short = 'p', long = "param", value_name = "NAME=VALUE")]
    pub(crate) params: Vec<String>,
    /// Print every parameter with the value this command would use (ROS 2 YAML) and exit.
    #[arg(long)]
    pub(crate) list_params: bool,
    /// Run folder (default: a new folder under ./runs).
    #[arg(long, visible_alias = "run-dir")]
    pub(crate) out: Option<PathBuf>,
    /// Continue the run in this folder from its checkpoint.
    #[arg(long)]
    pub(crate) resume: Option<PathBuf>,
    /// No progress bar (block lines only).
    #[arg(long)]
    pub(crate) quiet: bool,
}

impl TrainArgs {
    /// The named flags and `-p` pairs as parameter overrides.
    fn overrides(&self) -> Result<BTreeMap<String, serde_json::Value>> {
        use serde_json::json;
        let mut o = BTreeMap::new();
        let mut put = |k: &str, v: Option<serde_json::Value>| {
            if let Some(v) = v {
                o.insert(k.to_string(), v);
            }
        };
        put("scenario", self.scenario.map(|v| json!(v.as_str())));
        put("episodes", self.episodes.map(|v| json!(v)));
        put("max_episode_len", self.max_episode_len.map(|v| json!(v)));
        put("save_rate", self.save_rate.map(|v| json!(v)));
        put("seed", self.seed.map(|v| json!(v)));
        put("lr", self.lr.map(|v| json!(v)));
        put("gamma", self.gamma.map(|v| json!(v)));
        put("batch_size", self.batch_size.map(|v| json!(v)));
        put("tau", self.tau.map(|v| json!(v)));
        put("hidden", self.num_units.map(|v| json!([v, v])));
        put("num_adversaries", self.num_adversaries.map(|v| json!(v)));
        put("good_policy", self.good_policy.as_ref().map(|v| json!(v)));
        put("adv_policy", self.adv_policy.as_ref().map(|v| json!(v)));
        put("reward", self.reward.as_ref().map(|v| json!(v)));
        for p in &self.params {
            let (k, v) = settings::parse_override(p)?;
            o.insert(k, v);
        }
        Ok(o)
    }
}

/// Shows training progress: a bar with episodes/s, ETA and recent rewards, and a line per
/// block with its rewards and, in ranger_poacher_uav, how its episodes ended.
pub(crate) struct Progress {
    pub(crate) bar: ProgressBar,
    pub(crate) game: GameName,
    pub(crate) names: &'static [&'static str],
    pub(crate) recent: Vec<Vec<f64>>,
    /// Episodes of the open block that ended caught, captured, by time-out.
    pub(crate) outcomes: EndingCounts,
    /// Put before each block line (several runs share one output).
    pub(crate) label: String,
    pub(crate) start: Instant,
}

impl Progress {
    pub(crate) fn new(total: u64, done: u64, game: GameName, quiet: bool) -> Self {
        let bar = if quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(total)
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{bar:30} {pos}/{len} episodes  {per_sec}  ETA {eta}  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_position(done);
        let names = run::agent_names(game);
        Self {
            bar,
            game,
            names,
            recent: vec![Vec::new(); names.len()],
            outcomes: EndingCounts::default(),
            label: String::new(),
            start: Instant::now(),
        }
    }

    /// The same, with `label` before each block line.
    pub(crate) fn labelled(mut self, label: String) -> Self {
        self.label = label;
        self
    }
}

impl TrainObserver for Progress {
    fn episode(&mut self, outcome: &EpisodeOutcome, _train_step: u64) {
        self.bar.inc(1);
        self.outcomes.count(&outcome.ending);
        for (r, v) in self.recent.iter_mut().zip(&outcome.returns) {
            r.push(*v);
            if r.len() > 100 {
                r.remove(0);
            }
        }
        if outcome.episode.is_multiple_of(20) {
            let parts: Vec<String> = self
                .names
                .iter()
                .zip(&self.recent)
                .map(|(n, r)| format!("{n} {:.3}", r.iter().sum::<f64>() / r.len().max(1) as f64))
                .collect();
            self.bar
                .set_message(format!("last 100: {}", parts.join(", ")));
        }
    }

    fn block(&mut self, block: &Block, _learner: &Maddpg) {
        let agents: Vec<String> = block.agents.iter().map(|a| format!("{a:.3}")).collect();
        // simple has no catch or capture: every episode ends by the time limit.
        let outcomes = match self.game {
            GameName::RangerPoacherUav => {
                let EndingCounts {
                    caught,
                    captured,
                    timed_out,
                } = self.outcomes;
                format!(", episodes caught {caught}, captured {captured}, time-out {timed_out}")
            }
            GameName::Simple => String::new(),
        };
        self.outcomes = EndingCounts::default();
        let label = if self.label.is_empty() {
            String::new()
        } else {
            format!("{}: ", self.label)
        };
        let line = format!(
            "{label}steps: {}, episodes: {}, mean episode reward: {:.3}, agent episode reward: [{}]{outcomes}, time: {:.1} s ({:.1} s total)",
            block.train_step,
            block.episode,
            block.total,
            agents.join(", "),
            block.seconds,
            self.start.elapsed().as_secs_f64()
        );
        if self.bar.is_hidden() {
            println!("{line}");
        } else {
            self.bar.println(line);
        }
    }
}

pub(crate) fn train(args: &TrainArgs) -> Result<()> {
    let overrides = args.overrides()?;
    if args.list_params {
        let params = settings::resolve(args.config.as_deref(), run::TRAINER_NODE, &overrides)?;
        print!("{}", run::params_yaml(&params)?);
        return Ok(());
    }
    let (params, dir, resume) = match &args.resume {
        Some(dir) => {
            let ck = run::resume_checkpoint(dir)?;
            let params = match &ck {
                Some(ck) => ck.params.clone(),
                None => {
                    println!(
                        "{} has no checkpoint yet (stopped before its first block): starting it again from its params.yaml",
                        dir.display()
                    );
                    settings::resolve(
                        Some(&dir.join("params.yaml")),
                        run::TRAINER_NODE,
                        &Default::default(),
                    )?
                }
            };
            let from_file = match &args.config {
                Some(file) => settings::read_ros_params(file, run::TRAINER_NODE)?,
                None => Default::default(),
            };
            let file_name = args.config.as_ref().map(|f| f.display().to_string());
            let params = settings::layered(
                params,
                &[
                    (file_name.as_deref().unwrap_or_default(), &from_file),
                    ("command line", &overrides),
                ],
            )?;
            (params, dir.clone(), ck)
        }
        None => {
            let params = settings::resolve(args.config.as_deref(), run::TRAINER_NODE, &overrides)?;
            let dir = match &args.out {
                Some(d) => {
                    run::ensure_run_dir(d)?;
                    d.clone()
                }
                None => run::new_run_dir(Path::new("runs"), params.scenario.as_str())?,
            };
            (params, dir, None)
        }
    };
    let done = resume.as_ref().map_or(0, |c| c.log.episodes_done());
    println!(
        "training {} for {} episodes (seed {}, reward {}) into {}",
        params.scenario,
        params.episodes,
        params.seed,
        params.reward,
        dir.display()
    );
    let mut progress = Progress::new(params.episodes, done, params.scenario, args.quiet);
    let summary = run::execute(&params, &dir, resume, &mut progress)?;
    progress.bar.finish_and_clear();
    println!(
        "finished {} episodes ({} steps) in {:.2} s; run folder {}",
        summary.episodes,
        summary.train_step,
        summary.seconds,
        summary.dir.display()
    );
    if let Some(b) = &summary.last_block {
        let agents: Vec<String> = b.agents.iter().map(|a| format!("{a:.3}")).collect();
        println!(
            "final block (episodes to {}): [{}]",
            b.episode,
            agents.join(", ")
        );
    }
    Ok(())
}
