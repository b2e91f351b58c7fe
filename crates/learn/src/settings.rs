//! Training parameters: one flat table, as ROS 2 parameters are, with the original's
//! defaults; read from `params/*.yaml` (`node: ros__parameters:` format) and overridden
//! by name from the command line.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use maddpg_params::{ParamKind, ParamType, Params};
use maddpg_world::GameName;
use maddpg_world::policy::BuiltinPolicy;

use crate::maddpg::{ActorHead, Algorithm, Config, CriticAction};
use maddpg_world::Env;
use maddpg_world::shaping::ShapingWeights;

/// Which reward the learner is trained on; reports always use the original.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardChoice {
    /// The game's own reward.
    #[default]
    Original,
    /// The game's shaped reward (see the world crate's shaping module).
    Shaped,
}

impl RewardChoice {
    /// The parameter's spelling, as users type it: `original` or `shaped`.
    pub fn as_str(self) -> &'static str {
        match self {
            RewardChoice::Original => "original",
            RewardChoice::Shaped => "shaped",
        }
    }
}

impl std::fmt::Display for RewardChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The actor head by name.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeadChoice {
    /// 5-way Gumbel-softmax movement (the original).
    #[default]
    Gumbel,
    /// Two tanh outputs with Gaussian exploration noise.
    Tanh,
}

