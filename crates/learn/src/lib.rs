//! MADDPG learners: the maths of openai/maddpg (commit 3ceefa0), batched on f32.
//!
//! Batch matrices hold one sample per column (features x batch, column-major),
//! so every sample is contiguous and a replay row copies straight into a column.

pub mod curve;
pub mod eval;
pub mod files;
pub mod gumbel;
pub mod linalg;
pub mod maddpg;
pub mod mlp;
pub mod optim;
pub mod plot;
pub mod policy_file;
pub mod replay;
pub mod reproduce;
pub mod rng;
pub mod run;
pub mod settings;
pub mod speed;
pub mod study;
pub mod tanh_head;
pub mod train;
pub mod untrusted;

pub use maddpg::{
    Action, ActorHead, AgentStats, Algorithm, Config, CriticAction, Maddpg, NetKind, Policy,
    UpdateStats,
};
pub use mlp::{Mlp, MlpWorkspace, TensorMut, TensorRef};
pub use optim::{Adam, AdamConfig, clip_by_norm, soft_update};
pub use replay::{Field, ReplayBuffer, SampleBatch, TransitionLayout};

/// Everything that can go wrong with input from outside the crate.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum LearnError {
    /// A configuration value is out of range or inconsistent.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A slice, matrix or tensor does not have the size it must have.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// A value passed in (agent index, observation, reward, ...) is not usable.
    #[error("invalid input: {0}")]
    Input(String),
    /// A checkpoint does not describe a consistent learner.
    #[error("invalid checkpoint: {0}")]
    Checkpoint(String),
}
