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
// Deserialized through `FromStr` (below), so a parameter file's unknown game gets the
// same message as a command-line flag's, instead of serde's "unknown variant".
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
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

    /// The agents' names in id order, as users type them and as the ROS 2 graph's
    /// namespaces: `agent_0` in `simple`; `poacher`, `ranger`, `uav`.
    pub fn agent_names(self) -> &'static [&'static str] {
        match self {
            GameName::Simple => &["agent_0"],
            GameName::RangerPoacherUav => &["poacher", "ranger", "uav"],
        }
    }

    /// The agent `name` names: one of [`GameName::agent_names`], the original code's
    /// spelling with a space (`agent 0`, which policy files and messages still carry), or
    /// the id (`0`).
    pub fn agent(self, name: &str) -> Result<AgentId, UnknownAgent> {
        let names = self.agent_names();
        names
            .iter()
            .position(|n| *n == name || n.replace('_', " ") == name)
            .or_else(|| name.parse::<usize>().ok().filter(|&i| i < names.len()))
            .map(AgentId)
            .ok_or_else(|| UnknownAgent {
                given: name.to_string(),
                game: self,
            })
    }
}

/// An agent name that is none of its game's agents.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown agent '{given}' in {game}; agents: {} (or the id, 0 to {})",
    game.agent_names().join(", "),
    game.agent_names().len() - 1
)]
pub struct UnknownAgent {
    /// What was asked for.
    pub given: String,
    /// The game it was asked of.
    pub game: GameName,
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

impl<'de> Deserialize<'de> for GameName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Name;
        impl serde::de::Visitor<'_> for Name {
            type Value = GameName;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "a game name ({})", known_games())
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<GameName, E> {
                s.parse().map_err(E::custom)
            }
        }
        d.deserialize_str(Name)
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

    #[test]
    fn a_parameter_file_gets_the_same_unknown_game_message_as_a_flag() {
        for g in GameName::ALL {
            let json = serde_json::to_value(g).unwrap();
            assert_eq!(json, g.as_str());
            assert_eq!(serde_json::from_value::<GameName>(json).unwrap(), g);
        }
        let err = serde_json::from_value::<GameName>(serde_json::json!("tag"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            "unknown game 'tag'; known games: simple, ranger_poacher_uav"
        );
        let err = serde_json::from_value::<GameName>(serde_json::json!(3))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("a game name (simple, ranger_poacher_uav)"),
            "{err}"
        );
    }

    #[test]
    fn agents_answer_to_their_name_the_original_spelling_and_their_id() {
        assert_eq!(GameName::Simple.agent("agent_0"), Ok(AgentId(0)));
        assert_eq!(GameName::Simple.agent("agent 0"), Ok(AgentId(0)));
        assert_eq!(GameName::Simple.agent("0"), Ok(AgentId(0)));
        assert_eq!(GameName::RangerPoacherUav.agent("uav"), Ok(AgentId(2)));
        assert_eq!(GameName::RangerPoacherUav.agent("1"), Ok(AgentId(1)));
        let err = GameName::Simple.agent("agent_1").unwrap_err().to_string();
        assert_eq!(
            err,
            "unknown agent 'agent_1' in simple; agents: agent_0 (or the id, 0 to 0)"
        );
        let err = GameName::RangerPoacherUav
            .agent("3")
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            "unknown agent '3' in ranger_poacher_uav; agents: poacher, ranger, uav (or the id, 0 to 2)"
        );
        // The names are the world's own bodies', spaces made underscores for ROS.
        for g in GameName::ALL {
            let game = g.build();
            let bodies: Vec<String> = game.world().bodies[..game.n_agents()]
                .iter()
                .map(|b| b.name.replace(' ', "_"))
                .collect();
            assert_eq!(bodies, g.agent_names(), "{g}");
        }
    }
}
