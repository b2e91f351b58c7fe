//! `maddpg act`: one agent's deterministic control for one observation, from a policy file.

use std::path::PathBuf;

use maddpg_learn::policy_file::read_policy_file;

use anyhow::Result;
use clap::Args;

#[derive(Args)]
pub(crate) struct ActArgs {
    /// Run folder or policy.safetensors.
    #[arg(long)]
    pub(crate) policy: PathBuf,
    /// Agent name (poacher, ranger, uav; agent_0 in simple, as its ROS namespace) or id.
    #[arg(long)]
    pub(crate) agent: String,
    /// The network input, comma-separated (34 values for ranger_poacher_uav, 4 for simple).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub(crate) obs: Vec<f32>,
}

pub(crate) fn act(args: &ActArgs) -> Result<()> {
    let set = read_policy_file(&args.policy)?;
    let u = set.control(&args.agent, &args.obs)?;
    println!("{}", serde_json::json!({ "control": u }));
    Ok(())
}
