//! `maddpg benchmark`: both games over several seeds, this machine's figures, and
//! ranger_poacher_uav against the scripted baselines.

use std::io::IsTerminal;
use std::path::PathBuf;

use indicatif::ProgressFinish;
use maddpg_experiments::eval::{baseline_matchups, crossplay};
use maddpg_experiments::reproduce::reference::{
    self, ORIGINAL_CURVES_SOURCE, original_curve, original_provenance,
};
use maddpg_experiments::reproduce::{ExperimentId, Plan};
use maddpg_experiments::{speed, study};
use maddpg_learn::settings::TrainParams;
use maddpg_learn::train::TrainObserver;

use anyhow::Result;
use clap::Args;
use maddpg_world::GameName;

use crate::train_cmd::Progress;

#[derive(Args)]
pub(crate) struct BenchmarkArgs {
    /// Seeds, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [0u64, 1, 2])]
    pub(crate) seeds: Vec<u64>,
    /// Games, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = GameName::ALL)]
    pub(crate) games: Vec<GameName>,
    /// Folder for the runs.
    #[arg(long, default_value = "runs/benchmark")]
    pub(crate) out: PathBuf,
    /// Episodes per evaluation of each matchup [default: 1000; with --quick 40].
    #[arg(long)]
    pub(crate) eval_episodes: Option<usize>,
    /// Short smoke-test variant (seconds): the tiny runs of `reproduce --quick` and short
    /// timings. Its figures show the output's shape, not the program's speed.
    #[arg(long)]
    pub(crate) quick: bool,
    /// No progress bar, only a line per block (also when standard output is not a terminal).
    #[arg(long)]
    pub(crate) quiet: bool,
}

pub(crate) fn fmt_agents(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|a| format!("{a:.3}")).collect();
    format!("[{}]", parts.join(", "))
}

/// The training parameters `benchmark` runs for `game`: the original's, or with `--quick`
/// those of `reproduce --quick` (one definition of the tiny runs).
pub(crate) fn benchmark_params(game: GameName, quick: bool) -> TrainParams {
    let plan = if quick { Plan::quick() } else { Plan::full() };
    ExperimentId::of_game(game)
        .and_then(|id| plan.experiment(id))
        .map_or_else(|| TrainParams::for_game(game), |e| e.params.clone())
}