maddpg_params::params! {
    /// Every training parameter, flat, with its ROS 2 parameter name: the one declaration
    /// of each (its default for `game`, range, description, and whether `maddpg train`
    /// has a named flag for it). All are read when a run starts, so read-only in the
    /// trainer node.
    #[derive(Clone, Debug, PartialEq)]
    pub struct TrainParams for game: GameName {
        /// Game: simple or ranger_poacher_uav
        #[param(read_only, flag)]
        scenario: GameName = game,
        /// Episodes to train
        #[param(range(1, i64::MAX), read_only, flag)]
        episodes: u64 = game.spec().defaults.episodes,
        /// Time limit of an episode in steps
        #[param(range(1, 1_000_000), read_only, flag)]
        max_episode_len: u32 = game.spec().defaults.max_episode_len,
        /// Episodes per learning-curve block and checkpoint
        #[param(range(1, i64::MAX), read_only, flag)]
        save_rate: usize = game.spec().defaults.save_rate,
        /// Seed of the episodes' resets and of the learner
        #[param(range(0, i64::MAX), read_only, flag)]
        seed: u64 = 0,
        /// Agents (from id 0) that form the adversary team
        #[param(range(0, i64::MAX), read_only, flag)]
        num_adversaries: usize = game.spec().num_adversaries,
        /// maddpg, ddpg or scripted (plays the game's script, in process only) for the good team
        #[param(read_only, flag)]
        good_policy: Algorithm = Algorithm::Maddpg,
        /// maddpg, ddpg or scripted (plays the game's script, in process only) for the adversaries
        #[param(read_only, flag)]
        adv_policy: Algorithm = Algorithm::Maddpg,
        /// What a team set to scripted plays: scripted (the game's baseline), idle (stands still) or random; idle or random is a weaker opponent for a curriculum's first stage. Demonstrations always play the baseline
        #[param(read_only)]
        scripted_plays: BuiltinPolicy = BuiltinPolicy::Scripted,
        /// Other players of the scripted team, beside scripted_plays: each a policy file (a run folder or its .safetensors, relative to the working folder, with an actor for every agent of this game; its actors play deterministically) or a built-in (scripted, idle, random). Each episode the team plays one of scripted_plays and these, drawn uniformly from the seed and the episode's index (an entry named twice, twice as often), so a learning team also meets earlier learned opponents, or a weak and a strong one. Validations (select_every) still play the script alone. In process only; empty, the original, plays scripted_plays in every episode
        #[param(read_only)]
        opponent_pool: Vec<String> = Vec::new(),
        /// Share of episodes, in [0, 1], in which the good team plays the game's script while it learns from them as demonstrations (in process only; 0, the original, never)
        #[param(range(0.0, 1.0), read_only)]
        good_demo_rate: f64 = 0.0,
        /// Share of episodes, in [0, 1], in which the adversaries play the game's script while they learn from them as demonstrations (in process only; 0, the original, never)
        #[param(range(0.0, 1.0), read_only)]
        adv_demo_rate: f64 = 0.0,
        /// Run folder or checkpoint.json whose networks start this run's learning agents (a curriculum's earlier stage, e.g. self-play before --adv-policy scripted), or a trainer parameter file (.yaml, relative to the working folder; maddpg train only) whose stage the run trains first into RUN/warm_start; empty, the original, starts fresh
        #[param(read_only)]
        warm_start: String = String::new(),
        /// original or shaped: the reward the learner is trained on
        #[param(read_only, flag)]
        reward: RewardChoice = RewardChoice::Original,
        /// Shaped reward only: the poacher's potential per unit of capture progress (counter / 20); larger pays more for each step held on an animal and costs more for letting go
        #[param(range(0.0, 1000.0), read_only)]
        shaping_poacher_progress: f64 = ShapingWeights::default().poacher_progress,
        /// Shaped reward only: bonus the poacher earns on the step it captures an animal, on top of the game's +1.25 (0, the documented design, pays none)
        #[param(range(0.0, 1000.0), read_only)]
        shaping_poacher_capture: f64 = ShapingWeights::default().poacher_capture,
        /// Shaped reward only: what the poacher pays every step, so that a sooner capture is worth more (0, the documented design, pays nothing)
        #[param(range(0.0, 1000.0), read_only)]
        shaping_poacher_step_cost: f64 = ShapingWeights::default().poacher_step_cost,
        /// Shaped reward only: the ranger's and UAV's chase potentials use the true distance to a hidden poacher too (false, the documented design, a constant while it is hidden)
        #[param(read_only)]
        shaping_chase_unseen: bool = ShapingWeights::default().chase_unseen,
        /// Replay each sampled transition under one of the field's 8 symmetries (its 4 rotations, mirrored or not), drawn per sample: the game is the same under each, so one experience teaches all 8 (false, the original, replays as stored)
        #[param(read_only)]
        symmetric_replay: bool = false,
        /// Episodes between validations: each learning team plays select_episodes episodes of seed select_seed against the other team's script, and the run's policy file keeps each team's actors from its best validation by mean original return (last_policy.safetensors the last ones; a warm start from the run takes its last networks). In process only; 0, the original, keeps the last actors
        #[param(range(0, i64::MAX), read_only)]
        select_every: u64 = 0,
        /// Episodes of each validation (select_every)
        #[param(range(1, 1_000_000), read_only)]
        select_episodes: usize = 1000,
        /// Seed of the validation episodes (select_every); keep it apart from the evaluation's (maddpg eval plays 12345)
        #[param(range(0, i64::MAX), read_only)]
        select_seed: u64 = 54321,
        /// Adam learning rate
        #[param(read_only, flag)]
        lr: f32 = Config::default().lr,
        /// Learning rate at the last episode: positive, the rate moves linearly from lr at the first episode to it at the run's last (episodes, as the run's parameters give it now); 0, the original, keeps lr throughout
        #[param(range(0.0, 1000.0), read_only)]
        lr_end: f32 = 0.0,
        /// Adam beta1
        #[param(read_only)]
        adam_beta1: f32 = Config::default().adam_beta1,
        /// Adam beta2
        #[param(read_only)]
        adam_beta2: f32 = Config::default().adam_beta2,
        /// Adam epsilon
        #[param(read_only)]
        adam_eps: f32 = Config::default().adam_eps,
        /// Discount, in [0, 1]
        #[param(range(0.0, 1.0), read_only, flag)]
        gamma: f32 = Config::default().gamma,
        /// Soft target update rate, in [0, 1]
        #[param(range(0.0, 1.0), read_only, flag)]
        tau: f32 = Config::default().tau,
        /// Mini-batch size
        #[param(range(1, i64::MAX), read_only, flag)]
        batch_size: usize = Config::default().batch_size,
        /// Replay capacity in transitions
        #[param(range(1, i64::MAX), read_only)]
        buffer_capacity: usize = Config::default().buffer_capacity,
        /// Train steps between update rounds
        #[param(range(1, i64::MAX), read_only)]
        update_every: u64 = Config::default().update_every,
        /// Per-tensor gradient-norm clip (positive)
        #[param(read_only)]
        grad_clip: f32 = Config::default().grad_clip,
        /// Units of each hidden layer (the original's --num-units, twice)
        #[param(range(1, i64::MAX), read_only)]
        hidden: Vec<usize> = Config::default().hidden,
        /// Weight of the actor's mean(logits^2) penalty
        #[param(range(0.0, 1000.0), read_only)]
        policy_reg: f32 = Config::default().policy_reg,
        /// control (u) or movement (the 5-way sample) as the critic's action input
        #[param(read_only)]
        critic_action: CriticAction = Config::default().critic_action,
        /// gumbel or tanh actor head
        #[param(read_only)]
        actor_head: HeadChoice = HeadChoice::Gumbel,
        /// Exploration noise of the tanh head
        #[param(range(0.0, 10.0), read_only)]
        tanh_noise_std: f32 = 0.1,
        /// Threads of an update round: 1 or 2 (the batch is split in two fixed halves either way, so results do not depend on it)
        #[param(range(1, 2), read_only)]
        update_threads: usize = Config::default().update_threads,
    }
}

