//! The ROS 2 side of every node, before any DDS is opened: the node's name and
//! namespace from `--ros-args` remaps, its domain and discovery range from the
//! environment, and its declared ROS 2 parameters loaded from `--params-file` and `-p`.
//! ros2-client parses none of this.
//!
//! ```text
//! let mut params = ParamTable::new();            // use_sim_time
//! params.declare(ParamDecl::new("rate", ParameterValue::Double(20.0)).double_range(1.0, 100.0, 0.0))?;
//! let startup = NodeStartup::from_process("simulator", "/", params)?;   // or exit with the error
//! ```

pub mod dds;
pub mod diagnostics;
pub mod env;
pub mod executable;
pub mod frames;
pub mod intake;
pub mod intra;
pub mod launch;
pub mod names;
pub mod param_services;
pub mod params;
pub mod policy;
pub mod record;
pub mod reference;
pub mod ros_args;
pub mod security;
pub mod sim_control;
pub mod simulator;
pub mod standard_inputs;
pub mod trainer;
pub mod untrusted;
pub mod weights;
pub mod worlds;

pub use env::{DdsSettings, DiscoveryRange, EnvError, RosEnv};
pub use names::{NameError, NodeIdentity};
pub use params::{
    Constraint, DeclareError, FloatingPointRange, IntegerRange, ListResult, ParamDecl, ParamTable,
    ParameterDescriptor, ParameterType, ParameterValue, ParamsError,
};
pub use ros_args::{RosArgs, RosArgsError};

use std::ffi::OsString;

/// Why a node cannot start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StartupError {
    /// A bad command line.
    #[error(transparent)]
    Args(#[from] RosArgsError),
    /// A bad node name or namespace.
    #[error(transparent)]
    Name(#[from] NameError),
    /// A bad ROS environment variable.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A bad parameter file or value.
    #[error(transparent)]
    Params(#[from] ParamsError),
}

/// Everything a node knows before it opens DDS.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeStartup {
    /// The parsed command line (user arguments, remaps, logging flags...).
    pub args: RosArgs,
    /// The final name and namespace.
    pub identity: NodeIdentity,
    /// Domain and discovery range.
    pub env: RosEnv,
    /// The parameters, loaded.
    pub params: ParamTable,
}

impl NodeStartup {
    /// Reads this process's arguments and environment for a node the code calls
    /// `default_name` in `default_namespace`, and loads `params`.
    pub fn from_process(
        default_name: &str,
        default_namespace: &str,
        params: ParamTable,
    ) -> Result<Self, StartupError> {
        Self::new(
            std::env::args_os().skip(1),
            RosEnv::from_env()?,
            default_name,
            default_namespace,
            params,
        )
    }

    /// The same from explicit arguments (without the program name) and environment.
    pub fn new(
        args: impl IntoIterator<Item = OsString>,
        env: RosEnv,
        default_name: &str,
        default_namespace: &str,
        mut params: ParamTable,
    ) -> Result<Self, StartupError> {
        let args = RosArgs::from_os_args(args)?;
        let identity = args.node_identity(default_name, default_namespace)?;
        params.load(&args, &identity)?;
        Ok(Self {
            args,
            identity,
            env,
            params,
        })
    }

    /// The RustDDS participant settings (see [`env`] for the builder calls).
    pub fn dds_settings(&self) -> DdsSettings {
        self.env.dds_settings()
    }
}

/// The three nodes of the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeKind {
    /// Steps the game (see [`simulator`]).
    Simulator,
    /// Drives one agent (see [`policy`]).
    Policy,
    /// Learns from the transitions (see [`trainer`]).
    Trainer,
}

