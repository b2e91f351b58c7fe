//! Learning curves as the original `train.py` keeps them: mean episode reward, in total and
//! per agent, over each block of `save_rate` episodes; written as CSV and as the original's
//! pickle lists, and drawn as a PNG.

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// One point of the learning curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Block {
    /// Episodes begun when the block closed (the original prints `len(episode_rewards)`).
    pub episode: u64,
    /// Environment steps taken so far.
    pub train_step: u64,
    /// Mean over the window of the summed reward of all agents.
    pub total: f64,
    /// Mean over the window of each agent's episode reward.
    pub agents: Vec<f64>,
    /// Wall-clock seconds the block took.
    pub seconds: f64,
}

/// Episode rewards of a run and the curve built from them.
///
/// As in the original, the list holds the episode in progress too, and a block is closed
/// when an episode ends and the list length is a multiple of `save_rate`: its window is
/// the last `save_rate` entries, the fresh (zero) episode included. Unlike the original,
/// which closes a block only when that episode ended by the time limit, a block is closed
/// whichever way the episode ended, so no block goes missing.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RewardLog {
    save_rate: usize,
    totals: Vec<f64>,
    agents: Vec<Vec<f64>>,
    blocks: Vec<Block>,
}

impl RewardLog {
    /// An empty log for `n_agents` with blocks of `save_rate` episodes (at least 1).
    pub fn new(n_agents: usize, save_rate: usize) -> Self {
        Self {
            save_rate: save_rate.max(1),
            totals: vec![0.0],
            agents: vec![vec![0.0]; n_agents],
            blocks: Vec::new(),
        }
    }

    /// Adds one step's rewards to the episode in progress.
    pub fn add_step(&mut self, rewards: &[f64]) {
        let mut sum = 0.0;
        for (a, r) in self.agents.iter_mut().zip(rewards) {
            if let Some(last) = a.last_mut() {
                *last += r;
            }
            sum += r;
        }
        if let Some(last) = self.totals.last_mut() {
            *last += sum;
        }
    }

    /// Ends the episode in progress; returns the block it closed, if any.
    pub fn end_episode(&mut self, train_step: u64, block_seconds: f64) -> Option<&Block> {
        self.totals.push(0.0);
        for a in &mut self.agents {
            a.push(0.0);
        }
        if !self.totals.len().is_multiple_of(self.save_rate) {
            return None;
        }
        let mean = |v: &[f64]| {
            let w = &v[v.len().saturating_sub(self.save_rate)..];
            w.iter().sum::<f64>() / w.len() as f64
        };
        self.blocks.push(Block {
            episode: self.totals.len() as u64,
            train_step,
            total: mean(&self.totals),
            agents: self.agents.iter().map(|a| mean(a)).collect(),
            seconds: block_seconds,
        });
        self.blocks.last()
    }

    /// Episodes finished so far.
    pub fn episodes_done(&self) -> u64 {
        self.totals.len() as u64 - 1
    }

    /// Episode rewards of finished episodes, totals and per agent.
    pub fn finished_totals(&self) -> &[f64] {
        &self.totals[..self.totals.len() - 1]
    }

    /// Finished episode rewards of `agent`.
    pub fn finished_agent(&self, agent: usize) -> &[f64] {
        let a = &self.agents[agent];
        &a[..a.len() - 1]
    }

    /// Mean of the last `n` finished episodes of each agent (for progress displays).
    pub fn recent_means(&self, n: usize) -> Vec<f64> {
        (0..self.agents.len())
            .map(|i| {
                let f = self.finished_agent(i);
                let w = &f[f.len().saturating_sub(n)..];
                if w.is_empty() {
                    0.0
                } else {
                    w.iter().sum::<f64>() / w.len() as f64
                }
            })
            .collect()
    }

    /// The blocks closed so far.
    pub fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    /// Block size in episodes.
    pub fn save_rate(&self) -> usize {
        self.save_rate
    }