impl ParamType for RewardChoice {
    const KIND: ParamKind = ParamKind::String;
    fn choices() -> Option<Vec<&'static str>> {
        Some(vec!["original", "shaped"])
    }
}

impl ParamType for HeadChoice {
    const KIND: ParamKind = ParamKind::String;
    fn choices() -> Option<Vec<&'static str>> {
        Some(vec!["gumbel", "tanh"])
    }
}

impl TrainParams {
    /// The defaults for `game` (see [`TrainParams`]'s declaration).
    pub fn for_game(game: GameName) -> Self {
        <Self as Params>::defaults(game)
    }

    /// The weights of the shaped reward: the documented design with this run's options.
    pub fn shaping_weights(&self) -> ShapingWeights {
        ShapingWeights {
            poacher_progress: self.shaping_poacher_progress,
            poacher_capture: self.shaping_poacher_capture,
            poacher_step_cost: self.shaping_poacher_step_cost,
            chase_unseen: self.shaping_chase_unseen,
            ..ShapingWeights::default()
        }
    }

    /// The game's mirror when replay is symmetric ([`TrainParams::symmetric_replay`]).
    pub fn mirror(&self) -> Option<maddpg_world::symmetry::MirrorObservation> {
        self.symmetric_replay
            .then(|| self.scenario.spec().mirror_observation)
    }

    /// Each agent's algorithm: adversaries first.
    pub fn algorithms(&self) -> Vec<Algorithm> {
        (0..self.scenario.obs_dims().len())
            .map(|i| {
                if i < self.num_adversaries {
                    self.adv_policy
                } else {
                    self.good_policy
                }
            })
            .collect()
    }

    /// These parameters with `overrides` applied one by one; each is checked by name and type.
    pub fn with_overrides(
        &self,
        overrides: &BTreeMap<String, Value>,
        origin: &str,
    ) -> Result<Self, ParamError> {
        let mut current =
            serde_json::to_value(self).map_err(|e| ParamError::internal(e.to_string()))?;
        for (name, value) in overrides {
            let Value::Object(map) = &mut current else {
                return Err(ParamError::internal("parameters are not a table".into()));
            };
            if !map.contains_key(name) {
                return Err(ParamError::Unknown {
                    origin: origin.to_string(),
                    name: name.clone(),
                    known: known_names(),
                });
            }
            map.insert(name.clone(), value.clone());
            let bad = |message: String| ParamError::BadValue {
                origin: origin.to_string(),
                name: name.clone(),
                value: value.to_string(),
                message,
            };
            let parsed =
                serde_json::from_value::<Self>(current.clone()).map_err(|e| bad(e.to_string()))?;
            // A number too large for its type parses as infinity, which no table can hold.
            let reparsed = serde_json::to_value(&parsed).map_err(|e| bad(e.to_string()))?;
            if reparsed.get(name).is_none_or(Value::is_null) {
                return Err(bad("not a finite number of the parameter's type".into()));
            }
        }
        serde_json::from_value(current).map_err(|e| ParamError::internal(e.to_string()))
    }

    /// The learner's configuration these parameters describe.
    pub fn learner_config(&self) -> Config {
        Config {
            lr: self.lr,
            adam_beta1: self.adam_beta1,
            adam_beta2: self.adam_beta2,
            adam_eps: self.adam_eps,
            gamma: self.gamma,
            tau: self.tau,
            batch_size: self.batch_size,
            buffer_capacity: self.buffer_capacity,
            update_every: self.update_every,
            grad_clip: self.grad_clip,
            hidden: self.hidden.clone(),
            policy_reg: self.policy_reg,
            update_threads: self.update_threads,
            max_episode_len: self.max_episode_len as usize,
            critic_action: self.critic_action,
            actor_head: match self.actor_head {
                HeadChoice::Gumbel => ActorHead::Gumbel,
                HeadChoice::Tanh => ActorHead::Tanh {
                    noise_std: self.tanh_noise_std,
                },
            },
            ..Config::default()
        }
    }

