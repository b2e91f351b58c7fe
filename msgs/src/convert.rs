//! Between the messages and the world crate: structured observations both ways (the policy
//! rebuilds the network input with [`Observation::encode`], the one encoder), episode
//! outcomes, and size checks for transitions and weights.

use maddpg_world::games::ranger_poacher_uav::{
    CAPTURE_STEPS, N_AGENTS, N_ANIMALS, RpuObservation, SeenAgent,
};
use maddpg_world::games::simple::SimpleObservation;
use maddpg_world::{AgentId, Ending, EpisodeOutcome, GameName, Observation, UnknownGame, Vec2};

use crate::builtin_interfaces::Time;
use crate::geometry_msgs::{Point, Vector3};
use crate::msg::{AgentObservation, Episode, OtherAgent, PolicyWeights, Transition};
use crate::std_msgs::Header;

/// The frame of every position and velocity of this package's messages.
pub const WORLD_FRAME: &str = "world";

/// Where an observation sits: the stamp and counters an [`AgentObservation`] carries
/// besides what the agent perceives.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepMeta {
    /// Simulation time of the step (goes into `header.stamp`).
    pub stamp: Time,
    /// Episode index in the simulator's stream.
    pub episode: u64,
    /// Steps taken in the episode.
    pub step: u32,
    /// Which simulator.
    pub stream_id: String,
}

/// An [`AgentObservation`] that does not describe a valid observation of its game.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ObservationError {
    /// `scenario` names no known game.
    #[error("observation scenario: {0}")]
    UnknownGame(#[from] UnknownGame),
    /// `agent_id` is not an agent of the game.
    #[error("observation agent_id {agent_id} is not an agent of {game}, which has {n_agents}")]
    AgentId {
        /// The game.
        game: GameName,
        /// What the message says.
        agent_id: u8,
        /// How many agents the game has.
        n_agents: usize,
    },
    /// A list has the wrong number of entries.
    #[error("observation {field} has {got} entries; {game} needs {want}")]
    Count {
        /// The game.
        game: GameName,
        /// Which list.
        field: &'static str,
        /// Entries in the message.
        got: usize,
        /// Entries the game needs.
        want: usize,
    },
    /// An entry of `others` names the observer, an unknown agent or one listed twice.
    #[error(
        "observation others[{index}] has id {id}; {game} observer {observer} needs ids {expected:?}, once each"
    )]
    OtherId {
        /// The game.
        game: GameName,
        /// The observer.
        observer: u8,
        /// Position in `others`.
        index: usize,
        /// The id found there.
        id: u8,
        /// The ids `others` must hold.
        expected: Vec<u8>,
    },
    /// A value the observation uses is NaN or infinite.
    #[error("observation {field} is {value}; positions and velocities must be finite")]
    NonFinite {
        /// Which value, e.g. `others[1].position.x`.
        field: String,
        /// The value.
        value: f64,
    },
    /// A capture counter above the capture count.
    #[error(
        "observation capture_steps[{index}] is {value}; counters run from 0 to {CAPTURE_STEPS}"
    )]
    CaptureSteps {
        /// Which animal.
        index: usize,
        /// The counter.
        value: u32,
    },
}

fn finite_xy(field: &str, x: f64, y: f64) -> Result<Vec2, ObservationError> {
    for (axis, value) in [("x", x), ("y", y)] {
        if !value.is_finite() {
            return Err(ObservationError::NonFinite {
                field: format!("{field}.{axis}"),
                value,
            });
        }
    }
    Ok(Vec2::new(x, y))
}

fn count(
    game: GameName,
    field: &'static str,
    got: usize,
    want: usize,
) -> Result<(), ObservationError> {
    if got == want {
        Ok(())
    } else {
        Err(ObservationError::Count {
            game,
            field,
            got,
            want,
        })
    }
}

fn point(v: Vec2) -> Point {
    Point::planar(v.x, v.y)
}

fn vector(v: Vec2) -> Vector3 {
    Vector3::planar(v.x, v.y)
}

