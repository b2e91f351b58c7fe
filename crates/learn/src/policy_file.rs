//! The trained policies as one safetensors file that any language can read.
//!
//! Tensors are named `<agent>.fc<l>.weight` (shape `[fan_in, fan_out]`, row-major f32)
//! and `<agent>.fc<l>.bias` (`[fan_out]`); hidden layers are `relu(x W + b)`, the last
//! layer is linear. `<agent>` is the original code's name: `poacher`, `ranger`, `uav`,
//! and `agent 0` (with a space) in `simple`, where users type `agent_0`. The metadata (all strings) says how to use them:
//!
//! | key | value |
//! |---|---|
//! | `format` | `maddpg-policy` |
//! | `version` | `1` |
//! | `scenario` | the game (`simple`, `ranger_poacher_uav`) |
//! | `agents` | JSON list of the agents' tensor names, in id order |
//! | `obs_dims` | JSON list of each agent's observation length |
//! | `actor_head` | `gumbel`: 5 logits; deterministic action `softmax`, control `u = (a1 - a2, a3 - a4)`; or `tanh`: `u = tanh(out)` |
//! | `hidden` | JSON list of hidden sizes |

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use maddpg_world::GameName;
use maddpg_world::policy::BuiltinPolicy;

use crate::files::write_atomic;
use crate::maddpg::{ActorHead, CriticAction, Policy};
use maddpg_nn::mlp::Mlp;

/// Where an agent's policy comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum PolicySource {
    /// A built-in baseline.
    Builtin(BuiltinPolicy),
    /// The learned policy of a run folder or policy file.
    Run(PathBuf),
}

impl FromStr for PolicySource {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if let Ok(b) = s.parse::<BuiltinPolicy>() {
            return Ok(PolicySource::Builtin(b));
        }
        let p = PathBuf::from(s);
        if p.exists() {
            Ok(PolicySource::Run(p))
        } else {
            Err(format!(
                "unknown policy '{s}': not a built-in (scripted, random, idle) and no run folder or policy file there"
            ))
        }
    }
}

impl std::fmt::Display for PolicySource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PolicySource::Builtin(b) => write!(f, "{b}"),
            PolicySource::Run(p) => write!(f, "{}", p.display()),
        }
    }
}

/// The agents' names in the file, in id order: the original code's
/// ([`maddpg_world::GameSpec::original_names`]), which files written before `agent_0`
/// became the name users type also carry, so every file stays readable.
fn file_agent_names(scenario: GameName) -> &'static [&'static str] {
    scenario.spec().original_names
}

/// `format` metadata value.
pub const POLICY_FORMAT: &str = "maddpg-policy";
/// `version` metadata value.
pub const POLICY_VERSION: &str = "1";

/// A policy file that could not be written or read.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct PolicyFileError {
    /// The file.
    pub path: String,
    /// What is wrong and what was expected.
    pub message: String,
    /// The system's error, when writing the file failed. (A file that cannot be read is
    /// input that cannot be used; the system's words are in `message`.)
    #[source]
    pub source: Option<std::io::Error>,
}

impl PolicyFileError {
    /// Whether writing the file failed (the disk), rather than what was asked of it.
    pub fn is_write_failure(&self) -> bool {
        self.source.is_some()
    }
}

/// The policies of a policy file, with the game they were trained on.
#[derive(Clone, Debug)]
pub struct PolicySet {
    /// The game.
    pub scenario: GameName,
    /// One policy per agent, in id order.
    pub policies: Vec<Policy>,
}

impl PolicySet {
    /// The deterministic control of `agent` (a name such as `agent_0`, the original's
    /// `agent 0`, or an id) for one network input.
    pub fn control(&self, agent: &str, obs: &[f32]) -> Result<[f32; 2], PolicyFileError> {
        let err = |message: String| PolicyFileError {
            path: format!("policy of '{}'", self.scenario),
            message,
            source: None,
        };
        let i = self
            .scenario
            .agent(agent)
            .map_err(|e| err(e.to_string()))?
            .0;
        let mut policy = self.policies[i].clone();
        // Deterministic mode draws no noise; the generator is only a formality.
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let action = policy
            .act(obs, false, &mut rng)
            .map_err(|e| err(e.to_string()))?;
        Ok(action.control())
    }
}

/// The name a policy file and a weights message give an actor head: `gumbel` or `tanh`.
pub fn head_name(head: ActorHead) -> &'static str {
    match head {
        ActorHead::Gumbel => "gumbel",
        ActorHead::Tanh { .. } => "tanh",
    }
}