    /// Checks every value for range and consistency; the error names the parameter.
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |m: String| Err(ParamError::Range(m));
        // The learner's own checks first, so their messages stay what its users know.
        self.learner_config()
            .validate()
            .map_err(|e| ParamError::Range(e.to_string()))?;
        self.check_ranges().map_err(ParamError::Range)?;
        for (name, rate, algorithm) in [
            ("good_demo_rate", self.good_demo_rate, self.good_policy),
            ("adv_demo_rate", self.adv_demo_rate, self.adv_policy),
        ] {
            if rate > 0.0 && !algorithm.learns() {
                return bad(format!(
                    "{name} {rate} asks a scripted team, which plays its script in every episode, to demonstrate it; set {name} 0 or let the team learn (maddpg or ddpg)"
                ));
            }
            if rate > 0.0 && self.critic_action != CriticAction::Control {
                return bad(format!(
                    "{name} {rate} needs critic_action control: a script's control has no 5-way movement sample to store"
                ));
            }
        }
        if self.select_every > 0 && !self.good_policy.learns() && !self.adv_policy.learns() {
            return bad(format!(
                "select_every {} validates the learning teams, and both play their scripts; let a team learn or set select_every 0",
                self.select_every
            ));
        }
        if !self.opponent_pool.is_empty() && self.good_policy.learns() && self.adv_policy.learns() {
            return bad(
                "opponent_pool plays the scripted team (in process only), and neither team is scripted; set good_policy or adv_policy scripted, or leave opponent_pool empty".into(),
            );
        }
        if self.symmetric_replay && self.critic_action != CriticAction::Control {
            return bad(
                "symmetric_replay moves the critic's action as a planar control; set critic_action control or symmetric_replay false".into(),
            );
        }
        if self.scripted_plays != BuiltinPolicy::Scripted
            && self.good_policy.learns()
            && self.adv_policy.learns()
        {
            return bad(format!(
                "scripted_plays {} is what a scripted team plays, and neither team is scripted; set good_policy or adv_policy scripted, or leave scripted_plays scripted",
                self.scripted_plays
            ));
        }
        if self.reward != RewardChoice::Shaped
            && self.shaping_weights() != ShapingWeights::default()
        {
            return bad(
                "the shaping_* parameters change the shaped reward, and this run trains on the original; set reward shaped or leave them at their defaults".into(),
            );
        }
        if self.reward == RewardChoice::Shaped
            && Env::new(self.scenario, 0, 1)
                .with_shaping(self.shaping_weights(), 0.95)
                .is_err()
        {
            return bad(format!(
                "reward 'shaped' is defined for ranger_poacher_uav only, not '{}'; use reward 'original'",
                self.scenario
            ));
        }
        Ok(())
    }
}

/// Every training parameter's name, alphabetically, for messages.
fn known_names() -> String {
    let mut names = TrainParams::names();
    names.sort_unstable();
    names.join(", ")
}

/// A parameter that could not be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The file could not be read or is not ROS 2 parameter YAML.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What is wrong and what is expected.
        message: String,
    },
    /// A name that is not a parameter.
    #[error("{origin}: unknown parameter '{name}'; known parameters: {known}")]
    Unknown {
        /// File or command line.
        origin: String,
        /// The name given.
        name: String,
        /// Every known name.
        known: String,
    },
    /// A value of the wrong type.
    #[error("{origin}: parameter '{name}' cannot be {value}: {message}")]
    BadValue {
        /// File or command line.
        origin: String,
        /// The parameter.
        name: String,
        /// The value given.
        value: String,
        /// What was expected.
        message: String,
    },
    /// Values of the right type but out of range or inconsistent.
    #[error("{0}")]
    Range(String),
    /// `name=value` on the command line without `=`.
    #[error("parameter override '{0}' must look like name=value")]
    Syntax(String),
    /// A bug: the parameter table could not be converted.
    #[error("internal parameter error: {0}")]
    Internal(String),
}

