//! What every game provides, and the registry of games: each game's facts ([`GameSpec`])
//! are declared once, in its module, and found by name ([`GameName::spec`]).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::games::{ranger_poacher_uav, simple};
use crate::physics::{Control, Vec2, World};
use crate::policy::Policy;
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

/// Everything the rest of the workspace knows about one game, declared once, in the
/// game's own module (`games/<game>.rs`), and found through [`GameName::spec`]: the name,
/// the agents, the observation sizes, the training defaults and the constructors.
#[derive(Debug)]
pub struct GameSpec {
    /// The name users type and files carry (`simple`, `ranger_poacher_uav`).
    pub name: &'static str,
    /// The agents' names in id order, as users type them and as the ROS 2 graph's
    /// namespaces (`agent_0`; `poacher`, `ranger`, `uav`).
    pub agent_names: &'static [&'static str],
    /// The same names in the original code's spelling (`agent 0`, with a space): the
    /// world's bodies, the policy file's tensors and the messages carry these.
    pub original_names: &'static [&'static str],
    /// Each agent's observation length (the network input), in id order.
    pub obs_dims: &'static [usize],
    /// What the network input holds, in order (as `GameObservation::encode` writes it),
    /// for files and models that carry a policy out of this project.
    pub obs_layout: &'static str,
    /// Agents, from id 0, of the adversary team (the poacher): the default of the
    /// training parameter `num_adversaries`.
    pub num_adversaries: usize,
    /// Per agent: `Some(k)` if its original reward is always agent `k`'s (the UAV gets
    /// the ranger's), so one curve speaks for both.
    pub same_reward_as: &'static [Option<usize>],
    /// Whether an episode can end before its time limit (a catch, a capture); if not,
    /// every episode times out and reports leave out how episodes ended.
    pub ends_early: bool,
    /// The original's training defaults.
    pub defaults: TrainingDefaults,
    /// A fresh game, not yet reset.
    pub build: fn() -> Box<dyn Game>,
    /// The scripted baseline of an agent.
    pub scripted: fn(AgentId) -> Box<dyn Policy>,
    /// Moves any agent's encoded observation by one of the field's symmetries, under
    /// which the game is the same game (see [`crate::symmetry`]).
    pub mirror_observation: crate::symmetry::MirrorObservation,
}

/// A game's defaults of the training parameters that differ between games.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrainingDefaults {
    /// Episodes to train.
    pub episodes: u64,
    /// Time limit of an episode in steps.
    pub max_episode_len: u32,
    /// Episodes per learning-curve block and checkpoint.
    pub save_rate: usize,
}

impl GameSpec {
    /// Number of agents.
    pub fn n_agents(&self) -> usize {
        self.agent_names.len()
    }

    /// Agent `i`'s column stem in CSV files: its name without underscores (`agent0`;
    /// `poacher`).
    pub fn csv_key(&self, i: usize) -> String {
        self.agent_names[i].replace('_', "")
    }
}

/// A game's structured observation, the type its [`Observation`] variant holds.
pub trait GameObservation {
    /// Length of the encoded vector.
    fn encoded_len(&self) -> usize;
    /// Writes the network input into `out`, exactly the original's observation vector.
    ///
    /// # Panics
    /// If `out.len()` differs from [`GameObservation::encoded_len`].
    fn encode(&self, out: &mut [f64]);
}

