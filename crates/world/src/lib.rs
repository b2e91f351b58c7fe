//! The particle world of the Multi-Agent Particle Environment and its games, `simple` and
//! `ranger_poacher_uav`, matching the original Python code step for step.
//!
//! Pure: no ROS, no learning. [`physics`] moves discs; [`game`] defines what a game is and
//! holds the registry of games, each declared once by its module; [`games`] holds the
//! scenarios; [`episode`] runs seeded episodes and reports their outcomes; [`policy`] holds
//! scripted and random baselines; [`render`] draws frames and GIFs without a display;
//! [`symmetry`] holds the field's symmetries, under which both games are unchanged.

pub mod episode;
pub mod game;
pub mod games;
mod param_types;
pub mod physics;
pub mod play;
pub mod policy;
pub mod render;
pub mod shaping;
pub mod symmetry;

pub use episode::{Ending, EndingCounts, Env, EpisodeOutcome, NoShaping, StepResult};
pub use game::{
    AgentId, Game, GameName, GameObservation, GameSpec, Observation, StepEvent, StepReport,
    TrainingDefaults, UnknownAgent, UnknownGame,
};
pub use physics::{Body, Control, PhysicsParams, Vec2, World, wrap_angle};
