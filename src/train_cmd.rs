//! `maddpg train`: MADDPG in process, with its progress display (shared with `benchmark`).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use maddpg_learn::curve::Block;
use maddpg_learn::select::Validation;
use maddpg_learn::settings::TrainParams;
use maddpg_learn::train::TrainObserver;
use maddpg_learn::{Maddpg, run, settings};
use maddpg_params::{ParamSpec, Params};
use maddpg_world::EpisodeOutcome;

use anyhow::Result;
use clap::Args;
use maddpg_world::{EndingCounts, GameName};

#[derive(Args)]
pub(crate) struct TrainArgs {
    /// ROS 2 parameter file for the trainer node (`trainer: ros__parameters: ...`), e.g. params/trainer.yaml.
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    /// The training parameters declared with a flag (`--episodes`, `--lr`, ...).
    #[command(flatten)]
    pub(crate) flags: ParamFlags,
    /// Units in each of the two hidden layers (the original's flag; sets `hidden`).
    #[arg(long)]
    pub(crate) num_units: Option<usize>,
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
        let mut o = self.flags.0.clone();
        if let Some(n) = self.num_units {
            o.insert("hidden".into(), serde_json::json!([n, n]));
        }
        for p in &self.params {
            let (k, v) = settings::parse_override(p)?;
            o.insert(k, v);
        }
        Ok(o)
    }
}

/// One `--flag VALUE` per training parameter its declaration marks `flag`
/// (`TrainParams`), its help the parameter's description; the values as overrides.
#[derive(Clone, Debug, Default)]
pub(crate) struct ParamFlags(BTreeMap<String, serde_json::Value>);

fn flagged_params() -> impl Iterator<Item = ParamSpec> {
    // Which parameters have flags, and what they say, do not depend on the game.
    TrainParams::specs(GameName::DEFAULT)
        .into_iter()
        .filter(|s| s.flag)
}

impl clap::FromArgMatches for ParamFlags {
    fn from_arg_matches(matches: &clap::ArgMatches) -> Result<Self, clap::Error> {
        let mut flags = Self::default();
        flags.update_from_arg_matches(matches)?;
        Ok(flags)
    }

    fn update_from_arg_matches(&mut self, matches: &clap::ArgMatches) -> Result<(), clap::Error> {
        for spec in flagged_params() {
            if let Some(v) = matches.get_one::<String>(spec.name) {
                self.0
                    .insert(spec.name.to_string(), settings::parse_value(v));
            }
        }
        Ok(())
    }
}

impl clap::Args for ParamFlags {
    fn augment_args(mut cmd: clap::Command) -> clap::Command {
        for spec in flagged_params() {
            let mut help = spec.description.clone();
            if let Some(choices) = &spec.choices
                && !choices.iter().all(|c| help.contains(c))
            {
                help = format!("{help} [{}]", choices.join(", "));
            }
            cmd = cmd.arg(
                clap::Arg::new(spec.name)
                    .long(spec.flag_name())
                    .value_name(spec.name.to_uppercase())
                    .help(help),
            );
        }
        cmd
    }

    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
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
        let names = game.agent_names();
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
        let outcomes = if self.game.spec().ends_early {
            let EndingCounts {
                caught,
                captured,
                timed_out,
            } = self.outcomes;
            format!(", episodes caught {caught}, captured {captured}, time-out {timed_out}")
        } else {
            String::new()
        };
        self.outcomes = EndingCounts::default();
        let label = self.prefix();
        let line = format!(
            "{label}steps: {}, episodes: {}, mean episode reward: {:.3}, agent episode reward: [{}]{outcomes}, time: {:.1} s ({:.1} s total)",
            block.train_step,
            block.episode,
            block.total,
            agents.join(", "),
            block.seconds,
            self.start.elapsed().as_secs_f64()
        );
        self.print(line);
    }

    fn validated(&mut self, v: &Validation) {
        let kept = if v.kept { "kept" } else { "not kept" };
        self.print(format!(
            "{}validation at episode {}: {} mean return {:.4}, {kept}",
            self.prefix(),
            v.episode,
            v.team.as_str(),
            v.score
        ));
    }
}

impl Progress {
    fn prefix(&self) -> String {
        if self.label.is_empty() {
            String::new()
        } else {
            format!("{}: ", self.label)
        }
    }

    fn print(&self, line: String) {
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
    let folder = match &args.resume {
        Some(dir) => run::RunFolder::Resume(dir.clone()),
        None => run::RunFolder::New(args.out.clone()),
    };
    let (params, run) = if folder.is_resume() {
        // The run's own parameters first, then the file and the command line over them.
        let run = folder.open(GameName::DEFAULT)?;
        let params = match &run.checkpoint {
            Some(ck) => ck.params.clone(),
            None => {
                println!("{} from its params.yaml", run.restart_note());
                settings::resolve(
                    Some(&run.dir.join("params.yaml")),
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
        (params, run)
    } else {
        let params = settings::resolve(args.config.as_deref(), run::TRAINER_NODE, &overrides)?;
        let run = folder.open(params.scenario)?;
        (params, run)
    };
    let (dir, resume) = (run.dir, run.checkpoint);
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