/// Defines [`GameName`] (with [`GameName::ALL`] and [`GameName::spec`]) and
/// [`Observation`] from the registry's lines, so that they cannot disagree.
macro_rules! registry {
    ($($(#[$doc:meta])* $game:ident($obs:ty) => $spec:path,)+) => {
        /// The games this crate knows.
        // Deserialized through `FromStr` (below), so a parameter file's unknown game gets
        // the same message as a command-line flag's, instead of serde's "unknown variant".
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum GameName {
            $($(#[$doc])* $game,)+
        }

        impl GameName {
            /// Every known game, in registry order.
            pub const ALL: [GameName; [$(GameName::$game),+].len()] = [$(GameName::$game),+];

            /// This game's facts, as its module declares them.
            pub fn spec(self) -> &'static GameSpec {
                match self {
                    $(GameName::$game => &$spec,)+
                }
            }
        }

        /// What one agent perceives, in its game's structured form;
        /// [`Observation::encode`] is the network input.
        // Boxing the larger variant would allocate on every observation in the step loop.
        #[allow(clippy::large_enum_variant)]
        #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
        pub enum Observation {
            $(
                #[doc = concat!("An agent's observation in [`GameName::", stringify!($game), "`].")]
                $game($obs),
            )+
        }

        impl Observation {
            /// The game this observation is of.
            pub fn game(&self) -> GameName {
                match self {
                    $(Observation::$game(_) => GameName::$game,)+
                }
            }

            /// Length of the encoded vector.
            pub fn len(&self) -> usize {
                match self {
                    $(Observation::$game(o) => o.encoded_len(),)+
                }
            }

            /// Writes the network input into `out`, exactly the original's observation vector.
            ///
            /// # Panics
            /// If `out.len()` differs from [`Observation::len`].
            pub fn encode(&self, out: &mut [f64]) {
                match self {
                    $(Observation::$game(o) => o.encode(out),)+
                }
            }
        }
    };
}

// The registry: one line per game. Adding a game is a module in `games/` (its `Game`, its
// observation type and its `SPEC`) and a line here.
registry! {
    /// One agent walks to one landmark.
    Simple(simple::SimpleObservation) => simple::SPEC,
    /// A poacher, a ranger and a UAV around eight animals.
    RangerPoacherUav(ranger_poacher_uav::RpuObservation) => ranger_poacher_uav::SPEC,
}

impl GameName {
    /// The game a command or node plays when none is named.
    pub const DEFAULT: GameName = GameName::RangerPoacherUav;

    /// The name users type (`simple`, `ranger_poacher_uav`).
    pub fn as_str(self) -> &'static str {
        self.spec().name
    }

    /// A fresh game of this kind, not yet reset.
    pub fn build(self) -> Box<dyn Game> {
        (self.spec().build)()
    }

    /// The number of agents and each one's observation length, without building the game.
    pub fn obs_dims(self) -> &'static [usize] {
        self.spec().obs_dims
    }

    /// What `observer` perceives with the agents at `agents` (position and velocity, world
    /// frame, in id order) and the landmarks (the animals; `simple`'s one landmark) at
    /// `landmarks`: the game's own observation of that state, as another robot stack's
    /// odometry and poses give it. `None` when a count does not match the game.
    pub fn observation_at(
        self,
        agents: &[(Vec2, Vec2)],
        landmarks: &[Vec2],
        observer: AgentId,
    ) -> Option<Observation> {
        let mut game = self.build();
        let world = game.world_mut();
        if agents.len() != world.n_agents
            || landmarks.len() != world.bodies.len() - world.n_agents
            || observer.0 >= world.n_agents
        {
            return None;
        }
        let n = world.n_agents;
        for (body, &(pos, vel)) in world.bodies.iter_mut().zip(agents) {
            body.pos = pos;
            body.vel = vel;
        }
        for (body, &pos) in world.bodies[n..].iter_mut().zip(landmarks) {
            body.pos = pos;
        }
        Some(game.observation(observer))
    }

    /// The agents' names in id order, as users type them and as the ROS 2 graph's
    /// namespaces: `agent_0` in `simple`; `poacher`, `ranger`, `uav`.
    pub fn agent_names(self) -> &'static [&'static str] {
        self.spec().agent_names
    }

    /// The agent `name` names: one of [`GameName::agent_names`], the original code's
    /// spelling (`agent 0`, which policy files and messages still carry), or the id (`0`).
    pub fn agent(self, name: &str) -> Result<AgentId, UnknownAgent> {
        let spec = self.spec();
        (0..spec.n_agents())
            .position(|i| spec.agent_names[i] == name || spec.original_names[i] == name)
            .or_else(|| name.parse::<usize>().ok().filter(|&i| i < spec.n_agents()))
            .map(AgentId)
            .ok_or_else(|| UnknownAgent {
                given: name.to_string(),
                game: self,
            })
    }
}

impl Serialize for GameName {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        // What serde's derive writes for a unit variant, named as the spec names it.
        s.serialize_unit_variant("GameName", *self as u32, self.as_str())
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

impl Observation {
    /// Always false: every observation has values (keeps clippy's `len` rule happy).
    pub fn is_empty(&self) -> bool {
        false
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
    /// The game's figure of merit at the end of an episode, for games that have one
    /// (`simple`: the agent's distance to the landmark).
    fn final_distance(&self) -> Option<f64> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_observation_of_a_given_state_is_the_games_own() {
        let mut env = crate::Env::new(GameName::RangerPoacherUav, 3, 50);
        for _ in 0..7 {
            env.step(&[Control::ZERO; 3]);
        }
        let world = env.game().world();
        let agents: Vec<(Vec2, Vec2)> = world.bodies[..3].iter().map(|b| (b.pos, b.vel)).collect();
        let landmarks: Vec<Vec2> = world.landmarks().iter().map(|b| b.pos).collect();
        for i in 0..3 {
            let given = GameName::RangerPoacherUav
                .observation_at(&agents, &landmarks, crate::AgentId(i))
                .unwrap();
            assert_eq!(
                given.to_vec(),
                env.game().observation(crate::AgentId(i)).to_vec()
            );
        }
        assert!(
            GameName::Simple
                .observation_at(&agents, &landmarks, crate::AgentId(0))
                .is_none()
        );
    }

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
    }

