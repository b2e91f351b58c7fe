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

/// Security asked for and not possible: its files are missing (Enforce), or there and
/// bad (either strategy, as in rcl: a bad file never makes a node run in the open).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "DDS Security ({ENABLE_VAR}=true) cannot be set up: {reason}; make the files with `maddpg security create-enclave KEYSTORE ENCLAVE`, or unset {ENABLE_VAR} to run unsecured"
)]
pub struct SecurityEnvError {
    /// What is missing or wrong.
    pub reason: String,
}

/// Why the enclave's files cannot be used.
enum Unusable {
    /// Not there: Permissive runs unsecured.
    Missing(String),
    /// There, and bad: refused whatever the strategy.
    Bad(String),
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
    /// and its files must pass [`check_enclave`]. Missing files run the node unsecured
    /// under Permissive and stop it under Enforce; bad files always stop it.
    pub fn resolve(&self, enclave_arg: Option<&str>) -> Result<Security, SecurityEnvError> {
        if !self.enabled {
            return Ok(Security::Off);
        }
        match self.secured(enclave_arg) {
            Ok(s) => Ok(s),
            Err(Unusable::Missing(reason)) if self.strategy == Strategy::Permissive => {
                Ok(Security::Unsecured {
                    reason: format!(
                        "{reason} ({STRATEGY_VAR} is not Enforce, so running unsecured)"
                    ),
                })
            }
            Err(Unusable::Missing(reason)) => Err(SecurityEnvError {
                reason: format!("{reason} ({STRATEGY_VAR}=Enforce)"),
            }),
            Err(Unusable::Bad(reason)) => Err(SecurityEnvError { reason }),
        }
    }

    fn secured(&self, enclave_arg: Option<&str>) -> Result<Security, Unusable> {
        let (enclave, how) = match (&self.enclave_override, enclave_arg) {
            (Some(e), _) => (e.as_str(), ENCLAVE_OVERRIDE_VAR),
            (None, Some(e)) => (e, "--enclave"),
            (None, None) => ("/", "no --enclave given, so the default"),
        };
        let name = EnclaveName::new(enclave).map_err(|e| Unusable::Bad(e.to_string()))?;
        let keystore = self.keystore.as_deref().ok_or_else(|| {
            Unusable::Missing(format!("{ENABLE_VAR}=true but {KEYSTORE_VAR} is not set"))
        })?;
        let dir = enclave_dir(keystore, &name);
        let missing = maddpg_security::ENCLAVE_FILES
            .iter()
            .find(|f| !dir.join(f).is_file());
        if let Some(file) = missing {
            return Err(Unusable::Missing(format!(
                "no enclave '{enclave}' ({how}) in the keystore {}: {} is missing",
                keystore.display(),
                dir.join(file).display()
            )));
        }
        check_enclave(&dir).map_err(|e| Unusable::Bad(e.to_string()))?;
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

/// What any ROS 2 node needs besides its own topics (rcl's and ros2-client's bookkeeping
/// and logging): for an enclave made for a tool with a few topics of its own.
pub fn ros_node_basics(permissions: Permissions) -> Permissions {
    permissions
        .publish(rt("/rosout"))
        .publish(rt("/parameter_events"))
        .publish("ros_discovery_info")
        .subscribe(rt("/parameter_events"))
        .subscribe("ros_discovery_info")
}

/// The prefix of a stream's topics: `` or `/s2`.
fn stream_prefix(stream_namespace: &str) -> &str {
    stream_namespace.trim_end_matches('/')
}

/// The simulator of the stream in `stream_namespace` (`/` or `/s2`) playing `agents`:
/// it publishes the clock, each of its agents' observations and odometry, frames,
/// markers, transitions, episodes, its status and diagnostics; it reads its agents'
/// commands and the training status. Topics are named one by one: a pattern's `*`
/// matches `/` too, so `rt/*/odom` would also be another stream's.
fn simulator_permissions(stream_namespace: &str, agents: &[String]) -> Permissions {
    let ns = stream_prefix(stream_namespace);
    let fqn = format!("{ns}/simulator");
    let mut p = every_node(&fqn)
        .publish(rt(&format!("{ns}/clock")))
        .publish(rt(&format!("{ns}/world/markers")))
        .publish(rt(&format!("{ns}/world/animals")))
        .publish(rt("/tf"))
        .publish(rt("/tf_static"))
        .publish(rt("/maddpg/transitions"))
        .publish(rt("/maddpg/episodes"))
        .publish(rt("/maddpg/simulator_status"))
        .subscribe(rt("/maddpg/training_status"));
    for agent in agents {
        for topic in ["observation", "observation_batch", "odom"] {
            p = p.publish(rt(&format!("{ns}/{agent}/{topic}")));
        }
        for topic in ["cmd_vel", "command_batch"] {
            p = p.subscribe(rt(&format!("{ns}/{agent}/{topic}")));
        }
    }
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
        /// The agents of its game.
        agents: Vec<String>,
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
            GraphRole::Simulator { stream, .. } => {
                format!("{}/simulator", stream_prefix(stream))
            }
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
            GraphRole::Simulator { stream, agents } => simulator_permissions(stream, agents),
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
                && missing.contains("/nonexistent/keystore/enclaves/maddpg/trainer")
                && missing.contains("Enforce"),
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
        assert!(e.contains("no enclave '/a' (--enclave)"), "{e}");
        let e = env(&vars[..3]).resolve(None).unwrap_err().to_string();
        assert!(e.contains("no --enclave given, so the default"), "{e}");
        // Bad files stop the node even under Permissive; missing ones run it unsecured.
        let p7s = root.join("enclaves/b/permissions.p7s");
        let text = std::fs::read_to_string(&p7s).unwrap();
        std::fs::write(&p7s, text.replace("DENY", "ALLOW")).unwrap();
        let permissive = [vars[0], vars[2], vars[3]];
        let e = env(&permissive).resolve(None).unwrap_err().to_string();
        assert!(e.contains("permissions.p7s"), "{e}");
        assert!(matches!(
            env(&permissive[..2]).resolve(Some("/nobody")).unwrap(),
            Security::Unsecured { .. }
        ));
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
        let ranger = ["ranger".to_string()];
        let sim = simulator_permissions("/", &ranger);
        assert!(!sim.publish.iter().any(|t| t.contains("weights")));
        assert!(sim.publish.contains(&"rt/ranger/observation".to_string()));
        // No pattern that would reach into another stream's namespace.
        assert!(
            !sim.publish.iter().any(|t| t.contains("*/")),
            "{:?}",
            sim.publish
        );
        let s2 = simulator_permissions("/s2", &ranger);
        assert!(s2.publish.contains(&"rt/s2/ranger/odom".to_string()));
        assert!(s2.subscribe.contains(&"rt/s2/ranger/cmd_vel".to_string()));
    }
}