impl ParamError {
    fn internal(m: String) -> Self {
        ParamError::Internal(m)
    }
}

/// The parameters of `node` (its fully qualified name, with or without the leading `/`)
/// in a ROS 2 parameter file (`node: ros__parameters: {...}`). Every entry whose key
/// names the node counts, with rcl's wildcards ([`key_names_node`]: `/**`, `/**/policy`,
/// `/*/policy`, `/s1/**`), from the most general to the node's own entry, so a more
/// specific entry's value wins.
pub fn read_ros_params(path: &Path, node: &str) -> Result<BTreeMap<String, Value>, ParamError> {
    let bytes = std::fs::read(path).map_err(|e| ParamError::File {
        path: path.display().to_string(),
        message: format!("cannot read: {e}"),
    })?;
    parse_ros_params(&bytes, &path.display().to_string(), node)
}

/// [`read_ros_params`] on a file's bytes; `origin` names the file in errors.
pub fn parse_ros_params(
    bytes: &[u8],
    origin: &str,
    node: &str,
) -> Result<BTreeMap<String, Value>, ParamError> {
    let file_err = |message: String| ParamError::File {
        path: origin.to_string(),
        message,
    };
    let text = std::str::from_utf8(bytes).map_err(|e| {
        file_err(format!(
            "not UTF-8 text: {e}; expected a YAML parameter file"
        ))
    })?;
    let doc: Value =
        serde_norway::from_str(text).map_err(|e| file_err(format!("not valid YAML: {e}")))?;
    let Value::Object(nodes) = doc else {
        return Err(file_err(format!(
            "expected a table of nodes like `{node}: {{ros__parameters: {{...}}}}`"
        )));
    };
    let mut out = BTreeMap::new();
    let mut found = false;
    let fqn = format!("/{}", node.trim_start_matches('/'));
    let mut keys: Vec<&String> = nodes.keys().filter(|k| key_names_node(k, &fqn)).collect();
    keys.sort_by_key(|k| generality(k));
    for key in keys {
        let entry = &nodes[key];
        let params = entry
            .get("ros__parameters")
            .ok_or_else(|| file_err(format!("entry '{key}' has no 'ros__parameters' table")))?;
        let Value::Object(params) = params else {
            return Err(file_err(format!("'{key}.ros__parameters' must be a table")));
        };
        flatten("", params, &mut out);
        found = true;
    }
    if !found {
        let present: Vec<&String> = nodes.keys().collect();
        return Err(file_err(format!(
            "no parameters for node '{node}' (entries present: {present:?}); expected `{node}: {{ros__parameters: {{...}}}}`"
        )));
    }
    Ok(out)
}

/// Whether a parameter file's key names the node `fqn` (`/s1/ranger/policy`), as rcl
/// matches them: the key is a fully qualified name (the leading `/` optional) in which
/// `*` stands for one namespace level or the name, and `**` for any number of levels,
/// none included. `/**` names every node.
pub fn key_names_node(key: &str, fqn: &str) -> bool {
    fn levels(s: &str) -> Vec<&str> {
        s.split('/').filter(|t| !t.is_empty()).collect()
    }
    fn matches(pattern: &[&str], name: &[&str]) -> bool {
        match pattern.split_first() {
            None => name.is_empty(),
            Some((&"**", rest)) => (0..=name.len()).any(|k| matches(rest, &name[k..])),
            Some((&"*", rest)) => !name.is_empty() && matches(rest, &name[1..]),
            Some((level, rest)) => name.first() == Some(level) && matches(rest, &name[1..]),
        }
    }
    matches(&levels(key), &levels(fqn))
}

/// The order entries apply in: more `**`, then more `*`, then fewer named levels first,
/// so the node's own entry comes last and wins.
fn generality(
    key: &str,
) -> (
    std::cmp::Reverse<usize>,
    std::cmp::Reverse<usize>,
    usize,
    String,
) {
    let levels: Vec<&str> = key.split('/').filter(|t| !t.is_empty()).collect();
    let count = |w: &str| levels.iter().filter(|l| **l == w).count();
    let (any, one) = (count("**"), count("*"));
    (
        std::cmp::Reverse(any),
        std::cmp::Reverse(one),
        levels.len() - any - one,
        key.to_string(),
    )
}

