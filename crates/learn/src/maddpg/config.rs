//! The learner's settings and the choices per agent: algorithm, actor head, critic action.

use serde::{Deserialize, Serialize};

use crate::LearnError;
use maddpg_nn::gumbel::MOVEMENT_DIM;
use maddpg_nn::optim::AdamConfig;
use maddpg_nn::tanh_head::CONTROL_DIM;

/// What the critic takes as an agent's action.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CriticAction {
    /// The planar control `u` (2 values): what this project's design uses.
    #[default]
    Control,
    /// The 5-value Gumbel-softmax sample, as the original.
    Movement,
}

impl CriticAction {
    /// Values per agent in the critic's input.
    pub fn dim(self) -> usize {
        match self {
            CriticAction::Control => CONTROL_DIM,
            CriticAction::Movement => MOVEMENT_DIM,
        }
    }
}

/// The actor's output head.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum ActorHead {
    /// 5 logits, Gumbel-softmax sample, control `(a1 - a2, a3 - a4)`: the original.
    #[default]
    Gumbel,
    /// 2 outputs, `u = tanh(out)`; exploration adds N(0, noise_std²) and clamps to [-1, 1].
    /// Targets and the actor loss use the deterministic `tanh(out)`, as DDPG.
    Tanh {
        /// Standard deviation of the exploration noise.
        noise_std: f32,
    },
}

impl ActorHead {
    /// The default continuous head (noise std 0.1).
    pub fn tanh() -> Self {
        ActorHead::Tanh { noise_std: 0.1 }
    }

    /// Number of actor outputs.
    pub fn output_dim(self) -> usize {
        match self {
            ActorHead::Gumbel => MOVEMENT_DIM,
            ActorHead::Tanh { .. } => CONTROL_DIM,
        }
    }
}

/// Per-agent algorithm, as the original's `--good-policy` / `--adv-policy`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    /// Centralised critic on all observations then all actions.
    Maddpg,
    /// Critic on the agent's own observation and action (`local_q_func`).
    Ddpg,
    /// Not learned: the agent plays its game's scripted baseline, and the learners'
    /// critic targets take the script's stored action at the next state (not this
    /// agent's target actor, which never trains). Needs the `Control` critic action.
    Scripted,
}

impl Algorithm {
    /// Whether the learner trains this agent's networks.
    pub fn learns(self) -> bool {
        self != Algorithm::Scripted
    }
}

/// Which of an agent's four networks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum NetKind {
    /// The policy being trained.
    Actor,
    /// The Q function being trained.
    Critic,
    /// Polyak-averaged policy used for targets.
    TargetActor,
    /// Polyak-averaged Q function used for targets.
    TargetCritic,
}

/// Learner settings; `Default` is the original's numbers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Config {
    /// Adam learning rate, both networks.
    pub lr: f32,
    /// Adam first-moment decay.
    pub adam_beta1: f32,
    /// Adam second-moment decay.
    pub adam_beta2: f32,
    /// Adam epsilon.
    pub adam_eps: f32,
    /// Discount.
    pub gamma: f32,
    /// Polyak rate of the target networks.
    pub tau: f32,
    /// Samples per gradient step.
    pub batch_size: usize,
    /// Replay capacity in transitions.
    pub buffer_capacity: usize,
    /// Update only on train steps divisible by this.
    pub update_every: u64,
    /// Per-tensor gradient norm clip.
    pub grad_clip: f32,
    /// Hidden layer sizes of every actor and critic.
    pub hidden: Vec<usize>,
    /// Weight of `mean(logits²)` in the actor loss.
    pub policy_reg: f32,
    /// Episode length; warm-up is `batch_size * max_episode_len` transitions.
    pub max_episode_len: usize,
    /// What the critic takes as actions.
    pub critic_action: CriticAction,
    /// The actor's output head.
    pub actor_head: ActorHead,
    /// Start targets as copies of their networks; the original (false) initialises them independently.
    pub init_targets_from_source: bool,
    /// Threads an update round runs on, 1 or 2. The batch is always split
    /// into the same two halves whose gradients are summed in a fixed order,
    /// so both settings give bit-identical results; 2 runs the halves at once.
    pub update_threads: usize,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            lr: 1e-2,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            gamma: 0.95,
            tau: 0.01,
            batch_size: 1024,
            buffer_capacity: 1_000_000,
            update_every: 100,
            grad_clip: 0.5,
            hidden: vec![64, 64],
            policy_reg: 1e-3,
            max_episode_len: 25,
            critic_action: CriticAction::Control,
            actor_head: ActorHead::Gumbel,
            init_targets_from_source: false,
            update_threads: 2,
        }
    }
}

