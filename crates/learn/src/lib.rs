//! MADDPG learners: the maths of openai/maddpg (commit 3ceefa0) on the batched parts of
//! `maddpg-nn`, the in-process training loop, parameters, run folders, checkpoints and
//! policy files.

pub mod curve;
pub mod files;
pub mod maddpg;
pub mod onnx;
#[cfg(feature = "figures")]
pub mod plot;
pub mod policy_file;
pub mod run;
pub mod select;
pub mod settings;
pub mod train;
pub mod untrusted;

// The network types the learner's API takes and returns.
/// A column-major view of observations, one per column, as [`Policy::act_batch`] takes them.
pub use maddpg_nn::linalg::MatRef;
pub use maddpg_nn::{
    Adam, AdamConfig, Field, LearnError, Mlp, MlpWorkspace, ReplayBuffer, SampleBatch, TensorMut,
    TensorRef, TransitionLayout, clip_by_norm, soft_update,
};

pub use maddpg::{
    Action, ActorHead, AgentStats, Algorithm, Config, CriticAction, Maddpg, NetKind, Policy,
    UpdateStats,
};
