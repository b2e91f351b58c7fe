//! `maddpg security`: SROS2 keystores without the Python tools. The cryptography is in
//! `maddpg-security`, the graph's permissions in `maddpg_nodes::security`; this file only
//! reads the command line.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use maddpg_security::{EnclaveName, Keystore, Permissions, Validity};

use crate::graph_cmd::{LaunchArgs, launch_spec, secure_enclaves};

#[derive(Args)]
pub struct SecurityArgs {
    #[command(subcommand)]
    command: SecurityCommand,
}

// The subcommands are named as `ros2 security`'s are.
#[allow(clippy::enum_variant_names)]
#[derive(Subcommand)]
enum SecurityCommand {
    /// Make a keystore in SROS2's layout: identity and permissions CAs (keys 0600) and
    /// the signed governance. An existing keystore is kept.
    CreateKeystore {
        /// The keystore's folder.
        dir: PathBuf,
    },
    /// Make one enclave (key, certificate, signed permissions), e.g. `/my_tool`. Without
    /// --publish/--subscribe it may use every topic, as SROS2's create_enclave allows;
    /// with them, those topics and what every ROS 2 node needs (`rt/rosout`,
    /// `rt/parameter_events`, `ros_discovery_info`). Made again, it keeps its key and
    /// certificate if this keystore issued them and they have not expired, and rewrites
    /// its permissions.
    CreateEnclave {
        /// The keystore's folder (made if absent).
        dir: PathBuf,
        /// The enclave, an absolute name such as /maddpg/monitor.
        name: String,
        /// A DDS topic (or fnmatch pattern) it may publish, e.g. rt/ranger/cmd_vel.
        #[arg(long)]
        publish: Vec<String>,
        /// A DDS topic (or pattern) it may subscribe to, e.g. 'rt/*/odom'.
        #[arg(long)]
        subscribe: Vec<String>,
        /// Years the certificate and permissions stay valid.
        #[arg(long, default_value_t = 10)]
        years: u32,
    },
    /// Make the enclave of every node a `maddpg launch` with these options starts, with
    /// the permissions that follow the graph (what `launch --keystore` makes by itself);
    /// enclaves already there are kept as they are.
    CreateGraph {
        /// The keystore's folder (made if absent).
        dir: PathBuf,
        /// The launch, as `maddpg launch` takes it.
        #[command(flatten)]
        launch: LaunchArgs,
    },
}

pub fn security(args: &SecurityArgs) -> Result<()> {
    match &args.command {
        SecurityCommand::CreateKeystore { dir } => {
            Keystore::create(dir)?;
            println!("keystore {}", dir.display());
        }
        SecurityCommand::CreateEnclave {
            dir,
            name,
            publish,
            subscribe,
            years,
        } => {
            let name = EnclaveName::new(name)?;
            let permissions = if publish.is_empty() && subscribe.is_empty() {
                Permissions::allow_all()
            } else {
                maddpg_nodes::security::ros_node_basics(Permissions {
                    publish: publish.clone(),
                    subscribe: subscribe.clone(),
                })
            };
            let enclave = Keystore::create(dir)?.create_enclave(
                &name,
                &permissions,
                Validity::years(*years),
            )?;
            println!("enclave {name}: {}", enclave.display());
        }
        SecurityCommand::CreateGraph { dir, launch } => {
            let (children, _) = maddpg_nodes::launch::plan(&launch_spec(launch)?)?;
            secure_enclaves(dir, &children)?;
            for c in &children {
                println!("{} {}", c.role.enclave(), c.label);
            }
        }
    }
    Ok(())
}
