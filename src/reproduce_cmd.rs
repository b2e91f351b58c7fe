//! `maddpg reproduce`: the assignment's experiments and report (the work is in
//! `maddpg_experiments::reproduce`; this parses, shows progress and prints).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use maddpg_experiments::reproduce::{self, Experiment, Plan, Progress};
use maddpg_experiments::study::SeedRun;
use maddpg_learn::train::TrainObserver;
use maddpg_world::EpisodeOutcome;

/// Arguments of `maddpg reproduce`.
#[derive(Args)]
pub struct ReproduceArgs {
    /// Folder for the plots, GIFs, CSVs, report.md and the run folders.
    #[arg(long, default_value = "runs/reproduce")]
    out: PathBuf,
    /// Training seeds, comma-separated [default: 0,1,2; with --quick 0,1].
    #[arg(long, value_delimiter = ',')]
    seeds: Option<Vec<u64>>,
    /// Short smoke-test variant (seconds): tiny runs, few evaluation episodes.
    #[arg(long)]
    quick: bool,
    /// Evaluation episodes per matchup and seed [default: 1000; with --quick 40].
    #[arg(long)]
    eval_episodes: Option<usize>,
    /// Episodes in each GIF [default: 5; with --quick 2].
    #[arg(long)]
    gif_episodes: Option<usize>,
    /// No progress bars, only a line per finished seed and stage.
    #[arg(long)]
    quiet: bool,
}

fn bar(len: u64, quiet: bool, template: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    b
}

/// A bar per training run and for the evaluation, a line per finished seed and stage.
struct Lines {
    quiet: bool,
    start: Instant,
    current: Option<ProgressBar>,
}

impl Lines {
    fn println(&self, line: String) {
        match &self.current {
            Some(b) if !b.is_hidden() => b.println(line),
            _ => println!("{line}"),
        }
    }
}

struct SeedBar(ProgressBar);

impl TrainObserver for SeedBar {
    fn episode(&mut self, _outcome: &EpisodeOutcome, _train_step: u64) {
        self.0.inc(1);
    }
}

impl Progress for Lines {
    fn training(&mut self, experiment: &Experiment, seed: u64) -> Box<dyn TrainObserver> {
        let b = bar(
            experiment.params.episodes,
            self.quiet,
            "{bar:30} {pos}/{len} episodes  {per_sec}  ETA {eta}  {msg}",
        );
        b.set_message(format!("{} seed {seed}", experiment.id.name()));
        self.current = Some(b.clone());
        Box::new(SeedBar(b))
    }

    fn trained(&mut self, experiment: &Experiment, run: &SeedRun) {
        if let Some(b) = self.current.take() {
            b.finish_and_clear();
        }
        let last = run
            .blocks
            .last()
            .map(|b| {
                let v: Vec<String> = b.agents.iter().map(|a| format!("{a:.3}")).collect();
                format!("final block [{}]", v.join(", "))
            })
            .unwrap_or_else(|| "no block closed".into());
        println!(
            "{} seed {}: {} episodes in {:.1} s, {last}  ({:.0} s elapsed)",
            experiment.id.name(),
            run.seed,
            run.summary.episodes,
            run.summary.seconds,
            self.start.elapsed().as_secs_f64()
        );
    }

    fn experiment_done(&mut self, experiment: &Experiment, seconds: f64) {
        println!("{}: all seeds in {seconds:.1} s", experiment.id.name());
    }

    fn stage(&mut self, message: &str) {
        if let Some(b) = self.current.take() {
            b.finish_and_clear();
        }
        println!(
            "{message}  ({:.0} s elapsed)",
            self.start.elapsed().as_secs_f64()
        );
    }

    fn evaluated(&mut self, done: usize, total: usize) {
        if self.current.is_none() {
            self.current = Some(bar(
                total as u64,
                self.quiet,
                "{bar:30} {pos}/{len} matchups  ETA {eta}",
            ));
        }
        if let Some(b) = &self.current {
            b.set_position(done as u64);
            if done == total {
                b.finish_and_clear();
                self.current = None;
                self.println(format!("cross-play: {total} matchups played"));
            }
        }
    }
}

/// Runs the reproduction.
pub fn run(args: &ReproduceArgs) -> Result<()> {
    let start = Instant::now();
    let mut plan = if args.quick {
        Plan::quick()
    } else {
        Plan::full()
    };
    if let Some(s) = &args.seeds {
        plan.seeds = s.clone();
    }
    if let Some(n) = args.eval_episodes {
        plan.eval_episodes = n;
    }
    if let Some(n) = args.gif_episodes {
        plan.gif_episodes = n;
    }
    println!(
        "reproducing the assignment ({} variant, seeds {:?}) into {}",
        plan.variant,
        plan.seeds,
        args.out.display()
    );
    let mut lines = Lines {
        quiet: args.quiet,
        start,
        current: None,
    };
    let result = reproduce::reproduce(&plan, &args.out, &mut lines)?;
    for e in &result.experiments {
        if let Some(f) = e.final_rewards() {
            let v: Vec<String> = f.iter().map(|a| format!("{:.3}", a[0])).collect();
            println!(
                "{}: final rewards [{}] (mean of {} seeds), trained in {:.1} s",
                e.experiment.id.name(),
                v.join(", "),
                e.runs.len(),
                e.wall_seconds
            );
        }
    }
    println!("wrote {}", args.out.join("report.md").display());
    println!("total time {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}
