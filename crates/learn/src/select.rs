//! Choosing which of a run's policies to keep by validation: every `select_every`
//! episodes each learning team plays `select_episodes` deterministic episodes of seed
//! `select_seed` against the other team's script, on the original reward, and the run's
//! policy file keeps each team's actors from the evaluation it scored best in.
//!
//! Why: a learned policy's quality drifts from block to block (the same training gives a
//! poacher that captures in 0.30 to 0.37 of the episodes depending on where it stops,
//! docs/learned-policies.md), so the last actors are one draw of that spread. The
//! validation seed is not the evaluation's (`maddpg eval` plays seed 12345), so the
//! policy kept is judged on episodes it was not chosen on.

use std::ops::Range;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use maddpg_world::play::play_episode;
use maddpg_world::policy::{BuiltinPolicy, Policy as WorldPolicy};
use maddpg_world::{AgentId, Control, Env, Observation, Vec2};

use crate::LearnError;
use crate::maddpg::{Maddpg, Policy};
use crate::policy_file::head_name;
use crate::settings::TrainParams;

/// A learned actor playing as a world policy: the observation is encoded by the world's
/// one encoder, then the actor picks the control (sampled when exploring, else its mode).
pub struct LearnedPolicy {
    policy: Policy,
    explore: bool,
    rng: ChaCha8Rng,
    obs64: Vec<f64>,
    obs32: Vec<f32>,
}

impl LearnedPolicy {
    /// Wraps `policy`; `seed` feeds its exploration noise.
    pub fn new(policy: Policy, explore: bool, seed: u64) -> Self {
        let d = policy.obs_dim();
        Self {
            policy,
            explore,
            rng: ChaCha8Rng::seed_from_u64(seed),
            obs64: vec![0.0; d],
            obs32: vec![0.0; d],
        }
    }
}

impl WorldPolicy for LearnedPolicy {
    fn act(&mut self, obs: &Observation) -> Control {
        if obs.len() != self.obs64.len() {
            return Control::ZERO;
        }
        obs.encode(&mut self.obs64);
        for (d, s) in self.obs32.iter_mut().zip(&self.obs64) {
            *d = *s as f32;
        }
        match self.policy.act(&self.obs32, self.explore, &mut self.rng) {
            Ok(a) => {
                let u = a.control();
                Control(Vec2::new(f64::from(u[0]), f64::from(u[1])))
            }
            Err(_) => Control::ZERO,
        }
    }
}

/// One team of a game, by the agents it holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Team {
    /// Agents `0..num_adversaries` (the poacher).
    Adversaries,
    /// The other agents (the ranger and the UAV; `simple`'s one agent).
    Good,
}

impl Team {
    /// The agents of this team.
    pub fn agents(self, settings: &TrainParams) -> Range<usize> {
        let n = settings.scenario.obs_dims().len();
        let k = settings.num_adversaries.min(n);
        match self {
            Team::Adversaries => 0..k,
            Team::Good => k..n,
        }
    }

    /// The name a report gives the team.
    pub fn as_str(self) -> &'static str {
        match self {
            Team::Adversaries => "adversaries",
            Team::Good => "good",
        }
    }
}

/// One validation of one team.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// Episodes finished when it was measured.
    pub episode: u64,
    /// The team.
    pub team: Team,
    /// The team's mean original return per agent and episode against the other team's script.
    pub score: f64,
    /// Whether it is the team's best so far, so its actors are the ones kept.
    pub kept: bool,
}

/// How validations are measured: scores measured otherwise do not compare.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Measure {
    /// `select_seed`.
    pub seed: u64,
    /// `select_episodes`.
    pub episodes: usize,
    /// The episodes' time limit.
    pub max_episode_len: u32,
}

impl Measure {
    /// The measure a run's parameters ask for.
    pub fn of(settings: &TrainParams) -> Self {
        Self {
            seed: settings.select_seed,
            episodes: settings.select_episodes,
            max_episode_len: settings.max_episode_len,
        }
    }
}