impl AgentObservation {
    /// The message of `obs` at `meta` (frame `world`, z = 0, names from `GameSpec::original_names`).
    pub fn from_observation(obs: &Observation, meta: &StepMeta) -> Self {
        // Each game's observation maps onto the message's fields as AgentObservation.msg
        // documents it, here and in `to_observation`.
        let game = obs.game();
        let (agent, pos, vel) = match obs {
            Observation::Simple(o) => (0, o.pos, o.vel),
            Observation::RangerPoacherUav(o) => (o.observer.0, o.pos, o.vel),
        };
        // Messages carry the original's names (`agent 0`), as the world names its bodies.
        let names = game.spec().original_names;
        let mut msg = AgentObservation {
            header: Header {
                stamp: meta.stamp,
                frame_id: WORLD_FRAME.to_string(),
            },
            scenario: game.as_str().to_string(),
            agent_id: agent as u8,
            agent_name: names[agent].to_string(),
            position: point(pos),
            velocity: vector(vel),
            others: Vec::new(),
            animals: Vec::new(),
            capture_steps: Vec::new(),
            episode: meta.episode,
            step: meta.step,
            stream_id: meta.stream_id.clone(),
        };
        match obs {
            Observation::Simple(o) => msg.animals.push(point(o.landmark)),
            Observation::RangerPoacherUav(o) => {
                let ids = RpuObservation::other_ids(o.observer);
                msg.others = ids
                    .iter()
                    .zip(&o.others)
                    .map(|(id, seen)| OtherAgent {
                        id: id.0 as u8,
                        name: names[id.0].to_string(),
                        visible: seen.is_some(),
                        position: seen.map(|s| point(s.pos)).unwrap_or_default(),
                        velocity: seen.map(|s| vector(s.vel)).unwrap_or_default(),
                    })
                    .collect();
                msg.animals = o.animals.iter().copied().map(point).collect();
                msg.capture_steps = o.capture_steps.to_vec();
            }
        }
        msg
    }

    /// The world crate's observation this message describes (z and names are not read;
    /// the positions of unseen agents are not read).
    pub fn to_observation(&self) -> Result<Observation, ObservationError> {
        let game: GameName = self.scenario.parse()?;
        let n_agents = game.obs_dims().len();
        if self.agent_id as usize >= n_agents {
            return Err(ObservationError::AgentId {
                game,
                agent_id: self.agent_id,
                n_agents,
            });
        }
        let pos = finite_xy("position", self.position.x, self.position.y)?;
        let vel = finite_xy("velocity", self.velocity.x, self.velocity.y)?;
        match game {
            GameName::Simple => {
                count(game, "others", self.others.len(), 0)?;
                count(game, "animals", self.animals.len(), 1)?;
                count(game, "capture_steps", self.capture_steps.len(), 0)?;
                let l = &self.animals[0];
                let landmark = finite_xy("animals[0]", l.x, l.y)?;
                Ok(Observation::Simple(SimpleObservation {
                    vel,
                    pos,
                    landmark,
                }))
            }
            GameName::RangerPoacherUav => {
                count(game, "others", self.others.len(), N_AGENTS - 1)?;
                count(game, "animals", self.animals.len(), N_ANIMALS)?;
                count(game, "capture_steps", self.capture_steps.len(), N_ANIMALS)?;
                let observer = AgentId(self.agent_id as usize);
                let ids = RpuObservation::other_ids(observer);
                let mut others: [Option<Option<SeenAgent>>; N_AGENTS - 1] = [None; N_AGENTS - 1];
                for (index, o) in self.others.iter().enumerate() {
                    let slot = ids
                        .iter()
                        .position(|id| id.0 == o.id as usize)
                        .filter(|&k| others[k].is_none())
                        .ok_or_else(|| ObservationError::OtherId {
                            game,
                            observer: self.agent_id,
                            index,
                            id: o.id,
                            expected: ids.iter().map(|id| id.0 as u8).collect(),
                        })?;
                    others[slot] = Some(if o.visible {
                        Some(SeenAgent {
                            id: ids[slot],
                            pos: finite_xy(
                                &format!("others[{index}].position"),
                                o.position.x,
                                o.position.y,
                            )?,
                            vel: finite_xy(
                                &format!("others[{index}].velocity"),
                                o.velocity.x,
                                o.velocity.y,
                            )?,
                        })
                    } else {
                        None
                    });
                }
                let mut animals = [Vec2::zeros(); N_ANIMALS];
                for (k, (a, p)) in animals.iter_mut().zip(&self.animals).enumerate() {
                    *a = finite_xy(&format!("animals[{k}]"), p.x, p.y)?;
                }
                let mut capture_steps = [0; N_ANIMALS];
                for (index, (c, &value)) in capture_steps
                    .iter_mut()
                    .zip(&self.capture_steps)
                    .enumerate()
                {
                    if value > CAPTURE_STEPS {
                        return Err(ObservationError::CaptureSteps { index, value });
                    }
                    *c = value;
                }
                Ok(Observation::RangerPoacherUav(RpuObservation {
                    observer,
                    pos,
                    vel,
                    // Both slots are filled: two entries, each matched to a distinct slot.
                    others: others.map(Option::flatten),
                    animals,
                    capture_steps,
                }))
            }
        }
    }

