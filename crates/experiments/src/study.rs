//! Several seeds of one training setup, run one after the other into sibling folders:
//! what the learning benchmark and the assignment's reproduction are made of.

use std::path::{Path, PathBuf};

use maddpg_learn::curve::Block;
use maddpg_learn::run::{RunError, RunSummary, ensure_run_dir, execute};
use maddpg_learn::settings::TrainParams;
use maddpg_learn::train::TrainObserver;

/// One finished seed.
#[derive(Clone, Debug)]
pub struct SeedRun {
    /// The seed.
    pub seed: u64,
    /// What the run reported.
    pub summary: RunSummary,
    /// Its learning curve.
    pub blocks: Vec<Block>,
}

impl SeedRun {
    /// The run folder.
    pub fn dir(&self) -> &Path {
        &self.summary.dir
    }
}

/// The folder of `seed` under `out`: `<out>/<label>-seed<seed>`.
pub fn seed_dir(out: &Path, label: &str, seed: u64) -> PathBuf {
    out.join(format!("{label}-seed{seed}"))
}

/// Trains `params` once per seed into `<out>/<label>-seed<k>`; `observer(seed)` shows progress.
pub fn train_seeds(
    params: &TrainParams,
    label: &str,
    seeds: &[u64],
    out: &Path,
    observer: &mut dyn FnMut(u64) -> Box<dyn TrainObserver>,
) -> Result<Vec<SeedRun>, RunError> {
    let mut runs = Vec::with_capacity(seeds.len());
    for &seed in seeds {
        let dir = seed_dir(out, label, seed);
        ensure_run_dir(&dir)?;
        let p = TrainParams {
            seed,
            ..params.clone()
        };
        let mut obs = observer(seed);
        let summary = execute(&p, &dir, None, obs.as_mut())?;
        let blocks = maddpg_learn::run::read_checkpoint(&dir)?
            .log
            .blocks()
            .to_vec();
        runs.push(SeedRun {
            seed,
            summary,
            blocks,
        });
    }
    Ok(runs)
}

/// Per block: mean, min and max over seeds of each agent's reward (blocks common to all seeds).
pub fn across_seeds(runs: &[SeedRun]) -> Vec<(u64, Vec<[f64; 3]>)> {
    let n_blocks = runs.iter().map(|r| r.blocks.len()).min().unwrap_or(0);
    (0..n_blocks)
        .map(|b| {
            let episode = runs[0].blocks[b].episode;
            let agents = runs[0].blocks[b].agents.len();
            let stats = (0..agents)
                .map(|a| {
                    let v: Vec<f64> = runs.iter().map(|r| r.blocks[b].agents[a]).collect();
                    let mean = v.iter().sum::<f64>() / v.len() as f64;
                    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    [mean, lo, hi]
                })
                .collect();
            (episode, stats)
        })
        .collect()
}