    #[test]
    fn every_spec_agrees_with_its_game() {
        for g in GameName::ALL {
            let spec = g.spec();
            let n = spec.n_agents();
            assert_eq!(spec.name, g.as_str());
            assert_eq!(spec.original_names.len(), n, "{g}");
            assert_eq!(spec.obs_dims.len(), n, "{g}");
            assert_eq!(spec.same_reward_as.len(), n, "{g}");
            assert!(spec.num_adversaries <= n, "{g}");
            assert!(
                spec.same_reward_as
                    .iter()
                    .enumerate()
                    .all(|(i, k)| k.is_none_or(|k| k < i)),
                "{g}: an agent shares an earlier agent's reward"
            );
            let d = spec.defaults;
            assert!(
                d.episodes > 0 && d.max_episode_len > 0 && d.save_rate > 0,
                "{g}"
            );
            // The names are the world's own bodies', spaces made underscores for ROS.
            let mut game = g.build();
            assert_eq!(game.name(), g);
            assert_eq!(game.n_agents(), n, "{g}");
            let bodies: Vec<&str> = game.world().bodies[..n]
                .iter()
                .map(|b| b.name.as_str())
                .collect();
            assert_eq!(bodies, spec.original_names, "{g}");
            for (name, original) in spec.agent_names.iter().zip(spec.original_names) {
                assert_eq!(*name, original.replace(' ', "_"), "{g}");
            }
            // CSV columns stay distinct.
            let keys: std::collections::BTreeSet<String> =
                (0..n).map(|i| spec.csv_key(i)).collect();
            assert_eq!(keys.len(), n, "{g}");
            // The observation sizes are what the game observes.
            let mut draws = (1..).map(|k| f64::from(k) * 0.618 % 1.0);
            game.reset(&mut || draws.next().unwrap_or(0.5));
            for (i, &dim) in spec.obs_dims.iter().enumerate() {
                let obs = game.observation(AgentId(i));
                assert_eq!(obs.game(), g);
                assert_eq!(obs.len(), dim, "{g} agent {i}");
            }
        }
        assert_eq!(GameName::Simple.spec().csv_key(0), "agent0");
        assert_eq!(GameName::RangerPoacherUav.spec().csv_key(2), "uav");
    }

    #[test]
    fn agents_said_to_share_a_reward_get_it_and_only_games_that_end_early_do() {
        use crate::policy::BuiltinPolicy;
        for g in GameName::ALL {
            let spec = g.spec();
            let n = spec.n_agents();
            let mut env = crate::Env::new(g, 3, spec.defaults.max_episode_len);
            let mut policies: Vec<_> = (0..n)
                .map(|i| BuiltinPolicy::Scripted.build(g, AgentId(i), 0))
                .collect();
            let mut early = 0;
            for _ in 0..3000 {
                let u: Vec<Control> = (0..n)
                    .map(|i| policies[i].act(&env.game().observation(AgentId(i))))
                    .collect();
                let r = env.step(&u);
                for (i, k) in spec.same_reward_as.iter().enumerate() {
                    if let Some(k) = *k {
                        assert_eq!(r.rewards[i], r.rewards[k], "{g}: agent {i} and {k}");
                    }
                }
                early += usize::from(r.done);
                if r.episode_over {
                    env.reset();
                }
            }
            assert_eq!(
                early > 0,
                spec.ends_early,
                "{g}: {early} episodes ended early"
            );
        }
    }

    #[test]
    fn games_serialize_as_their_derive_did() {
        // Unit variants, so every format (JSON, YAML, pickle) writes what it wrote before.
        assert_eq!(
            serde_json::to_string(&GameName::Simple).unwrap(),
            "\"simple\""
        );
        assert_eq!(
            serde_json::to_string(&GameName::RangerPoacherUav).unwrap(),
            "\"ranger_poacher_uav\""
        );
        assert_eq!(
            GameName::ALL,
            [GameName::Simple, GameName::RangerPoacherUav]
        );
    }
}
