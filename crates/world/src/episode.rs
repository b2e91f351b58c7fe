//! Seeded episodes: reset, step with a time limit, returns and how each episode ended.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::game::{AgentId, Game, GameName, StepEvent};
use crate::physics::Control;
use crate::shaping::{ShapingTerms, ShapingWeights};

/// Shaping asked of a game that has no shaped reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "the game '{0}' has no shaped reward; use reward 'original' (shaping exists for ranger_poacher_uav)"
)]
pub struct NoShaping(pub GameName);

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Ending {
    /// The ranger caught the poacher at this step (1-based: the step count of the episode).
    PoacherCaught {
        /// Step of the catch.
        step: u32,
    },
    /// The poacher captured `animal` at this step.
    AnimalCaptured {
        /// Index of the animal.
        animal: usize,
        /// Step of the capture.
        step: u32,
    },
    /// The time limit ran out after this many steps.
    TimeOut {
        /// Episode length.
        steps: u32,
    },
}

impl Ending {
    /// A short label for tables: `caught`, `captured`, `timeout`.
    pub fn label(&self) -> &'static str {
        match self {
            Ending::PoacherCaught { .. } => "caught",
            Ending::AnimalCaptured { .. } => "captured",
            Ending::TimeOut { .. } => "timeout",
        }
    }

    /// Number of steps the episode lasted.
    pub fn steps(&self) -> u32 {
        match *self {
            Ending::PoacherCaught { step } | Ending::AnimalCaptured { step, .. } => step,
            Ending::TimeOut { steps } => steps,
        }
    }
}

/// How an episode ended, as a person reads it: `poacher caught at step 12`.
impl std::fmt::Display for Ending {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Ending::PoacherCaught { step } => write!(f, "poacher caught at step {step}"),
            Ending::AnimalCaptured { animal, step } => {
                write!(f, "animal {animal} captured at step {step}")
            }
            Ending::TimeOut { steps } => write!(f, "time-out after {steps} steps"),
        }
    }
}

/// How many episodes ended each way, for progress lines.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EndingCounts {
    /// Ended by a catch.
    pub caught: u64,
    /// Ended by a capture.
    pub captured: u64,
    /// Ended by the time limit.
    pub timed_out: u64,
}

impl EndingCounts {
    /// Counts one more episode that ended so.
    pub fn count(&mut self, ending: &Ending) {
        match ending {
            Ending::PoacherCaught { .. } => self.caught += 1,
            Ending::AnimalCaptured { .. } => self.captured += 1,
            Ending::TimeOut { .. } => self.timed_out += 1,
        }
    }
}

/// A finished episode: its index, how it ended and what each agent earned.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeOutcome {
    /// 0-based index of the episode in this environment's stream.
    pub episode: u64,
    /// How it ended.
    pub ending: Ending,
    /// Sum of each agent's rewards over the episode.
    pub returns: Vec<f64>,
    /// `simple` only: the agent's final distance to the landmark.
    pub final_distance: Option<f64>,
}

/// What one call of [`Env::step`] produced.
#[derive(Clone, Debug, PartialEq)]
pub struct StepResult<'a> {
    /// Each agent's reward for this step: the game's original reward, what reports use.
    pub rewards: &'a [f64],
    /// The reward to train on: the shaped reward when shaping is on, else `rewards`.
    pub train_rewards: &'a [f64],
    /// The game reached a terminal state (what the replay buffer stores as `done`).
    pub done: bool,
    /// The episode is over: `done` or the time limit (the caller resets).
    pub episode_over: bool,
    /// Set when the episode is over.
    pub outcome: Option<EpisodeOutcome>,
}

/// A game with a seeded random stream, a time limit and per-episode bookkeeping.
pub struct Env {
    game: Box<dyn Game>,
    seed: u64,
    max_episode_len: u32,
    step_in_episode: u32,
    episode: u64,
    rewards: Vec<f64>,
    returns: Vec<f64>,
    shaping: Option<Shaping>,
}