impl NodeKind {
    /// The node's default name.
    pub fn default_name(self) -> &'static str {
        match self {
            NodeKind::Simulator => "simulator",
            NodeKind::Policy => "policy",
            NodeKind::Trainer => "trainer",
        }
    }

    /// Reads the command line and environment and loads the parameters. The trainer's
    /// defaults are its game's, so it reads the scenario first.
    pub fn startup(self, args: Vec<OsString>, env: RosEnv) -> Result<NodeStartup, StartupError> {
        let name = self.default_name();
        let user_args = RosArgs::from_os_args(args.clone())?.user_args;
        if !user_args.is_empty() {
            return Err(RosArgsError::UnknownArguments(user_args).into());
        }
        match self {
            NodeKind::Simulator => NodeStartup::new(args, env, name, "/", simulator::params()),
            NodeKind::Policy => NodeStartup::new(args, env, name, "/", policy::params()),
            NodeKind::Trainer => {
                let game = maddpg_world::GameName::DEFAULT;
                let first = NodeStartup::new(args.clone(), env, name, "/", trainer::params(game))?;
                // The defaults depend on the game: declared again for the one asked for.
                match first
                    .params
                    .read::<maddpg_learn::settings::TrainParams>()
                    .ok()
                    .map(|p| p.scenario)
                {
                    Some(g) if g != game => {
                        NodeStartup::new(args, env, name, "/", trainer::params(g))
                    }
                    _ => Ok(first),
                }
            }
        }
    }

    /// Every parameter the node would run with for these arguments, as a commented ROS 2
    /// parameter file (see [`ParamTable::reference_yaml`]).
    pub fn parameter_reference(
        self,
        args: Vec<OsString>,
        env: RosEnv,
    ) -> Result<String, StartupError> {
        let startup = self.startup(args, env)?;
        Ok(startup.params.reference_yaml(&startup.identity.name))
    }

    /// Everything the node would refuse at start for these arguments (parameters, the
    /// files they name, a checkpoint to resume), without opening DDS.
    pub fn check(self, args: Vec<OsString>, env: RosEnv) -> Result<(), dds::NodeError> {
        let startup = self.startup(args, env)?;
        match self {
            NodeKind::Simulator => simulator::check(&startup),
            NodeKind::Policy => policy::check(&startup),
            NodeKind::Trainer => trainer::check(&startup),
        }
    }

    /// The kind a launch plan names (`node <kind> ...`).
    pub fn from_name(name: &str) -> Option<Self> {
        [NodeKind::Simulator, NodeKind::Policy, NodeKind::Trainer]
            .into_iter()
            .find(|k| k.default_name() == name)
    }

    /// Starts the node and runs it until it is done or `stop` is set.
    pub fn run(
        self,
        args: Vec<OsString>,
        stop: &std::sync::atomic::AtomicBool,
    ) -> Result<(), dds::NodeError> {
        let startup = self.startup(args, RosEnv::from_env().map_err(StartupError::from)?)?;
        let node = dds::RosNode::open(startup)?;
        match self {
            NodeKind::Simulator => simulator::run(node, stop).map(|_| ()),
            NodeKind::Policy => policy::run(node, stop).map(|_| ()),
            NodeKind::Trainer => trainer::run(node, stop).map(|_| ()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_node_refuses_arguments_outside_ros_args() {
        let env = RosEnv {
            domain_id: 0,
            discovery_range: DiscoveryRange::Localhost,
            localhost_only_deprecated: false,
            static_peers_unsupported: false,
        };
        let args =
            ["--typo", "--list-params", "--ros-args", "-p", "rate:=50.0"].map(OsString::from);
        let e = NodeKind::Simulator
            .startup(args.to_vec(), env)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(
                "unknown arguments '--typo' '--list-params': the node takes only ROS arguments"
            ),
            "{e}"
        );
        let fine = ["--ros-args", "-p", "rate:=50.0"].map(OsString::from);
        NodeKind::Simulator.startup(fine.to_vec(), env).unwrap();
    }

    #[test]
    fn startup_combines_remaps_environment_and_parameters() {
        let table = ParamTable::new()
            .with(
                ParamDecl::new("rate", ParameterValue::Double(20.0)).double_range(1.0, 100.0, 0.0),
            )
            .unwrap();
        let args = [
            "--real-time",
            "--ros-args",
            "-r",
            "__ns:=/arena",
            "-p",
            "rate:=50",
            "-p",
            "use_sim_time:=true",
        ]
        .map(OsString::from);
        let env = RosEnv {
            domain_id: 7,
            discovery_range: DiscoveryRange::Localhost,
            localhost_only_deprecated: false,
            static_peers_unsupported: false,
        };
        let s = NodeStartup::new(args, env, "simulator", "/", table).unwrap();
        assert_eq!(s.identity.fully_qualified_name(), "/arena/simulator");
        assert_eq!(s.args.user_args, ["--real-time"]);
        assert_eq!(s.params.get_double("rate"), Some(50.0));
        assert_eq!(s.params.get_bool("use_sim_time"), Some(true));
        assert_eq!(s.dds_settings().domain_id, 7);

        let bad = ["--ros-args", "-p", "rate:=500"].map(OsString::from);
        let e = NodeStartup::new(bad, env, "simulator", "/", s.params.clone()).unwrap_err();
        assert!(
            matches!(e, StartupError::Params(ParamsError::OutOfRange { .. })),
            "{e}"
        );
        assert!(
            e.to_string()
                .starts_with("command line: parameter 'rate' = 500"),
            "{e}"
        );
    }
}
