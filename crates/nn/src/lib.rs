//! The neural-network parts of the MADDPG learners, batched on f32: matrix kernels, the
//! MLP, Adam, the Gumbel-softmax and tanh heads, seeded noise and the replay buffer.
//!
//! Batch matrices hold one sample per column (features x batch, column-major),
//! so every sample is contiguous and a replay row copies straight into a column.

pub mod gradcheck;
pub mod gumbel;
pub mod linalg;
pub mod mlp;
pub mod optim;
pub mod replay;
pub mod rng;
pub mod tanh_head;

pub use mlp::{Mlp, MlpWorkspace, TensorMut, TensorRef};
pub use optim::{Adam, AdamConfig, clip_by_norm, soft_update};
pub use replay::{Field, ReplayBuffer, SampleBatch, TransitionLayout};

/// Everything that can go wrong with input from outside the learning crates.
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