/// What a run with `select_every` keeps: every validation so far and the actors kept.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Selection {
    /// How the validations were measured.
    pub measure: Measure,
    /// Every validation, in the order measured.
    pub history: Vec<Validation>,
    /// One actor per agent: for a learning team, its actors at its best validation.
    pub actors: Vec<Policy>,
}

impl Selection {
    /// Nothing validated yet: the learner's actors as they start.
    pub fn new(settings: &TrainParams, learner: &Maddpg) -> Result<Self, LearnError> {
        Ok(Self {
            measure: Measure::of(settings),
            history: Vec::new(),
            actors: actors_of(learner)?,
        })
    }

    /// Checks a selection read from a checkpoint against the run's learner: one actor
    /// per agent, each of the shape and head of the learner's own.
    pub fn check(&self, learner: &Maddpg) -> Result<(), LearnError> {
        let own = actors_of(learner)?;
        let shape = |p: &Policy| (p.network().sizes().to_vec(), head_name(p.head()));
        let have: Vec<_> = self.actors.iter().map(shape).collect();
        let want: Vec<_> = own.iter().map(shape).collect();
        if have != want {
            return Err(LearnError::Checkpoint(format!(
                "the selection's kept actors have layers and heads {have:?}, the learner's {want:?}; the checkpoint is damaged, resume from another"
            )));
        }
        Ok(())
    }

    /// The best score a team has had, if validated.
    pub fn best(&self, team: Team) -> Option<&Validation> {
        self.history
            .iter()
            .filter(|v| v.team == team)
            .max_by(|a, b| a.score.total_cmp(&b.score))
    }

    /// Validates every learning team of `learner` after `episode` episodes; keeps a team's
    /// actors when it beats the team's best (a tie keeps the earlier). Returns the
    /// validations measured.
    pub fn validate(
        &mut self,
        settings: &TrainParams,
        learner: &Maddpg,
        episode: u64,
    ) -> Result<Vec<Validation>, LearnError> {
        let mut out = Vec::new();
        for team in [Team::Adversaries, Team::Good] {
            let agents = team.agents(settings);
            let mut learns = !agents.is_empty();
            for i in agents.clone() {
                learns &= learner.algorithm(i)?.learns();
            }
            if !learns {
                continue;
            }
            let score = validation_score(settings, learner, team)?;
            let kept = self.best(team).is_none_or(|b| score > b.score);
            if kept {
                for i in agents {
                    self.actors[i] = learner.policy(i)?.clone();
                }
            }
            let v = Validation {
                episode,
                team,
                score,
                kept,
            };
            self.history.push(v.clone());
            out.push(v);
        }
        Ok(out)
    }
}

/// Every agent's actor of `learner`, in id order.
pub fn actors_of(learner: &Maddpg) -> Result<Vec<Policy>, LearnError> {
    (0..learner.obs_dims().len())
        .map(|i| learner.policy(i).cloned())
        .collect()
}