    /// The network input: [`AgentObservation::to_observation`] then [`Observation::to_vec`].
    pub fn encode(&self) -> Result<Vec<f64>, ObservationError> {
        Ok(self.to_observation()?.to_vec())
    }
}

impl TryFrom<&AgentObservation> for Observation {
    type Error = ObservationError;
    fn try_from(msg: &AgentObservation) -> Result<Self, ObservationError> {
        msg.to_observation()
    }
}

impl Episode {
    /// The message of `outcome`, produced by simulator `stream_id`.
    pub fn from_outcome(stream_id: &str, outcome: &EpisodeOutcome) -> Self {
        let (kind, animal) = match outcome.ending {
            Ending::TimeOut { .. } => (Episode::TIMEOUT, -1),
            Ending::PoacherCaught { .. } => (Episode::POACHER_CAUGHT, -1),
            Ending::AnimalCaptured { animal, .. } => (Episode::ANIMAL_CAPTURED, animal as i32),
        };
        Episode {
            stream_id: stream_id.to_string(),
            episode: outcome.episode,
            outcome: kind,
            animal,
            steps: outcome.ending.steps(),
            returns: outcome.returns.clone(),
            final_distance: outcome.final_distance.unwrap_or(f64::NAN),
        }
    }

    /// How the episode ended; `None` for an unknown `outcome` or a capture without an animal.
    pub fn ending(&self) -> Option<Ending> {
        let step = self.steps;
        match self.outcome {
            Episode::TIMEOUT => Some(Ending::TimeOut { steps: step }),
            Episode::POACHER_CAUGHT => Some(Ending::PoacherCaught { step }),
            Episode::ANIMAL_CAPTURED => usize::try_from(self.animal)
                .ok()
                .map(|animal| Ending::AnimalCaptured { animal, step }),
            _ => None,
        }
    }
}

/// A [`Transition`] that does not fit the game it is meant for.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TransitionError {
    /// `obs_dims` differs from the game's observation sizes.
    #[error("transition obs_dims is {got:?}; the game's observations are {want:?}")]
    ObsDims {
        /// What the message says.
        got: Vec<u32>,
        /// The game's sizes.
        want: Vec<usize>,
    },
    /// A vector has the wrong length.
    #[error("transition {field} has {got} values; {want} expected")]
    Length {
        /// Which vector.
        field: &'static str,
        /// Its length.
        got: usize,
        /// The length the game needs.
        want: usize,
    },
    /// A value is NaN or infinite.
    #[error("transition {field}[{index}] is {value}; every value must be finite")]
    NonFinite {
        /// Which vector.
        field: &'static str,
        /// Where in it.
        index: usize,
        /// The value.
        value: f32,
    },
    /// A finite value no game produces: it would swamp every gradient it enters.
    #[error("transition {field}[{index}] is {value}; values of this field lie within ±{limit}")]
    OutOfRange {
        /// Which vector.
        field: &'static str,
        /// Where in it.
        index: usize,
        /// The value.
        value: f32,
        /// The largest magnitude the field allows.
        limit: f32,
    },
}