pub(crate) fn benchmark(args: &BenchmarkArgs) -> Result<()> {
    let effort = if args.quick {
        speed::Effort::QUICK
    } else {
        speed::Effort::FULL
    };
    let eval_episodes = args
        .eval_episodes
        .unwrap_or(if args.quick { 40 } else { 1000 });
    if eval_episodes == 0 {
        anyhow::bail!("--eval-episodes must be at least 1, got 0");
    }
    // A bar on a terminal only: redirected output keeps the block lines and no bar.
    let quiet = args.quiet || !std::io::stdout().is_terminal();
    println!("this machine: {}", speed::machine());
    if args.quick {
        println!(
            "--quick: tiny runs and short timings; the figures show the output, not the speed"
        );
    }
    for &game in &args.games {
        let params = benchmark_params(game, args.quick);
        println!(
            "== {game}: {} episodes of at most {} steps, blocks of {}, batch {}, seeds {:?} ==",
            params.episodes,
            params.max_episode_len,
            params.save_rate,
            params.batch_size,
            args.seeds
        );
        let mut runs = Vec::with_capacity(args.seeds.len());
        // One seed per call, so each seed's line comes as soon as it finishes.
        for &seed in &args.seeds {
            let mut observer = |s: u64| -> Box<dyn TrainObserver> {
                let mut p = Progress::new(params.episodes, 0, game, quiet)
                    .labelled(format!("{game} seed {s}"));
                // The trainer drops it at the end of the run: that takes the bar off the screen.
                p.bar = p.bar.clone().with_finish(ProgressFinish::AndClear);
                Box::new(p)
            };
            let done =
                study::train_seeds(&params, game.as_str(), &[seed], &args.out, &mut observer)?;
            for r in &done {
                let m = &r.summary;
                println!(
                    "seed {}: {} episodes, {} steps in {:.2} s: {:.0} episodes/s, {:.0} steps/s",
                    r.seed,
                    m.episodes,
                    m.train_step,
                    m.seconds,
                    m.episodes as f64 / m.seconds,
                    m.train_step as f64 / m.seconds
                );
                let blocks: Vec<String> = r.blocks.iter().map(|b| fmt_agents(&b.agents)).collect();
                println!("        blocks {}", blocks.join(" "));
                if let Some(b) = r.blocks.last() {
                    println!("        final block {}", fmt_agents(&b.agents));
                }
            }
            runs.extend(done);
        }
        let secs: Vec<f64> = runs.iter().map(|r| r.summary.seconds).collect();
        let total: f64 = secs.iter().sum();
        let per_run = total / runs.len().max(1) as f64;
        println!(
            "wall time: {total:.2} s for {} seeds ({per_run:.2} s per run)",
            runs.len()
        );

        let config = params.learner_config();
        let round = speed::RoundSpeed::measure(game.obs_dims(), &config, effort)?;
        let two = round.two_threads.map_or(String::new(), |t| {
            format!("{:.3} ms on 2 threads, ", t * 1e3)
        });
        let load = speed::load_average()
            .map(|l| format!(", load average {l}"))
            .unwrap_or_default();
        println!(
            "update round (batch {}, measured now{load}): {two}{:.3} ms on 1 thread; sgemm floor of its {} products {:.3} ms on 1 thread ({:.1} GFLOP/s; all products {:.3} ms); round / floor {} on 1 thread",
            config.batch_size,
            round.one_thread * 1e3,
            round.floor.products.len(),
            round.floor.sgemm_seconds() * 1e3,
            round.floor.sgemm_gflops(),
            round.floor.all_seconds() * 1e3,
            round.over_floor().map_or("-".into(), |r| format!("{r:.2}"))
        );
        println!(
            "{}",
            speed::blas_floor_line(game.obs_dims(), &config, effort.product_reps, &round)
        );

        let original = original_curve(game).map_err(|e| {
            anyhow::anyhow!(
                "{ORIGINAL_CURVES_SOURCE} (built into the program): {e}; rebuild from an intact checkout"
            )
        })?;
        println!(
            "original code ({ORIGINAL_CURVES_SOURCE}: {}):",
            original_provenance()
        );
        let blocks: Vec<String> = original.iter().map(|b| fmt_agents(&b.agents)).collect();
        println!(
            "        blocks {}; {} episodes in {:.1} s (the sum of its blocks' seconds)",
            blocks.join(" "),
            reference::total_episodes(&original),
            reference::total_seconds(&original)
        );
        if let Some(x) = reference::original_over_ours(&original, per_run, params.episodes) {
            println!(
                "original / ours, per episode: {x:.1}x ({:.1} s for {} episodes against {per_run:.2} s for {}; measured on different occasions: it holds for this machine only if the original ran on it)",
                reference::total_seconds(&original),
                reference::total_episodes(&original),
                params.episodes
            );
        }

        if game == GameName::RangerPoacherUav {
            for r in &runs {
                println!(
                    "seed {} against the baselines ({eval_episodes} deterministic episodes each):",
                    r.seed
                );
                let rows = crossplay(
                    &baseline_matchups(r.dir()),
                    eval_episodes,
                    777,
                    params.max_episode_len,
                )?;
                for (m, rep) in rows {
                    println!(
                        "  {:<34} caught {:.3}  captured {:.3}  time-out {:.3}",
                        m.label, rep.caught.mean, rep.captured.mean, rep.timeout.mean
                    );
                }
            }
        }
    }
    Ok(())
}