fn flatten(
    prefix: &str,
    table: &serde_json::Map<String, Value>,
    out: &mut BTreeMap<String, Value>,
) {
    for (k, v) in table {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Value::Object(inner) => flatten(&name, inner, out),
            other => {
                out.insert(name, other.clone());
            }
        }
    }
}

/// Parses `name=value` (the value as YAML: `0.01`, `ddpg`, `[64, 64]`).
pub fn parse_override(text: &str) -> Result<(String, Value), ParamError> {
    let (name, value) = text
        .split_once('=')
        .or_else(|| text.split_once(":="))
        .ok_or_else(|| ParamError::Syntax(text.to_string()))?;
    let name = name.trim().trim_end_matches(':').to_string();
    if name.is_empty() {
        return Err(ParamError::Syntax(text.to_string()));
    }
    Ok((name, parse_value(value)))
}

/// A value typed on the command line, read as YAML (`0.01`, `ddpg`, `[64, 64]`); text
/// that is not YAML is the string itself.
pub fn parse_value(text: &str) -> Value {
    serde_norway::from_str(text).unwrap_or_else(|_| Value::String(text.to_string()))
}

/// The parameters of a run: game defaults, then a parameter file, then command-line overrides.
pub fn resolve(
    file: Option<&Path>,
    node: &str,
    overrides: &BTreeMap<String, Value>,
) -> Result<TrainParams, ParamError> {
    let from_file = match file {
        Some(p) => read_ros_params(p, node)?,
        None => BTreeMap::new(),
    };
    let origin = file.map(|p| p.display().to_string()).unwrap_or_default();
    resolve_values(&from_file, &origin, overrides)
}

/// [`resolve`] from a parameter file's values already read; `origin` names the file.
pub fn resolve_values(
    from_file: &BTreeMap<String, Value>,
    origin: &str,
    overrides: &BTreeMap<String, Value>,
) -> Result<TrainParams, ParamError> {
    let scenario_value = overrides
        .get("scenario")
        .or_else(|| from_file.get("scenario"))
        .cloned();
    let game = match scenario_value {
        Some(v) => {
            let origin = if overrides.contains_key("scenario") {
                "command line".to_string()
            } else {
                origin.to_string()
            };
            serde_json::from_value::<GameName>(v.clone()).map_err(|e| ParamError::BadValue {
                origin,
                name: "scenario".into(),
                value: v.to_string(),
                message: e.to_string(),
            })?
        }
        None => GameName::DEFAULT,
    };
    layered(
        TrainParams::for_game(game),
        &[(origin, from_file), ("command line", overrides)],
    )
}