/// Control values per agent in a [`Transition`].
pub const CONTROL_DIM: usize = maddpg_world::Control::DIM;

/// The largest magnitude a transition's observation or reward may have. The games stay
/// far inside it (positions of a few world units, rewards of a few units per step); a
/// forged 1e30 would dominate the replay buffer's every batch and wreck the critics.
pub const TRANSITION_VALUE_LIMIT: f32 = 1e6;

/// The largest magnitude of a control component: a full push along one axis, plus
/// rounding slack.
pub const CONTROL_LIMIT: f32 = 1.0 + 1e-5;

impl Transition {
    /// Checks the sizes against the game's observation sizes `obs_dims`, that every value
    /// is finite, that controls lie in [-1, 1] and observations and rewards within
    /// [`TRANSITION_VALUE_LIMIT`].
    pub fn validate(&self, obs_dims: &[usize]) -> Result<(), TransitionError> {
        if self.obs_dims.len() != obs_dims.len()
            || self
                .obs_dims
                .iter()
                .zip(obs_dims)
                .any(|(&a, &b)| a as usize != b)
        {
            return Err(TransitionError::ObsDims {
                got: self.obs_dims.clone(),
                want: obs_dims.to_vec(),
            });
        }
        let n = obs_dims.len();
        let total: usize = obs_dims.iter().sum();
        let v = TRANSITION_VALUE_LIMIT;
        let vectors: [(&'static str, &[f32], usize, f32); 5] = [
            ("obs", &self.obs, total, v),
            ("next_obs", &self.next_obs, total, v),
            ("actions", &self.actions, CONTROL_DIM * n, CONTROL_LIMIT),
            ("rewards", &self.rewards, n, v),
            ("original_rewards", &self.original_rewards, n, v),
        ];
        for (field, values, want, limit) in vectors {
            if values.len() != want {
                return Err(TransitionError::Length {
                    field,
                    got: values.len(),
                    want,
                });
            }
            if let Some(index) = values.iter().position(|v| !v.is_finite()) {
                return Err(TransitionError::NonFinite {
                    field,
                    index,
                    value: values[index],
                });
            }
            if let Some(index) = values.iter().position(|v| v.abs() > limit) {
                return Err(TransitionError::OutOfRange {
                    field,
                    index,
                    value: values[index],
                    limit,
                });
            }
        }
        Ok(())
    }

    /// Agent `agent`'s slice of a concatenated per-agent vector laid out by `obs_dims`
    /// (`obs` or `next_obs`); `None` if out of range.
    pub fn agent_slice<'a>(&self, values: &'a [f32], agent: usize) -> Option<&'a [f32]> {
        let start: usize = self
            .obs_dims
            .get(..agent)?
            .iter()
            .map(|&d| d as usize)
            .sum();
        let len = *self.obs_dims.get(agent)? as usize;
        values.get(start..start + len)
    }
}

/// A [`PolicyWeights`] whose parameters do not fit its layer sizes.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WeightsError {
    /// Fewer than two layer sizes, or a zero.
    #[error("policy weights layer_sizes {0:?}: need [input, hidden.., output], all positive")]
    LayerSizes(Vec<u32>),
    /// The parameter count differs from what the layer sizes need.
    #[error("policy weights with layer_sizes {sizes:?} need {want} params, the message has {got}")]
    ParamCount {
        /// The layer sizes.
        sizes: Vec<u32>,
        /// Parameters in the message.
        got: usize,
        /// Parameters the sizes need.
        want: usize,
    },
    /// A parameter is NaN or infinite.
    #[error("policy weights params[{index}] is {value}; every parameter must be finite")]
    NonFinite {
        /// Where.
        index: usize,
        /// The value.
        value: f32,
    },
    /// `actor_head` is neither `gumbel` nor `tanh`.
    #[error("policy weights actor_head '{0}': known heads are gumbel, tanh")]
    Head(String),
}