/// Shaping switched on: the weights, the discount of its potentials, and the running terms.
struct Shaping {
    weights: ShapingWeights,
    gamma: f64,
    before: ShapingTerms,
    rewards: Vec<f64>,
}

impl Env {
    /// A `game` whose episode `k` starts from ChaCha8 stream `k` of `seed`: the same on every
    /// machine, and any episode can be started directly (resumed runs, parallel simulators).
    pub fn new(game: GameName, seed: u64, max_episode_len: u32) -> Self {
        Self::starting_at(game, seed, max_episode_len, 0)
    }

    /// Like [`Env::new`], with `episode` as the first episode.
    pub fn starting_at(game: GameName, seed: u64, max_episode_len: u32, episode: u64) -> Self {
        let game = game.build();
        let n = game.n_agents();
        let mut env = Self {
            game,
            seed,
            max_episode_len: max_episode_len.max(1),
            step_in_episode: 0,
            episode,
            rewards: vec![0.0; n],
            returns: vec![0.0; n],
            shaping: None,
        };
        env.reset_episode();
        env
    }

    /// Also computes the shaped reward (see [`crate::shaping`]) with potentials discounted by
    /// `gamma` (the learner's). An error names the game if it has no shaped reward.
    pub fn with_shaping(mut self, weights: ShapingWeights, gamma: f64) -> Result<Self, NoShaping> {
        let before = self
            .game
            .shaping_terms(&weights)
            .ok_or(NoShaping(self.game.name()))?;
        self.shaping = Some(Shaping {
            weights,
            gamma,
            before,
            rewards: vec![0.0; self.rewards.len()],
        });
        Ok(self)
    }

    /// The game, for observations and pictures.
    pub fn game(&self) -> &dyn Game {
        self.game.as_ref()
    }

    /// Number of agents.
    pub fn n_agents(&self) -> usize {
        self.rewards.len()
    }

    /// Steps taken in the current episode.
    pub fn step_in_episode(&self) -> u32 {
        self.step_in_episode
    }

    /// Index of the current episode.
    pub fn episode(&self) -> u64 {
        self.episode
    }

    /// The time limit.
    pub fn max_episode_len(&self) -> u32 {
        self.max_episode_len
    }

    /// Writes `agent`'s network input.
    pub fn observe(&self, agent: AgentId, out: &mut [f64]) {
        self.game.observe(agent, out);
    }

