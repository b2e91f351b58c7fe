//! What every game provides, and choosing a game by name.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::games::{ranger_poacher_uav, simple};
use crate::physics::{Control, World};
use crate::render::Scene;
use crate::shaping::{ShapingTerms, ShapingWeights};

/// An agent's index in its game, in the original's agent order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct AgentId(pub usize);

impl fmt::Display for AgentId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// The games this crate knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GameName {
    /// One agent walks to one landmark.
    Simple,
    /// A poacher, a ranger and a UAV around eight animals.
    RangerPoacherUav,
}

impl GameName {
    /// Every known game.
    pub const ALL: [GameName; 2] = [GameName::Simple, GameName::RangerPoacherUav];

    /// The name users type (`simple`, `ranger_poacher_uav`).
    pub fn as_str(self) -> &'static str {
        match self {
            GameName::Simple => "simple",
            GameName::RangerPoacherUav => "ranger_poacher_uav",
        }
    }

    /// A fresh game of this kind, not yet reset.
    pub fn build(self) -> Box<dyn Game> {
        match self {
            GameName::Simple => Box::new(simple::Simple::new()),
            GameName::RangerPoacherUav => Box::new(ranger_poacher_uav::RangerPoacherUav::new()),
        }
    }

    /// The number of agents and each one's observation length, without building the game.
    pub fn obs_dims(self) -> &'static [usize] {
        match self {
            GameName::Simple => &[simple::OBS_DIM],
            GameName::RangerPoacherUav => &[ranger_poacher_uav::OBS_DIM; 3],
        }
    }
}

impl fmt::Display for GameName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A game name that is not one of [`GameName::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown game '{given}'; known games: {}", known_games())]
pub struct UnknownGame {
    /// What was asked for.
    pub given: String,
}

fn known_games() -> String {
    GameName::ALL.map(GameName::as_str).join(", ")
}

impl FromStr for GameName {
    type Err = UnknownGame;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        GameName::ALL
            .into_iter()
            .find(|g| g.as_str() == s)
            .ok_or_else(|| UnknownGame {
                given: s.to_string(),
            })
    }
}

/// What ended the episode in this step, if anything did.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum StepEvent {
    /// The ranger came within catching distance of the poacher.
    PoacherCaught,
    /// The poacher stayed on this animal long enough to capture it.
    AnimalCaptured(usize),
}

/// The result of one step of a game.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StepReport {
    /// The game's own terminal condition (time limits are not the game's business).
    pub done: bool,
    /// The event that made it done, if any.
    pub event: Option<StepEvent>,
}

/// What one agent perceives, in structured form; [`Observation::encode`] is the network input.
// Boxing the larger variant would allocate on every observation in the step loop.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Observation {
    /// `simple`: own velocity and where the landmark is.
    Simple(simple::SimpleObservation),
    /// `ranger_poacher_uav`: own state, the others where seen, the animals.
    RangerPoacherUav(ranger_poacher_uav::RpuObservation),
}

impl Observation {
    /// Length of the encoded vector.
    pub fn len(&self) -> usize {
        match self {
            Observation::Simple(_) => simple::OBS_DIM,
            Observation::RangerPoacherUav(_) => ranger_poacher_uav::OBS_DIM,
        }
    }

    /// Always false: every observation has values (keeps clippy's `len` rule happy).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Writes the network input into `out`, exactly the original's observation vector.
    ///
    /// # Panics
    /// If `out.len()` differs from [`Observation::len`].
    pub fn encode(&self, out: &mut [f64]) {
        match self {
            Observation::Simple(o) => o.encode(out),
            Observation::RangerPoacherUav(o) => o.encode(out),
        }
    }

    /// The encoded vector as a new `Vec` (for callers outside the hot loop).
    pub fn to_vec(&self) -> Vec<f64> {
        let mut v = vec![0.0; self.len()];
        self.encode(&mut v);
        v
    }
}

/// A scenario: reset, step, observation, reward and done, over a [`World`].
pub trait Game: Send {
    /// Which game this is.
    fn name(&self) -> GameName;
    /// The physical state.
    fn world(&self) -> &World;
    /// The physical state, for callers that set it (tests replaying recorded states).
    fn world_mut(&mut self) -> &mut World;
    /// Number of agents.
    fn n_agents(&self) -> usize {
        self.world().n_agents
    }
    /// Observation length of each agent.
    fn obs_dims(&self) -> &'static [usize] {
        self.name().obs_dims()
    }
    /// Starts an episode; `uniform` yields draws in [0, 1) consumed in the original's order.
    fn reset(&mut self, uniform: &mut dyn FnMut() -> f64);
    /// Moves the world one step and writes each agent's reward.
    fn step(&mut self, controls: &[Control], rewards: &mut [f64]) -> StepReport;
    /// What `agent` perceives now.
    fn observation(&self, agent: AgentId) -> Observation;
    /// Writes `agent`'s network input (the one way observations are made).
    fn observe(&self, agent: AgentId, out: &mut [f64]) {
        self.observation(agent).encode(out);
    }
    /// A picture description of the current state.
    fn scene(&self) -> Scene;
    /// The shaped-reward terms of the current state, for games that define a shaped reward.
    fn shaping_terms(&self, _weights: &ShapingWeights) -> Option<ShapingTerms> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_lists_known() {
        for g in GameName::ALL {
            assert_eq!(g.as_str().parse::<GameName>().unwrap(), g);
        }
        let err = "tag".parse::<GameName>().unwrap_err().to_string();
        assert!(err.contains("'tag'"), "{err}");
        assert!(err.contains("simple, ranger_poacher_uav"), "{err}");
    }
}
