//! SROS2 as rcl does it: `ROS_SECURITY_ENABLE`, `ROS_SECURITY_STRATEGY`,
//! `ROS_SECURITY_KEYSTORE` and the enclave (`--ros-args --enclave`, overridden by
//! `ROS_SECURITY_ENCLAVE_OVERRIDE`) decide whether a node's participant runs DDS
//! Security and with which enclave's files; and the permissions each node of the graph
//! gets, which follow what it publishes and reads.

use std::path::{Path, PathBuf};

use maddpg_security::{EnclaveName, Permissions, check_enclave, enclave_dir};

/// `ROS_SECURITY_ENABLE`: `true` (exactly) switches security on.
pub const ENABLE_VAR: &str = "ROS_SECURITY_ENABLE";
/// `ROS_SECURITY_STRATEGY`: `Enforce`, or anything else for `Permissive`.
pub const STRATEGY_VAR: &str = "ROS_SECURITY_STRATEGY";
/// `ROS_SECURITY_KEYSTORE`: the keystore's folder.
pub const KEYSTORE_VAR: &str = "ROS_SECURITY_KEYSTORE";
/// `ROS_SECURITY_ENCLAVE_OVERRIDE`: the enclave, whatever `--enclave` says.
pub const ENCLAVE_OVERRIDE_VAR: &str = "ROS_SECURITY_ENCLAVE_OVERRIDE";

/// What a node does when its security files are missing or bad.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Refuse to start.
    Enforce,
    /// Run unsecured, with a warning (rcl's default).
    Permissive,
}

