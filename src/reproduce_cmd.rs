//! `maddpg reproduce`: the assignment's experiments and report (being written).

use anyhow::Result;
use clap::Args;

/// Arguments of `maddpg reproduce`.
#[derive(Args)]
pub struct ReproduceArgs {}

/// Runs the reproduction.
pub fn run(_args: &ReproduceArgs) -> Result<()> {
    anyhow::bail!("maddpg reproduce is not written yet")
}