/// Writes one actor per agent of `scenario`, in id order, to `path`.
pub fn write_policy_file(
    path: &Path,
    scenario: GameName,
    actors: &[Policy],
) -> Result<(), PolicyFileError> {
    let err = |m: String| PolicyFileError {
        path: path.display().to_string(),
        message: m,
        source: None,
    };
    let names = file_agent_names(scenario);
    if actors.len() != names.len() {
        return Err(err(format!(
            "{} actors for the {} agents of '{scenario}'",
            actors.len(),
            names.len()
        )));
    }
    let mut bytes_of: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    let mut head = ActorHead::Gumbel;
    let mut hidden = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let policy = &actors[i];
        head = policy.head();
        let net = policy.network();
        hidden = net.sizes()[1..net.sizes().len() - 1].to_vec();
        for t in net.tensors() {
            let raw: Vec<u8> = t.data.iter().flat_map(|v| v.to_le_bytes()).collect();
            bytes_of.push((format!("{name}.{}", t.name), t.shape.clone(), raw));
        }
    }
    let views: Vec<(String, TensorView<'_>)> = bytes_of
        .iter()
        .map(|(n, shape, raw)| {
            TensorView::new(Dtype::F32, shape.clone(), raw)
                .map(|v| (n.clone(), v))
                .map_err(|e| err(e.to_string()))
        })
        .collect::<Result<_, _>>()?;
    let mut meta = HashMap::new();
    meta.insert("format".to_string(), POLICY_FORMAT.to_string());
    meta.insert("version".to_string(), POLICY_VERSION.to_string());
    meta.insert("scenario".to_string(), scenario.as_str().to_string());
    meta.insert(
        "agents".to_string(),
        serde_json::to_string(names).unwrap_or_default(),
    );
    meta.insert(
        "obs_dims".to_string(),
        serde_json::to_string(scenario.obs_dims()).unwrap_or_default(),
    );
    meta.insert("actor_head".to_string(), head_name(head).to_string());
    meta.insert(
        "hidden".to_string(),
        serde_json::to_string(&hidden).unwrap_or_default(),
    );
    let bytes = safetensors::serialize(views, Some(meta)).map_err(|e| err(e.to_string()))?;
    write_atomic(path, &bytes).map_err(|e| PolicyFileError {
        path: path.display().to_string(),
        message: e.to_string(),
        source: Some(e),
    })
}

/// Reads a policy file (or a run folder holding `policy.safetensors`), checking every
/// name, shape and value.
pub fn read_policy_file(path: &Path) -> Result<PolicySet, PolicyFileError> {
    let file = if path.is_dir() {
        path.join("policy.safetensors")
    } else {
        path.to_path_buf()
    };
    let bytes = std::fs::read(&file).map_err(|e| PolicyFileError {
        path: file.display().to_string(),
        message: format!(
            "cannot read policy file: {e}; give a run folder or its policy.safetensors"
        ),
        source: None,
    })?;
    policy_set_from_bytes(&bytes, &file.display().to_string())
}

/// [`read_policy_file`] on a file's bytes; `origin` names the file in errors.
pub fn policy_set_from_bytes(bytes: &[u8], origin: &str) -> Result<PolicySet, PolicyFileError> {
    let err = |m: String| PolicyFileError {
        path: origin.to_string(),
        message: m,
        source: None,
    };
    let (_, header) = SafeTensors::read_metadata(bytes)
        .map_err(|e| err(format!("not a safetensors file: {e}")))?;
    let meta = header.metadata().clone().unwrap_or_default();
    let get = |k: &str| {
        meta.get(k).cloned().ok_or_else(|| {
            err(format!(
                "metadata has no '{k}'; expected a file written by `maddpg train`"
            ))
        })
    };
    if get("format")? != POLICY_FORMAT {
        return Err(err(format!("metadata format is not '{POLICY_FORMAT}'")));
    }
    let version = get("version")?;
    if version != POLICY_VERSION {
        return Err(err(format!(
            "policy file version {version}; this program reads version {POLICY_VERSION}"
        )));
    }
    let scenario: GameName = get("scenario")?.parse().map_err(|e| err(format!("{e}")))?;
    let head = match get("actor_head")?.as_str() {
        "gumbel" => ActorHead::Gumbel,
        "tanh" => ActorHead::tanh(),
        other => {
            return Err(err(format!(
                "actor_head '{other}' is neither 'gumbel' nor 'tanh'"
            )));
        }
    };
    let hidden: Vec<usize> = serde_json::from_str(&get("hidden")?)
        .map_err(|e| err(format!("hidden is not a list of sizes: {e}")))?;
    let tensors =
        SafeTensors::deserialize(bytes).map_err(|e| err(format!("not a safetensors file: {e}")))?;
    let mut policies = Vec::new();
    for (i, name) in file_agent_names(scenario).iter().enumerate() {
        let mut sizes = vec![scenario.obs_dims()[i]];
        sizes.extend(&hidden);
        sizes.push(head.output_dim());
        // Every parameter is an f32 of the file: larger sizes cannot be right, and are
        // refused before allocating.
        if Mlp::param_count(&sizes).is_none_or(|n| n > bytes.len() / 4) {
            return Err(err(format!(
                "hidden sizes {hidden:?} need more weights than the file's {} bytes hold",
                bytes.len()
            )));
        }
        let mut net = Mlp::zeros(&sizes).map_err(|e| err(e.to_string()))?;
        for t in net.tensor_names() {
            let key = format!("{name}.{t}");
            let view = tensors
                .tensor(&key)
                .map_err(|_| err(format!("tensor '{key}' is missing")))?;
            if view.dtype() != Dtype::F32 {
                return Err(err(format!(
                    "tensor '{key}' is {:?}, expected F32",
                    view.dtype()
                )));
            }
            let data: Vec<f32> = view
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            if let Some(k) = data.iter().position(|v| !v.is_finite()) {
                return Err(err(format!(
                    "tensor '{key}' value {k} is {}; weights must be finite",
                    data[k]
                )));
            }
            net.set_tensor(&t, view.shape(), &data)
                .map_err(|e| err(format!("tensor '{key}': {e}")))?;
        }
        let policy = Policy::from_network(net, head, CriticAction::Control)
            .map_err(|e| err(e.to_string()))?;
        policies.push(policy);
    }
    Ok(PolicySet { scenario, policies })
}