/// The security variables of a node's environment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SecurityEnv {
    /// `ROS_SECURITY_ENABLE=true`.
    pub enabled: bool,
    /// `ROS_SECURITY_STRATEGY`.
    pub strategy: Strategy,
    /// `ROS_SECURITY_KEYSTORE`, if set and not empty.
    pub keystore: Option<PathBuf>,
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE`, if set and not empty.
    pub enclave_override: Option<String>,
}

/// How a node's participant is to run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Security {
    /// Unsecured: security is off.
    Off,
    /// Unsecured although security was asked for (Permissive): say why.
    Unsecured {
        /// Why, for the warning.
        reason: String,
    },
    /// Secured with the enclave in this folder (its files checked).
    On {
        /// The enclave.
        enclave: String,
        /// Its folder in the keystore.
        dir: PathBuf,
    },
}

/// Security asked for (Enforce) and not possible.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "security is enforced ({STRATEGY_VAR}=Enforce) and cannot be set up: {reason}; make the files with `maddpg security create-enclave KEYSTORE ENCLAVE`, or unset {ENABLE_VAR} to run unsecured"
)]
pub struct SecurityEnvError {
    /// What is missing or wrong.
    pub reason: String,
}

impl SecurityEnv {
    /// Reads this process's environment.
    pub fn from_env() -> Self {
        Self::from_lookup(|var| std::env::var_os(var).map(|v| v.to_string_lossy().into_owned()))
    }

    /// Reads the variables through `lookup` (`None`: unset).
    pub fn from_lookup(lookup: impl Fn(&'static str) -> Option<String>) -> Self {
        let set = |var| lookup(var).filter(|v| !v.is_empty());
        Self {
            enabled: lookup(ENABLE_VAR).as_deref() == Some("true"),
            strategy: if lookup(STRATEGY_VAR).as_deref() == Some("Enforce") {
                Strategy::Enforce
            } else {
                Strategy::Permissive
            },
            keystore: set(KEYSTORE_VAR).map(PathBuf::from),
            enclave_override: set(ENCLAVE_OVERRIDE_VAR),
        }
    }

    /// The setting for a node started with `--enclave enclave_arg` (absent: `/`), as
    /// rcl resolves it: the override wins; the enclave's folder must be in the keystore
    /// and its files must pass [`check_enclave`].
    pub fn resolve(&self, enclave_arg: Option<&str>) -> Result<Security, SecurityEnvError> {
        if !self.enabled {
            return Ok(Security::Off);
        }
        match self.secured(enclave_arg) {
            Ok(s) => Ok(s),
            Err(reason) if self.strategy == Strategy::Permissive => Ok(Security::Unsecured {
                reason: format!("{reason} ({STRATEGY_VAR} is not Enforce, so running unsecured)"),
            }),
            Err(reason) => Err(SecurityEnvError { reason }),
        }
    }

    fn secured(&self, enclave_arg: Option<&str>) -> Result<Security, String> {
        let enclave = self
            .enclave_override
            .as_deref()
            .or(enclave_arg)
            .unwrap_or("/");
        let name = EnclaveName::new(enclave).map_err(|e| e.to_string())?;
        let keystore = self
            .keystore
            .as_deref()
            .ok_or_else(|| format!("{ENABLE_VAR}=true but {KEYSTORE_VAR} is not set"))?;
        let dir = enclave_dir(keystore, &name);
        if !dir.is_dir() {
            return Err(format!(
                "no enclave '{enclave}' in the keystore {} ({} is not a folder)",
                keystore.display(),
                dir.display()
            ));
        }
        check_enclave(&dir).map_err(|e| e.to_string())?;
        Ok(Security::On {
            enclave: enclave.to_string(),
            dir,
        })
    }
}

/// The enclave of a graph node: `/maddpg` and its fully qualified name, e.g.
/// `/maddpg/s2/ranger/policy`.
pub fn graph_enclave(fully_qualified_name: &str) -> String {
    format!("/maddpg{fully_qualified_name}")
}

/// A node's DDS names for ROS topic `topic` (`/a/b` is `rt/a/b`).
fn rt(topic: &str) -> String {
    format!("rt{topic}")
}

/// What every node may do: log, report its health (`/diagnostics`), announce itself
/// (`ros_discovery_info`), publish and
/// read parameter events, answer its own services (parameters, and the simulator's
/// controls) and follow `/clock`.
fn every_node(fqn: &str) -> Permissions {
    Permissions::new()
        .publish(rt("/rosout"))
        .publish(rt("/parameter_events"))
        .publish("ros_discovery_info")
        .publish(rt("/diagnostics"))
        .publish(format!("rr{fqn}/*"))
        .subscribe(rt("/parameter_events"))
        .subscribe("ros_discovery_info")
        .subscribe(format!("rq{fqn}/*"))
        .subscribe(rt("/clock"))
        .subscribe(rt("/*/clock"))
}

/// The prefix of a stream's topics: `` or `/s2`.
fn stream_prefix(stream_namespace: &str) -> &str {
    stream_namespace.trim_end_matches('/')
}

/// The simulator of the stream in `stream_namespace` (`/` or `/s2`): it publishes the
/// clock, each agent's observations and odometry, frames, markers, transitions,
/// episodes, its status and diagnostics; it reads commands and the training status.
fn simulator_permissions(stream_namespace: &str) -> Permissions {
    let ns = stream_prefix(stream_namespace);
    let fqn = format!("{ns}/simulator");
    let mut p = every_node(&fqn)
        .publish(rt(&format!("{ns}/clock")))
        .publish(rt(&format!("{ns}/*/observation")))
        .publish(rt(&format!("{ns}/*/observation_batch")))
        .publish(rt(&format!("{ns}/*/odom")))
        .publish(rt(&format!("{ns}/world/*")))
        .publish(rt("/tf"))
        .publish(rt("/tf_static"))
        .publish(rt("/maddpg/transitions"))
        .publish(rt("/maddpg/episodes"))
        .publish(rt("/maddpg/simulator_status"))
        .subscribe(rt(&format!("{ns}/*/cmd_vel")))
        .subscribe(rt(&format!("{ns}/*/command_batch")))
        .subscribe(rt("/maddpg/training_status"));
    p.publish.sort();
    p
}

/// The policy of `agent` in the stream `stream_namespace`: it may publish only that
/// agent's commands; it reads the stream's observations and odometry and its agent's
/// weights.
fn policy_permissions(stream_namespace: &str, agent: &str) -> Permissions {
    let ns = stream_prefix(stream_namespace);
    let fqn = format!("{ns}/{agent}/policy");
    every_node(&fqn)
        .publish(rt(&format!("{ns}/{agent}/cmd_vel")))
        .publish(rt(&format!("{ns}/{agent}/command_batch")))
        .subscribe(rt(&format!("{ns}/{agent}/observation")))
        .subscribe(rt(&format!("{ns}/{agent}/observation_batch")))
        .subscribe(rt(&format!("{ns}/*/odom")))
        .subscribe(rt(&format!("{ns}/world/*")))
        .subscribe(rt(&format!("/{agent}/policy_weights")))
}

/// The trainer: the only publisher of weights and the training status; it reads
/// transitions, episodes and the simulators' status.
fn trainer_permissions() -> Permissions {
    every_node("/trainer")
        .publish(rt("/*/policy_weights"))
        .publish(rt("/maddpg/training_status"))
        .subscribe(rt("/maddpg/transitions"))
        .subscribe(rt("/maddpg/episodes"))
        .subscribe(rt("/maddpg/simulator_status"))
}

/// What a process of the graph is: its name, enclave and permissions follow.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GraphRole {
    /// The trainer, `/trainer`.
    Trainer,
    /// The simulator of the stream in namespace `stream` (`/` or `/s2`).
    Simulator {
        /// The stream's namespace.
        stream: String,
    },
    /// The policy of `agent` in the stream `stream`.
    Policy {
        /// The stream's namespace.
        stream: String,
        /// The agent it drives.
        agent: String,
    },
}

impl GraphRole {
    /// The node's fully qualified name, e.g. `/s2/ranger/policy`.
    pub fn fully_qualified_name(&self) -> String {
        match self {
            GraphRole::Trainer => "/trainer".into(),
            GraphRole::Simulator { stream } => format!("{}/simulator", stream_prefix(stream)),
            GraphRole::Policy { stream, agent } => {
                format!("{}/{agent}/policy", stream_prefix(stream))
            }
        }
    }

    /// Its enclave (see [`graph_enclave`]).
    pub fn enclave(&self) -> String {
        graph_enclave(&self.fully_qualified_name())
    }

    /// What it may publish and read.
    pub fn permissions(&self) -> Permissions {
        match self {
            GraphRole::Trainer => trainer_permissions(),
            GraphRole::Simulator { stream } => simulator_permissions(stream),
            GraphRole::Policy { stream, agent } => policy_permissions(stream, agent),
        }
    }
}

/// The variables a launch gives each node to run secured from `keystore` (absolute):
/// enforced, so a node with bad files stops instead of running in the open.
pub fn launch_env(keystore: &Path) -> Vec<(String, String)> {
    vec![
        (ENABLE_VAR.into(), "true".into()),
        (STRATEGY_VAR.into(), "Enforce".into()),
        (KEYSTORE_VAR.into(), keystore.display().to_string()),
    ]
}

/// Makes in `keystore` (made too if it is not there) the enclave of each role that has
/// none, with the role's permissions, then checks every one: the enclaves made, or the
/// first bad file. Existing enclaves are kept as they are (and must pass the check).
pub fn ensure_graph_enclaves(
    keystore: &Path,
    roles: &[GraphRole],
) -> Result<Vec<String>, maddpg_security::SecurityError> {
    let mut made = Vec::new();
    let mut store = None;
    for role in roles {
        let name = EnclaveName::new(&role.enclave())?;
        let dir = enclave_dir(keystore, &name);
        if !dir.join(maddpg_security::CERT).exists() {
            let ks = match store.take() {
                Some(ks) => ks,
                None => maddpg_security::Keystore::create(keystore)?,
            };
            ks.create_enclave(
                &name,
                &role.permissions(),
                maddpg_security::Validity::years(10),
            )?;
            store = Some(ks);
            made.push(name.to_string());
        }
        check_enclave(&dir)?;
    }
    Ok(made)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(vars: &[(&str, &str)]) -> SecurityEnv {
        let map: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        SecurityEnv::from_lookup(|var| map.get(var).cloned())
    }

    #[test]
    fn off_unless_enable_is_exactly_true() {
        for v in ["", "1", "True", "yes"] {
            assert_eq!(
                env(&[(ENABLE_VAR, v)]).resolve(None).unwrap(),
                Security::Off
            );
        }
        assert!(env(&[(ENABLE_VAR, "true")]).enabled);
    }

    #[test]
    fn enforce_refuses_what_permissive_runs_unsecured() {
        let e = env(&[(ENABLE_VAR, "true"), (STRATEGY_VAR, "Enforce")])
            .resolve(Some("/x"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("ROS_SECURITY_KEYSTORE is not set"), "{e}");
        let p = env(&[(ENABLE_VAR, "true")]).resolve(Some("/x")).unwrap();
        assert!(
            matches!(&p, Security::Unsecured { reason } if reason.contains("running unsecured")),
            "{p:?}"
        );
        let missing = env(&[
            (ENABLE_VAR, "true"),
            (STRATEGY_VAR, "Enforce"),
            (KEYSTORE_VAR, "/nonexistent/keystore"),
        ])
        .resolve(Some("/maddpg/trainer"))
        .unwrap_err()
        .to_string();
        assert!(
            missing.contains("no enclave '/maddpg/trainer'")
                && missing.contains("/nonexistent/keystore/enclaves/maddpg/trainer"),
            "{missing}"
        );
    }

    #[test]
    fn the_override_wins_over_the_argument() {
        let root = std::env::temp_dir().join(format!("maddpg-secenv-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let ks = maddpg_security::Keystore::create(&root).unwrap();
        let name = EnclaveName::new("/b").unwrap();
        ks.create_enclave(
            &name,
            &Permissions::allow_all(),
            maddpg_security::Validity::years(1),
        )
        .unwrap();
        let keystore = root.to_str().unwrap();
        let vars = [
            (ENABLE_VAR, "true"),
            (STRATEGY_VAR, "Enforce"),
            (KEYSTORE_VAR, keystore),
            (ENCLAVE_OVERRIDE_VAR, "/b"),
        ];
        match env(&vars).resolve(Some("/a")).unwrap() {
            Security::On { enclave, dir } => {
                assert_eq!(enclave, "/b");
                assert_eq!(dir, root.join("enclaves/b"));
            }
            other => panic!("{other:?}"),
        }
        let e = env(&vars[..3]).resolve(Some("/a")).unwrap_err().to_string();
        assert!(e.contains("no enclave '/a'"), "{e}");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_policy_may_publish_only_its_own_agents_commands() {
        let p = policy_permissions("/s2", "ranger");
        assert!(p.publish.contains(&"rt/s2/ranger/cmd_vel".to_string()));
        assert!(!p.publish.iter().any(|t| t.contains("policy_weights")));
        assert!(!p.publish.iter().any(|t| t.contains("poacher")));
        assert!(
            policy_permissions("/", "uav")
                .publish
                .contains(&"rt/uav/cmd_vel".to_string())
        );
        assert!(
            trainer_permissions()
                .publish
                .contains(&"rt/*/policy_weights".to_string())
        );
        assert!(
            !simulator_permissions("/")
                .publish
                .iter()
                .any(|t| t.contains("weights"))
        );
    }
}