impl PolicyWeights {
    /// Parameters of a dense network of `layer_sizes`: per layer `fan_in * fan_out + fan_out`
    /// (`usize::MAX` when that overflows, so no message can match it).
    pub fn param_count(layer_sizes: &[u32]) -> usize {
        layer_sizes.windows(2).fold(0usize, |n, w| {
            let (fan_in, fan_out) = (w[0] as usize, w[1] as usize);
            n.saturating_add(fan_in.saturating_mul(fan_out).saturating_add(fan_out))
        })
    }

    /// Checks the layer sizes, the parameter count, finiteness and the head name.
    pub fn validate(&self) -> Result<(), WeightsError> {
        if self.layer_sizes.len() < 2 || self.layer_sizes.contains(&0) {
            return Err(WeightsError::LayerSizes(self.layer_sizes.clone()));
        }
        let want = Self::param_count(&self.layer_sizes);
        if self.params.len() != want {
            return Err(WeightsError::ParamCount {
                sizes: self.layer_sizes.clone(),
                got: self.params.len(),
                want,
            });
        }
        if let Some(index) = self.params.iter().position(|v| !v.is_finite()) {
            return Err(WeightsError::NonFinite {
                index,
                value: self.params[index],
            });
        }
        if !matches!(self.actor_head.as_str(), "gumbel" | "tanh") {
            return Err(WeightsError::Head(self.actor_head.clone()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use maddpg_world::games::ranger_poacher_uav as rpu;
    use maddpg_world::{Control, Env};

    /// A copy of `ok` with `edit` made to it.
    fn edited<T: Clone>(ok: &T, edit: impl FnOnce(&mut T)) -> T {
        let mut t = ok.clone();
        edit(&mut t);
        t
    }

    fn meta(step: u32) -> StepMeta {
        StepMeta {
            stamp: Time::from_nanos(step as i64 * 100_000_000),
            episode: 3,
            step,
            stream_id: "sim0".to_string(),
        }
    }

    #[test]
    fn names_are_the_world_bodies_names() {
        for game in GameName::ALL {
            let g = game.build();
            let bodies: Vec<&str> = g.world().bodies[..g.n_agents()]
                .iter()
                .map(|b| b.name.as_str())
                .collect();
            assert_eq!(game.spec().original_names, bodies.as_slice(), "{game}");
        }
    }

    /// Runs a few episodes of `game` with a fixed steering pattern and checks every agent's
    /// observation at every step survives the message and encodes identically.
    fn round_trip(game: GameName) -> (usize, usize) {
        let mut env = Env::new(game, 7, 50);
        let n = env.n_agents();
        let (mut seen, mut unseen) = (0, 0);
        for t in 0..300u32 {
            for a in 0..n {
                let obs = env.game().observation(AgentId(a));
                let msg = AgentObservation::from_observation(&obs, &meta(env.step_in_episode()));
                assert_eq!(msg.scenario, game.as_str());
                assert_eq!(msg.header.frame_id, "world");
                let back = msg.to_observation().unwrap();
                assert_eq!(back, obs);
                let mut direct = vec![0.0; obs.len()];
                env.observe(AgentId(a), &mut direct);
                assert_eq!(msg.encode().unwrap(), direct);
                seen += msg.others.iter().filter(|o| o.visible).count();
                unseen += msg.others.iter().filter(|o| !o.visible).count();
            }
            let phase = t as f64 * 0.37;
            let controls: Vec<Control> = (0..n)
                .map(|a| {
                    Control(Vec2::new(
                        (phase + a as f64).cos(),
                        (phase * 1.3 - a as f64).sin(),
                    ))
                })
                .collect();
            if env.step(&controls).episode_over {
                env.reset();
            }
        }
        (seen, unseen)
    }

    #[test]
    fn simple_observations_round_trip_through_the_message() {
        round_trip(GameName::Simple);
        let env = Env::new(GameName::Simple, 1, 25);
        let msg = AgentObservation::from_observation(&env.game().observation(AgentId(0)), &meta(0));
        assert_eq!(msg.animals.len(), 1);
        assert_eq!(msg.agent_name, "agent 0");
        assert!(msg.others.is_empty() && msg.capture_steps.is_empty());
    }

    #[test]
    fn ranger_poacher_uav_observations_round_trip_through_the_message() {
        let (seen, unseen) = round_trip(GameName::RangerPoacherUav);
        assert!(
            seen > 0 && unseen > 0,
            "seen {seen}, unseen {unseen}: both cases must occur"
        );
    }

    fn rpu_msg() -> AgentObservation {
        let env = Env::new(GameName::RangerPoacherUav, 2, 50);
        AgentObservation::from_observation(&env.game().observation(rpu::RANGER), &meta(0))
    }

    #[test]
    fn others_are_accepted_in_any_order_and_unseen_values_are_ignored() {
        let mut msg = rpu_msg();
        // Hide the poacher from the ranger, with garbage where it would be.
        let k = msg.others.iter().position(|o| o.id == 0).unwrap();
        msg.others[k].visible = false;
        msg.others[k].position.x = f64::NAN;
        msg.others[k].velocity.y = f64::INFINITY;
        let Observation::RangerPoacherUav(mut want) = rpu_msg().to_observation().unwrap() else {
            panic!("not a ranger_poacher_uav observation");
        };
        want.others[k] = None;
        let mut swapped = msg.clone();
        swapped.others.reverse();
        swapped.position.z = 5.0;
        let want = Observation::RangerPoacherUav(want);
        assert_eq!(msg.to_observation().unwrap(), want);
        assert_eq!(swapped.to_observation().unwrap(), want);
        assert_eq!(swapped.encode().unwrap()[4..11], [0.0; 7]);
    }

    #[test]
    fn malformed_observations_are_errors() {
        let ok = rpu_msg();
        let check = |f: &dyn Fn(&mut AgentObservation), want: &str| {
            let e = edited(&ok, f).to_observation().unwrap_err().to_string();
            assert!(e.contains(want), "expected '{want}' in: {e}");
        };
        check(&|m| m.scenario = "tag".into(), "unknown game 'tag'");
        check(&|m| m.agent_id = 3, "agent_id 3");
        check(
            &|m| {
                m.others.pop();
            },
            "others has 1 entries",
        );
        check(&|m| m.animals.truncate(7), "animals has 7 entries");
        check(&|m| m.capture_steps.push(0), "capture_steps has 9");
        check(&|m| m.others[0].id = 1, "others[0] has id 1");
        check(&|m| m.others[1].id = m.others[0].id, "others[1] has id 0");
        check(&|m| m.others[0].id = 9, "others[0] has id 9");
        check(&|m| m.position.y = f64::INFINITY, "position.y is inf");
        check(&|m| m.animals[4].x = f64::NAN, "animals[4].x is NaN");
        check(&|m| m.capture_steps[2] = 21, "capture_steps[2] is 21");
        check(
            &|m| {
                m.others[1].visible = true;
                m.others[1].velocity.x = f64::NAN;
            },
            "others[1].velocity.x is NaN",
        );
        let simple = AgentObservation::from_observation(
            &Env::new(GameName::Simple, 0, 25)
                .game()
                .observation(AgentId(0)),
            &meta(0),
        );
        let mut m = simple.clone();
        m.animals.push(Point::default());
        assert!(
            m.to_observation()
                .unwrap_err()
                .to_string()
                .contains("animals has 2")
        );
        let mut m = simple;
        m.agent_id = 1;
        assert!(matches!(
            m.to_observation(),
            Err(ObservationError::AgentId { .. })
        ));
    }

    #[test]
    fn episode_outcomes_round_trip() {
        let endings = [
            Ending::TimeOut { steps: 50 },
            Ending::PoacherCaught { step: 12 },
            Ending::AnimalCaptured {
                animal: 5,
                step: 33,
            },
        ];
        for ending in endings {
            let outcome = EpisodeOutcome {
                episode: 9,
                ending,
                returns: vec![1.0, -2.0, 0.5],
                final_distance: None,
            };
            let e = Episode::from_outcome("s", &outcome);
            assert!(e.final_distance.is_nan());
            assert_eq!(e.steps, ending.steps());
            assert_eq!(e.ending(), Some(ending));
            assert_eq!(
                e.animal,
                if e.outcome == Episode::ANIMAL_CAPTURED {
                    5
                } else {
                    -1
                }
            );
        }
        let simple = EpisodeOutcome {
            episode: 0,
            ending: Ending::TimeOut { steps: 25 },
            returns: vec![-3.0],
            final_distance: Some(0.25),
        };
        assert_eq!(Episode::from_outcome("s", &simple).final_distance, 0.25);
        let bad = Episode {
            outcome: 7,
            ..Episode::default()
        };
        assert_eq!(bad.ending(), None);
    }

    #[test]
    fn transitions_are_checked_against_the_game() {
        let dims = [34usize, 34, 34];
        let ok = Transition {
            obs_dims: vec![34; 3],
            obs: (0..102).map(|i| i as f32).collect(),
            next_obs: vec![0.0; 102],
            actions: vec![0.5; 6],
            rewards: vec![0.0; 3],
            original_rewards: vec![0.0; 3],
            ..Transition::default()
        };
        ok.validate(&dims).unwrap();
        assert_eq!(ok.agent_slice(&ok.obs, 1).unwrap()[0], 34.0);
        assert_eq!(ok.agent_slice(&ok.obs, 2).unwrap().len(), 34);
        assert!(ok.agent_slice(&ok.obs, 3).is_none());
        assert!(matches!(
            ok.validate(&[4]),
            Err(TransitionError::ObsDims { .. })
        ));
        let refused = |edit: &dyn Fn(&mut Transition), want: &str| {
            let e = edited(&ok, edit).validate(&dims).unwrap_err().to_string();
            assert!(e.contains(want), "expected '{want}' in: {e}");
        };
        refused(
            &|t| {
                t.actions.pop();
            },
            "actions has 5 values; 6",
        );
        refused(&|t| t.rewards[2] = f32::NAN, "rewards[2] is NaN");
        refused(&|t| t.actions[3] = 1.5, "actions[3] is 1.5");
        assert!(matches!(
            edited(&ok, |t| t.next_obs[40] = -3e7).validate(&dims),
            Err(TransitionError::OutOfRange {
                field: "next_obs",
                index: 40,
                ..
            })
        ));
        let mut t = ok;
        t.actions = vec![1.0, -1.0, 1.0, -1.0, 0.0, 1.0];
        t.rewards[0] = -5.0;
        t.validate(&dims).unwrap();
    }

    #[test]
    fn weights_are_checked_against_their_sizes() {
        let sizes = vec![34, 64, 64, 5];
        assert_eq!(
            PolicyWeights::param_count(&sizes),
            34 * 64 + 64 + 64 * 64 + 64 + 64 * 5 + 5
        );
        let ok = PolicyWeights {
            layer_sizes: sizes.clone(),
            actor_head: "gumbel".into(),
            params: vec![0.1; PolicyWeights::param_count(&sizes)],
            ..PolicyWeights::default()
        };
        ok.validate().unwrap();
        let refused = |edit: &dyn Fn(&mut PolicyWeights)| edited(&ok, edit).validate().unwrap_err();
        assert!(matches!(
            refused(&|w| {
                w.params.pop();
            }),
            WeightsError::ParamCount { .. }
        ));
        assert!(matches!(
            refused(&|w| w.params[7] = f32::INFINITY),
            WeightsError::NonFinite { index: 7, .. }
        ));
        assert!(matches!(
            refused(&|w| w.actor_head = "softmax".into()),
            WeightsError::Head(_)
        ));
        let mut w = ok;
        w.layer_sizes = vec![34];
        assert!(matches!(w.validate(), Err(WeightsError::LayerSizes(_))));
        // Sizes whose parameter count overflows match no message.
        w.layer_sizes = vec![u32::MAX; 5];
        assert_eq!(PolicyWeights::param_count(&w.layer_sizes), usize::MAX);
        assert!(matches!(w.validate(), Err(WeightsError::ParamCount { .. })));
    }

    #[test]
    fn time_splits_nanoseconds() {
        let t = Time::from_nanos(-1_700_000_000);
        assert_eq!((t.sec, t.nanosec), (-2, 300_000_000));
        assert_eq!(t.as_nanos(), -1_700_000_000);
        assert_eq!(Time::from_nanos(2_500_000_000).as_secs_f64(), 2.5);
    }
}