/// `base` with each layer of values applied in turn (a file, then the command line, say),
/// checked as a whole at the end. An invalid result names the layer whose values made it
/// so: the last one that turned a valid configuration invalid (a later layer may still
/// mend what an earlier one broke).
pub fn layered(
    base: TrainParams,
    layers: &[(&str, &BTreeMap<String, Value>)],
) -> Result<TrainParams, ParamError> {
    let mut current = base;
    let mut valid = current.validate().is_ok();
    let mut blame = None;
    for &(origin, values) in layers {
        if values.is_empty() {
            continue;
        }
        let next = current.with_overrides(values, origin)?;
        let next_valid = next.validate().is_ok();
        if valid && !next_valid {
            blame = Some(origin);
        }
        (current, valid) = (next, next_valid);
    }
    match (current.validate(), blame) {
        (Err(ParamError::Range(message)), Some(origin)) if !origin.is_empty() => {
            Err(ParamError::Range(format!("{origin}: {message}")))
        }
        (Err(e), _) => Err(e),
        (Ok(()), _) => Ok(current),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_name_nodes_as_rcl_matches_them() {
        for (key, fqn, names) in [
            ("/**", "/trainer", true),
            ("/**", "/s1/uav/policy", true),
            ("trainer", "/trainer", true),
            ("/trainer", "/trainer", true),
            ("/trainer", "/s1/trainer", false),
            ("/**/policy", "/policy", true),
            ("/**/policy", "/s1/uav/policy", true),
            ("/*/policy", "/uav/policy", true),
            ("/*/policy", "/s1/uav/policy", false),
            ("/*/policy", "/policy", false),
            ("/s1/**", "/s1/uav/policy", true),
            ("/s1/**", "/s2/uav/policy", false),
            ("/s1/*/policy", "/s1/uav/policy", true),
            ("/**/uav/**", "/s1/uav/policy", true),
            ("/uav/policy", "/uav/policy/x", false),
        ] {
            assert_eq!(key_names_node(key, fqn), names, "{key} names {fqn}");
        }
    }

    #[test]
    fn a_reward_prints_as_its_parameter_spelling() {
        for r in [RewardChoice::Original, RewardChoice::Shaped] {
            assert_eq!(serde_json::to_value(r).unwrap(), r.to_string());
        }
        assert_eq!(RewardChoice::Original.to_string(), "original");
        assert_eq!(RewardChoice::Shaped.to_string(), "shaped");
    }

    fn repo_file(name: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(name)
    }

    #[test]
    fn every_parameter_has_a_description_and_its_default_is_in_range() {
        for game in GameName::ALL {
            let specs = TrainParams::specs(game);
            assert_eq!(specs.len(), TrainParams::names().len());
            for spec in specs {
                assert!(!spec.description.is_empty(), "{}", spec.name);
                assert_eq!(spec.check(&spec.default), Ok(()), "{}", spec.name);
            }
        }
    }

    #[test]
    fn an_invalid_configuration_names_the_layer_that_made_it_so() {
        let file: BTreeMap<String, Value> = [("gamma".to_string(), Value::from(2.0))].into();
        let none = BTreeMap::new();
        let base = TrainParams::for_game(GameName::Simple);
        let e = layered(base.clone(), &[("t.yaml", &file), ("command line", &none)])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t.yaml: ") && e.contains("gamma must be in [0, 1]"),
            "{e}"
        );
        // A later layer mends it: valid, and the mended value wins.
        let mend: BTreeMap<String, Value> = [("gamma".to_string(), Value::from(0.9))].into();
        let p = layered(base.clone(), &[("t.yaml", &file), ("command line", &mend)]).unwrap();
        assert!((p.gamma - 0.9).abs() < 1e-6);
        // Broken again by the last layer: that layer is named.
        let tau: BTreeMap<String, Value> = [("tau".to_string(), Value::from(-1.0))].into();
        let e = layered(base, &[("t.yaml", &mend), ("command line", &tau)])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("command line: ") && e.contains("tau"), "{e}");
    }

    #[test]
    fn the_shaping_options_build_the_weights_and_need_the_shaped_reward() {
        let base = TrainParams::for_game(GameName::RangerPoacherUav);
        assert_eq!(base.shaping_weights(), ShapingWeights::default());
        let options = TrainParams {
            shaping_poacher_capture: 4.0,
            shaping_poacher_step_cost: 0.01,
            shaping_poacher_progress: 2.0,
            shaping_chase_unseen: true,
            ..base.clone()
        };
        let e = options.validate().unwrap_err().to_string();
        assert!(
            e.contains("shaping_*") && e.contains("reward shaped"),
            "{e}"
        );
        let shaped = TrainParams {
            reward: RewardChoice::Shaped,
            ..options
        };
        shaped.validate().unwrap();
        let w = shaped.shaping_weights();
        assert_eq!(
            (
                w.poacher_capture,
                w.poacher_step_cost,
                w.poacher_progress,
                w.chase_unseen
            ),
            (4.0, 0.01, 2.0, true)
        );
        assert_eq!(w.ranger_distance, ShapingWeights::default().ranger_distance);

        let movement = TrainParams {
            symmetric_replay: true,
            critic_action: CriticAction::Movement,
            ..base
        };
        let e = movement.validate().unwrap_err().to_string();
        assert!(
            e.contains("symmetric_replay") && e.contains("critic_action control"),
            "{e}"
        );
    }

    #[test]
    fn shipped_parameter_files_hold_exactly_the_defaults() {
        let cases = [
            (
                "params/trainer.yaml",
                TrainParams::for_game(GameName::RangerPoacherUav),
            ),
            (
                "params/trainer_simple.yaml",
                TrainParams::for_game(GameName::Simple),
            ),
            (
                "params/trainer_shaped.yaml",
                TrainParams {
                    reward: RewardChoice::Shaped,
                    ..TrainParams::for_game(GameName::RangerPoacherUav)
                },
            ),
        ];
        for (file, want) in cases {
            let path = repo_file(file);
            let got = resolve(Some(&path), "trainer", &BTreeMap::new()).unwrap();
            assert_eq!(got, want, "{file} has drifted from the defaults");
            // Every parameter, the empty arrays at their defaults as comments.
            let listed = read_ros_params(&path, "trainer").unwrap();
            let text = std::fs::read_to_string(&path).unwrap();
            for name in TrainParams::names() {
                let commented = maddpg_params::empty_array_default_line("    ", name);
                assert!(
                    listed.contains_key(name) != text.contains(&commented),
                    "{file} lists {name} once"
                );
            }
        }
    }

    #[test]
    fn ros_format_wildcard_nesting_and_overrides() {
        let dir = std::env::temp_dir().join(format!("params-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("p.yaml");
        std::fs::write(
            &p,
            "/**:\n  ros__parameters:\n    seed: 4\ntrainer:\n  ros__parameters:\n    scenario: simple\n    lr: 1.0e-3\n    hidden: [32, 32]\n",
        )
        .unwrap();
        let mut o = BTreeMap::new();
        let (k, v) = parse_override("episodes:=7").unwrap();
        o.insert(k, v);
        let got = resolve(Some(&p), "trainer", &o).unwrap();
        assert_eq!(got.scenario, GameName::Simple);
        assert_eq!(got.max_episode_len, 25, "the game's defaults apply");
        assert_eq!((got.seed, got.lr, got.episodes), (4, 1e-3, 7));
        assert_eq!(got.hidden, vec![32, 32]);
        assert!(matches!(
            parse_override("novalue"),
            Err(ParamError::Syntax(_))
        ));
        // `/**` applies to every node; a node without its own entry gets just that.
        let other = resolve(Some(&p), "policy", &BTreeMap::new()).unwrap();
        assert_eq!(
            (other.seed, other.scenario),
            (4, GameName::RangerPoacherUav)
        );
        // `/**/<name>` applies to a node of that name in any namespace, before its own entry.
        std::fs::write(
            &p,
            "/**/policy:\n  ros__parameters:\n    seed: 2\n    lr: 0.5\nuav/policy:\n  ros__parameters:\n    seed: 3\n",
        )
        .unwrap();
        let uav = read_ros_params(&p, "uav/policy").unwrap();
        assert_eq!(
            (uav["seed"].as_i64(), uav["lr"].as_f64()),
            (Some(3), Some(0.5))
        );
        assert_eq!(
            read_ros_params(&p, "s2/ranger/policy").unwrap()["seed"].as_i64(),
            Some(2)
        );
        assert!(read_ros_params(&p, "trainer").is_err());
        // rcl's other wildcards: `*` for one level, `**` for any number, anywhere.
        std::fs::write(
            &p,
            "/*/policy:\n  ros__parameters:\n    seed: 5\n/s1/**:\n  ros__parameters:\n    seed: 6\n    lr: 0.25\n/s1/*/policy:\n  ros__parameters:\n    seed: 7\n",
        )
        .unwrap();
        let seed = |node: &str| read_ros_params(&p, node).map(|v| v["seed"].as_i64());
        assert_eq!(seed("uav/policy").unwrap(), Some(5));
        assert_eq!(
            seed("/s1/uav/policy").unwrap(),
            Some(7),
            "the most specific wins"
        );
        assert_eq!(seed("s1/simulator").unwrap(), Some(6));
        assert_eq!(
            read_ros_params(&p, "s1/uav/policy").unwrap()["lr"].as_f64(),
            Some(0.25)
        );
        assert!(
            read_ros_params(&p, "s2/ranger/policy").is_err(),
            "`*` is one level"
        );
        std::fs::write(&p, "simulator:\n  ros__parameters:\n    seed: 1\n").unwrap();
        let e = resolve(Some(&p), "trainer", &BTreeMap::new())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("p.yaml") && e.contains("no parameters for node 'trainer'"),
            "{e}"
        );
        std::fs::write(&p, "trainer:\n  ros__parameters:\n    batch_size: -3\n").unwrap();
        let e = resolve(Some(&p), "trainer", &BTreeMap::new())
            .unwrap_err()
            .to_string();
        assert!(e.contains("batch_size") && e.contains("p.yaml"), "{e}");
        std::fs::write(&p, "trainer: [oops\n").unwrap();
        let e = resolve(Some(&p), "trainer", &BTreeMap::new())
            .unwrap_err()
            .to_string();
        assert!(e.contains("not valid YAML"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