    /// The original's `final_ep_rewards`: one total per block.
    pub fn pickle_rewards(&self) -> Vec<f64> {
        self.blocks.iter().map(|b| b.total).collect()
    }

    /// The original's `final_ep_ag_rewards`: per block, each agent in order, flattened.
    pub fn pickle_agent_rewards(&self) -> Vec<f64> {
        self.blocks
            .iter()
            .flat_map(|b| b.agents.iter().copied())
            .collect()
    }
}

/// Writes the curve as CSV with the columns of the reference curves file.
pub fn write_curve_csv(path: &Path, scenario: &str, log: &RewardLog) -> std::io::Result<()> {
    let n = log.agents.len();
    let mut out = Vec::new();
    write!(out, "scenario,episode,block,train_step,total")?;
    for i in 0..n {
        write!(out, ",agent{i}")?;
    }
    writeln!(out, ",block_seconds")?;
    for b in &log.blocks {
        write!(
            out,
            "{scenario},{},{},{},{}",
            b.episode, log.save_rate, b.train_step, b.total
        )?;
        for a in &b.agents {
            write!(out, ",{a}")?;
        }
        writeln!(out, ",{:.3}", b.seconds)?;
    }
    crate::files::write_atomic(path, &out)
}

/// Writes a list of floats as a Python pickle (`pickle.load` gives a list of floats).
#[cfg(feature = "figures")]
pub fn write_pickle_list(path: &Path, values: &[f64]) -> std::io::Result<()> {
    let bytes = serde_pickle::to_vec(&values, serde_pickle::SerOptions::new())
        .map_err(std::io::Error::other)?;
    crate::files::write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_close_as_the_original_counts_them() {
        let mut log = RewardLog::new(2, 3);
        // Episodes with rewards (1, -1), (2, -2), ...: the list starts with the live episode,
        // so lengths 3, 6, ... are reached after 2, 5, ... finished episodes.
        let mut closed = Vec::new();
        for e in 1..=6 {
            log.add_step(&[e as f64, -(e as f64)]);
            if let Some(b) = log.end_episode(e * 10, 0.5) {
                closed.push((e, b.clone()));
            }
        }
        assert_eq!(closed.len(), 2);
        let (e, b) = &closed[0];
        assert_eq!(*e, 2);
        assert_eq!(b.episode, 3);
        // Window: episodes 1, 2 and the fresh 0.
        assert!((b.agents[0] - 1.0).abs() < 1e-12);
        assert!((b.agents[1] + 1.0).abs() < 1e-12);
        assert_eq!(b.total, 0.0);
        let (e, b) = &closed[1];
        assert_eq!(*e, 5);
        assert!((b.agents[0] - (4.0 + 5.0) / 3.0).abs() < 1e-12);
        assert_eq!(log.pickle_agent_rewards().len(), 4);
        assert_eq!(log.episodes_done(), 6);
        assert_eq!(log.recent_means(2), vec![5.5, -5.5]);
    }

    #[test]
    #[cfg(feature = "figures")]
    fn pickle_and_csv_are_written() {
        let dir = std::env::temp_dir().join(format!("curve-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut log = RewardLog::new(1, 1);
        log.add_step(&[-2.5]);
        log.end_episode(1, 0.1);
        write_curve_csv(&dir.join("c.csv"), "simple", &log).unwrap();
        let csv = std::fs::read_to_string(dir.join("c.csv")).unwrap();
        assert!(csv.starts_with("scenario,episode,block,train_step,total,agent0,block_seconds\n"));
        assert_eq!(csv.lines().count(), 2);
        write_pickle_list(&dir.join("r.pkl"), &log.pickle_rewards()).unwrap();
        let back: Vec<f64> = serde_pickle::from_slice(
            &std::fs::read(dir.join("r.pkl")).unwrap(),
            Default::default(),
        )
        .unwrap();
        assert_eq!(back, log.pickle_rewards());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