    fn reset_episode(&mut self) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(self.episode);
        self.game.reset(&mut || rng.random::<f64>());
        self.step_in_episode = 0;
        self.returns.fill(0.0);
        if let Some(s) = &mut self.shaping
            && let Some(t) = self.game.shaping_terms(&s.weights)
        {
            s.before = t;
        }
    }

    /// Starts the next episode (after one ended, or abandoning the current one).
    pub fn reset(&mut self) {
        self.episode += 1;
        self.reset_episode();
    }

    /// One step. When the episode ends its outcome is reported; observations still show the
    /// final state (the replay buffer's next observation) until the caller calls [`Env::reset`].
    pub fn step(&mut self, controls: &[Control]) -> StepResult<'_> {
        let report = self.game.step(controls, &mut self.rewards);
        self.step_in_episode += 1;
        for (ret, r) in self.returns.iter_mut().zip(&self.rewards) {
            *ret += r;
        }
        if let Some(s) = &mut self.shaping
            && let Some(after) = self.game.shaping_terms(&s.weights)
        {
            s.weights.shape(
                &self.rewards,
                &s.before,
                &after,
                report.done,
                s.gamma,
                &mut s.rewards,
            );
            s.before = after;
        }
        let timed_out = self.step_in_episode >= self.max_episode_len;
        let outcome = (report.done || timed_out).then(|| self.finish(report.event));
        StepResult {
            rewards: &self.rewards,
            train_rewards: match &self.shaping {
                Some(s) => &s.rewards,
                None => &self.rewards,
            },
            done: report.done,
            episode_over: outcome.is_some(),
            outcome,
        }
    }

    fn finish(&mut self, event: Option<StepEvent>) -> EpisodeOutcome {
        let step = self.step_in_episode;
        let ending = match event {
            Some(StepEvent::PoacherCaught) => Ending::PoacherCaught { step },
            Some(StepEvent::AnimalCaptured(animal)) => Ending::AnimalCaptured { animal, step },
            None => Ending::TimeOut { steps: step },
        };
        EpisodeOutcome {
            episode: self.episode,
            ending,
            returns: self.returns.clone(),
            final_distance: self.game.final_distance(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn positions(env: &Env) -> Vec<f64> {
        env.game()
            .world()
            .bodies
            .iter()
            .flat_map(|b| [b.pos.x, b.pos.y])
            .collect()
    }

    #[test]
    fn same_seed_same_episodes_other_seed_other_episodes() {
        for game in GameName::ALL {
            let mut a = Env::new(game, 7, 5);
            let mut b = Env::new(game, 7, 5);
            let c = Env::new(game, 8, 5);
            assert_eq!(positions(&a), positions(&b));
            assert_ne!(positions(&a), positions(&c));
            let n = a.n_agents();
            for _ in 0..12 {
                if a.step(&vec![Control::ZERO; n]).episode_over {
                    a.reset();
                }
                if b.step(&vec![Control::ZERO; n]).episode_over {
                    b.reset();
                }
                assert_eq!(positions(&a), positions(&b));
            }
        }
    }

    /// Agent and landmark positions of `simple` after reset with seed 0 (ChaCha8, rand 0.9).
    const PINNED: [f64; 4] = [
        0.41815083085312366,
        -0.0681565554207797,
        0.3982864853494634,
        -0.8796576687316564,
    ];

    #[test]
    fn reset_is_pinned_across_machines() {
        // ChaCha8 and rand's f64 conversion are portable; this pins the stream so a
        // dependency upgrade that changed it would be noticed.
        let env = Env::new(GameName::Simple, 0, 25);
        let p = positions(&env);
        assert_eq!(p, PINNED);
    }

    #[test]
    fn shaping_changes_only_the_training_reward() {
        let weights = ShapingWeights::default();
        assert!(
            Env::new(GameName::Simple, 0, 5)
                .with_shaping(weights, 0.95)
                .is_err()
        );
        let mut plain = Env::new(GameName::RangerPoacherUav, 2, 50);
        let mut shaped = Env::new(GameName::RangerPoacherUav, 2, 50)
            .with_shaping(weights, 0.95)
            .unwrap();
        let u = [Control(crate::Vec2::new(0.3, -0.2)); 3];
        let mut differs = false;
        for _ in 0..30 {
            let a = plain.step(&u);
            let (ra, oa) = (a.rewards.to_vec(), a.outcome.clone());
            let b = shaped.step(&u);
            assert_eq!(ra, b.rewards);
            assert_eq!(oa, b.outcome);
            differs |= b.train_rewards != b.rewards;
            if oa.is_some() {
                plain.reset();
                shaped.reset();
            }
        }
        assert!(differs);
    }

    #[test]
    fn any_episode_can_be_started_directly() {
        let mut a = Env::new(GameName::RangerPoacherUav, 9, 2);
        for _ in 0..3 {
            a.reset();
        }
        let b = Env::starting_at(GameName::RangerPoacherUav, 9, 2, 3);
        assert_eq!(a.episode(), 3);
        assert_eq!(positions(&a), positions(&b));
    }

    #[test]
    fn time_limit_ends_episode_without_done() {
        let mut env = Env::new(GameName::Simple, 1, 3);
        for t in 1..=3 {
            let r = env.step(&[Control::ZERO]);
            assert!(!r.done);
            assert_eq!(r.episode_over, t == 3);
            if t == 3 {
                let o = r.outcome.unwrap();
                assert_eq!(o.ending, Ending::TimeOut { steps: 3 });
                assert!(o.final_distance.unwrap() > 0.0);
                assert!(o.returns[0] < 0.0);
            }
        }
        assert_eq!(env.step_in_episode(), 3);
        env.reset();
        assert_eq!(env.episode(), 1);
        assert_eq!(env.step_in_episode(), 0);
    }
}
