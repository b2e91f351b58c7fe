//! `maddpg export`: a run's actors as ONNX models (`policy/<agent>.onnx`), for runs
//! written before training wrote them, or into another folder.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use maddpg_learn::onnx::write_models;
use maddpg_learn::policy_file::read_policy_file;

#[derive(Args)]
pub(crate) struct ExportArgs {
    /// Run folder or policy.safetensors.
    pub(crate) run: PathBuf,
    /// Folder to write `policy/<agent>.onnx` into (default: the run folder).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
}

pub(crate) fn export(args: &ExportArgs) -> Result<()> {
    let set = read_policy_file(&args.run)?;
    let dir = match &args.out {
        Some(out) => out.clone(),
        None if args.run.is_dir() => args.run.clone(),
        None => args
            .run
            .parent()
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(".")),
    };
    for path in write_models(&dir, set.scenario, &set.policies)? {
        println!("{}", path.display());
    }
    Ok(())
}