/// `team`'s mean original return per agent and episode over `select_episodes`
/// deterministic episodes of seed `select_seed`, its agents playing `learner`'s actors
/// and the others the game's script. Policies are seeded as `maddpg eval` seeds them, so
/// `maddpg eval --seed SELECT_SEED --episodes SELECT_EPISODES` of the kept actors gives
/// the same returns.
pub fn validation_score(
    settings: &TrainParams,
    learner: &Maddpg,
    team: Team,
) -> Result<f64, LearnError> {
    let game = settings.scenario;
    let seed = settings.select_seed;
    let agents = team.agents(settings);
    let mut policies = (0..game.obs_dims().len())
        .map(|i| {
            let policy_seed = maddpg_world::play::policy_seed(seed, AgentId(i));
            Ok(if agents.contains(&i) {
                Box::new(LearnedPolicy::new(
                    learner.policy(i)?.clone(),
                    false,
                    policy_seed,
                )) as Box<dyn WorldPolicy>
            } else {
                BuiltinPolicy::Scripted.build(game, AgentId(i), policy_seed)
            })
        })
        .collect::<Result<Vec<_>, LearnError>>()?;
    let mut env = Env::new(game, seed, settings.max_episode_len);
    let mut total = 0.0;
    for _ in 0..settings.select_episodes {
        let o = play_episode(&mut env, &mut policies, |_, _| {});
        total += agents.clone().map(|i| o.returns[i]).sum::<f64>() / agents.len() as f64;
    }
    Ok(total / settings.select_episodes.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maddpg::Algorithm;
    use maddpg_world::GameName;

    fn poacher_run() -> TrainParams {
        TrainParams {
            good_policy: Algorithm::Scripted,
            select_every: 10,
            select_episodes: 20,
            select_seed: 3,
            save_rate: 10,
            hidden: vec![8, 8],
            ..TrainParams::for_game(GameName::RangerPoacherUav)
        }
    }

    fn learner(p: &TrainParams, seed: u64) -> Maddpg {
        Maddpg::new(
            p.scenario.obs_dims(),
            &p.algorithms(),
            p.learner_config(),
            seed,
        )
        .unwrap()
    }

    #[test]
    fn only_the_learning_team_is_validated_and_its_best_actors_are_kept() {
        let p = poacher_run();
        let (a, b) = (learner(&p, 1), learner(&p, 2));
        let (sa, sb) = (
            validation_score(&p, &a, Team::Adversaries).unwrap(),
            validation_score(&p, &b, Team::Adversaries).unwrap(),
        );
        // Two different random poachers score differently on the same episodes.
        assert_ne!(sa, sb);
        let (worse, better) = if sa < sb { (&a, &b) } else { (&b, &a) };
        let mut s = Selection::new(&p, worse).unwrap();
        let first = s.validate(&p, worse, 10).unwrap();
        assert_eq!(first.len(), 1, "the scripted team is not validated");
        assert!(first[0].kept && first[0].team == Team::Adversaries);
        let second = s.validate(&p, better, 20).unwrap();
        assert!(second[0].kept && second[0].score > first[0].score);
        let third = s.validate(&p, worse, 30).unwrap();
        assert!(!third[0].kept);
        assert_eq!(s.best(Team::Adversaries).unwrap().episode, 20);
        // The kept poacher is the better learner's, the team's actors the first one's.
        let obs = vec![0.25f32; p.scenario.obs_dims()[0]];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let kept = s.actors[0].act(&obs, false, &mut rng).unwrap().control();
        let want = better
            .policy(0)
            .unwrap()
            .clone()
            .act(&obs, false, &mut rng)
            .unwrap()
            .control();
        assert_eq!(kept, want);
        assert_eq!(s.history.len(), 3);
    }

    #[test]
    fn the_score_is_the_teams_mean_return_on_the_validation_seed_alone() {
        let p = poacher_run();
        let l = learner(&p, 1);
        let s = validation_score(&p, &l, Team::Adversaries).unwrap();
        assert_eq!(s, validation_score(&p, &l, Team::Adversaries).unwrap());
        let other_seed = TrainParams {
            select_seed: 4,
            ..p.clone()
        };
        assert_ne!(
            s,
            validation_score(&other_seed, &l, Team::Adversaries).unwrap()
        );
        // Returns on the original reward are bounded by the game's: +1.25 a capture, -1 a catch.
        assert!((-1.0..=1.25).contains(&s), "{s}");
    }

    #[test]
    fn kept_actors_of_another_shape_or_head_are_refused() {
        let p = poacher_run();
        let l = learner(&p, 1);
        let mut s = Selection::new(&p, &l).unwrap();
        s.check(&l).unwrap();
        let damaged = |s: &Selection| s.check(&l).unwrap_err().to_string().contains("damaged");
        let mut fewer = s.clone();
        fewer.actors.pop();
        assert!(damaged(&fewer));
        let wider = TrainParams {
            hidden: vec![16, 8],
            ..p.clone()
        };
        s.actors[1] = learner(&wider, 1).policy(1).unwrap().clone();
        assert!(damaged(&s));
        let tanh = TrainParams {
            actor_head: crate::settings::HeadChoice::Tanh,
            ..p.clone()
        };
        s.actors[1] = learner(&tanh, 1).policy(1).unwrap().clone();
        assert!(damaged(&s));
    }
}