impl Config {
    /// Adam settings derived from this config.
    pub fn adam(&self) -> AdamConfig {
        AdamConfig {
            lr: self.lr,
            beta1: self.adam_beta1,
            beta2: self.adam_beta2,
            eps: self.adam_eps,
        }
    }

    /// Transitions needed before the first update.
    pub fn warmup_len(&self) -> usize {
        self.batch_size.saturating_mul(self.max_episode_len)
    }

    /// Checks every value; the error says which field and why.
    pub fn validate(&self) -> Result<(), LearnError> {
        let bad = |m: String| Err(LearnError::Config(m));
        self.adam().validate()?;
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad(format!("gamma must be in [0, 1], got {}", self.gamma));
        }
        if !(0.0..=1.0).contains(&self.tau) {
            return bad(format!("tau must be in [0, 1], got {}", self.tau));
        }
        if self.batch_size == 0 {
            return bad("batch_size must be at least 1".into());
        }
        if self.buffer_capacity == 0 {
            return bad("buffer_capacity must be at least 1".into());
        }
        if self.update_every == 0 {
            return bad("update_every must be at least 1".into());
        }
        if self.grad_clip.is_nan() || self.grad_clip <= 0.0 {
            return bad(format!(
                "grad_clip must be positive, got {}",
                self.grad_clip
            ));
        }
        if self.hidden.contains(&0) {
            return bad(format!(
                "hidden sizes must be positive, got {:?}",
                self.hidden
            ));
        }
        if !(self.policy_reg.is_finite() && self.policy_reg >= 0.0) {
            return bad(format!(
                "policy_reg must be finite and >= 0, got {}",
                self.policy_reg
            ));
        }
        if self.max_episode_len == 0 {
            return bad("max_episode_len must be at least 1".into());
        }
        if !(1..=2).contains(&self.update_threads) {
            return bad(format!(
                "update_threads must be 1 or 2, got {}",
                self.update_threads
            ));
        }
        if self.warmup_len() > self.buffer_capacity {
            return bad(format!(
                "warm-up of batch_size * max_episode_len = {} transitions exceeds buffer_capacity {}; no update would ever run",
                self.warmup_len(),
                self.buffer_capacity
            ));
        }
        if let ActorHead::Tanh { noise_std } = self.actor_head {
            if !(noise_std.is_finite() && noise_std >= 0.0) {
                return bad(format!(
                    "tanh noise_std must be finite and >= 0, got {noise_std}"
                ));
            }
            if self.critic_action == CriticAction::Movement {
                return bad(
                    "the Tanh head has no movement vector; use critic_action Control".into(),
                );
            }
        }
        Ok(())
    }
}

impl maddpg_params::ParamType for CriticAction {
    const KIND: maddpg_params::ParamKind = maddpg_params::ParamKind::String;
    fn choices() -> Option<Vec<&'static str>> {
        Some(vec!["control", "movement"])
    }
}

impl maddpg_params::ParamType for Algorithm {
    const KIND: maddpg_params::ParamKind = maddpg_params::ParamKind::String;
    fn choices() -> Option<Vec<&'static str>> {
        Some(vec!["maddpg", "ddpg", "scripted"])
    }
}
