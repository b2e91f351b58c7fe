//! Evaluation episodes of `ranger_poacher_uav` with the agents' behaviour measured at every
//! step, so the report can say what the policies do from numbers rather than impressions.

use maddpg_world::games::ranger_poacher_uav::{
    CAPTURE_DISTANCE, CAPTURE_STEPS, POACHER, RANGER, UAV, poacher_to_nearest_animal,
};
use maddpg_world::play::play_episode;
use maddpg_world::{AgentId, Env, EpisodeOutcome, Game, GameName, Observation};

use crate::eval::{Estimate, EvalError, EvalReport, PolicySource, build_policy};

/// One behaviour measure; each is a per-episode value (a mean over the episode's steps unless
/// it says "at the start"), averaged over episodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Metric {
    /// Poacher to its nearest animal, at the start of the episode.
    PoacherAnimalStart,
    /// Poacher to its nearest animal, mean over steps.
    PoacherAnimal,
    /// Fraction of steps the poacher is within capture distance of an animal.
    PoacherOnAnimal,
    /// The poacher's best capture progress in the episode: longest hold on one animal / 20.
    CaptureProgress,
    /// Ranger to poacher, at the start of the episode.
    RangerPoacherStart,
    /// Ranger to poacher, mean over steps.
    RangerPoacher,
    /// UAV to poacher, mean over steps.
    UavPoacher,
    /// Fraction of steps the ranger/UAV team sees the poacher.
    TeamSees,
    /// Fraction of steps the poacher is outside [-1, 1]^2.
    PoacherOutside,
    /// Fraction of steps the ranger is outside [-1, 1]^2.
    RangerOutside,
    /// Fraction of steps the UAV is outside [-1, 1]^2.
    UavOutside,
    /// Poacher's mean speed.
    PoacherSpeed,
    /// Ranger's mean speed.
    RangerSpeed,
    /// UAV's mean speed.
    UavSpeed,
}

/// Number of [`Metric`]s.
pub const N_METRICS: usize = 14;

impl Metric {
    /// Every metric, in column order.
    pub const ALL: [Metric; N_METRICS] = [
        Metric::PoacherAnimalStart,
        Metric::PoacherAnimal,
        Metric::PoacherOnAnimal,
        Metric::CaptureProgress,
        Metric::RangerPoacherStart,
        Metric::RangerPoacher,
        Metric::UavPoacher,
        Metric::TeamSees,
        Metric::PoacherOutside,
        Metric::RangerOutside,
        Metric::UavOutside,
        Metric::PoacherSpeed,
        Metric::RangerSpeed,
        Metric::UavSpeed,
    ];

    /// Position in [`Metric::ALL`].
    pub fn index(self) -> usize {
        Metric::ALL.iter().position(|m| *m == self).unwrap_or(0)
    }

    /// A fraction of steps (in [0, 1]) rather than a distance or speed.
    pub fn is_fraction(self) -> bool {
        matches!(
            self,
            Metric::PoacherOnAnimal
                | Metric::CaptureProgress
                | Metric::TeamSees
                | Metric::PoacherOutside
                | Metric::RangerOutside
                | Metric::UavOutside
        )
    }

    /// CSV column name.
    pub fn key(self) -> &'static str {
        match self {
            Metric::PoacherAnimalStart => "poacher_animal_dist_start",
            Metric::PoacherAnimal => "poacher_animal_dist",
            Metric::PoacherOnAnimal => "poacher_on_animal",
            Metric::CaptureProgress => "poacher_capture_progress",
            Metric::RangerPoacherStart => "ranger_poacher_dist_start",
            Metric::RangerPoacher => "ranger_poacher_dist",
            Metric::UavPoacher => "uav_poacher_dist",
            Metric::TeamSees => "team_sees_poacher",
            Metric::PoacherOutside => "poacher_outside",
            Metric::RangerOutside => "ranger_outside",
            Metric::UavOutside => "uav_outside",
            Metric::PoacherSpeed => "poacher_speed",
            Metric::RangerSpeed => "ranger_speed",
            Metric::UavSpeed => "uav_speed",
        }
    }

    /// What it measures, for tables.
    pub fn describe(self) -> &'static str {
        match self {
            Metric::PoacherAnimalStart => "poacher to nearest animal at the start",
            Metric::PoacherAnimal => "poacher to nearest animal (mean over steps)",
            Metric::PoacherOnAnimal => "fraction of steps the poacher is on an animal (< 0.135)",
            Metric::CaptureProgress => {
                "poacher's best capture progress in an episode (longest hold on one animal / 20)"
            }
            Metric::RangerPoacherStart => "ranger to poacher at the start",
            Metric::RangerPoacher => "ranger to poacher (mean over steps)",
            Metric::UavPoacher => "UAV to poacher (mean over steps)",
            Metric::TeamSees => "fraction of steps the team sees the poacher",
            Metric::PoacherOutside => "fraction of steps the poacher is outside [-1, 1]^2",
            Metric::RangerOutside => "fraction of steps the ranger is outside [-1, 1]^2",
            Metric::UavOutside => "fraction of steps the UAV is outside [-1, 1]^2",
            Metric::PoacherSpeed => "poacher's mean speed",
            Metric::RangerSpeed => "ranger's mean speed",
            Metric::UavSpeed => "UAV's mean speed",
        }
    }
}

/// One evaluation episode: how it ended and its behaviour measures.
#[derive(Clone, Debug)]
pub struct EpisodeRecord {
    /// Ending and returns (original reward).
    pub outcome: EpisodeOutcome,
    /// Per-episode values, indexed like [`Metric::ALL`].
    pub values: [f64; N_METRICS],
}

/// Running sums of one episode.
#[derive(Default)]
struct Accumulator {
    start: [f64; 2],
    progress: f64,
    sums: [f64; N_METRICS],
    steps: u32,
}

impl Accumulator {
    fn observe(&mut self, game: &dyn Game, t: u32) {
        let world = game.world();
        let pos = |a: AgentId| world.bodies[a.0].pos;
        let poacher = pos(POACHER);
        let nearest = poacher_to_nearest_animal(world);
        let ranger_dist = (pos(RANGER) - poacher).norm();
        if t == 0 {
            self.start = [nearest, ranger_dist];
            return;
        }
        let seen = matches!(
            game.observation(RANGER),
            Observation::RangerPoacherUav(o) if o.poacher().is_some()
        );
        // The capture counters are public knowledge: every observation carries them.
        if let Observation::RangerPoacherUav(o) = game.observation(POACHER) {
            let held = o.capture_steps.iter().copied().max().unwrap_or(0);
            self.progress = self
                .progress
                .max(f64::from(held) / f64::from(CAPTURE_STEPS));
        }
        let outside = |a: AgentId| {
            let p = pos(a);
            if p.x.abs() > 1.0 || p.y.abs() > 1.0 {
                1.0
            } else {
                0.0
            }
        };
        let speed = |a: AgentId| world.bodies[a.0].vel.norm();
        let step_values = [
            (Metric::PoacherAnimal, nearest),
            (
                Metric::PoacherOnAnimal,
                if nearest < CAPTURE_DISTANCE { 1.0 } else { 0.0 },
            ),
            (Metric::RangerPoacher, ranger_dist),
            (Metric::UavPoacher, (pos(UAV) - poacher).norm()),
            (Metric::TeamSees, if seen { 1.0 } else { 0.0 }),
            (Metric::PoacherOutside, outside(POACHER)),
            (Metric::RangerOutside, outside(RANGER)),
            (Metric::UavOutside, outside(UAV)),
            (Metric::PoacherSpeed, speed(POACHER)),
            (Metric::RangerSpeed, speed(RANGER)),
            (Metric::UavSpeed, speed(UAV)),
        ];
        for (m, v) in step_values {
            self.sums[m.index()] += v;
        }
        self.steps += 1;
    }

    fn finish(self) -> [f64; N_METRICS] {
        let n = f64::from(self.steps.max(1));
        let mut values = self.sums.map(|s| s / n);
        values[Metric::PoacherAnimalStart.index()] = self.start[0];
        values[Metric::RangerPoacherStart.index()] = self.start[1];
        values[Metric::CaptureProgress.index()] = self.progress;
        values
    }
}

/// Plays `episodes` deterministic episodes of `ranger_poacher_uav` from stream `seed` with
/// `sources` (poacher, ranger, UAV), measuring behaviour. Same seed, same starting positions,
/// whoever plays.
pub fn play_measured(
    sources: &[PolicySource; 3],
    episodes: usize,
    seed: u64,
    max_episode_len: u32,
) -> Result<Vec<EpisodeRecord>, EvalError> {
    let game = GameName::RangerPoacherUav;
    // The same per-agent noise seeds as `eval::evaluate`, so numbers match `maddpg eval`.
    let mut policies = sources
        .iter()
        .enumerate()
        .map(|(i, s)| build_policy(s, game, AgentId(i), false, seed.wrapping_add(1 + i as u64)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut env = Env::new(game, seed, max_episode_len);
    let mut records = Vec::with_capacity(episodes);
    for _ in 0..episodes {
        let mut acc = Accumulator::default();
        let outcome = play_episode(&mut env, &mut policies, |g, t| acc.observe(g, t));
        records.push(EpisodeRecord {
            outcome,
            values: acc.finish(),
        });
    }
    Ok(records)
}

/// Outcome rates, returns and behaviour of a set of episodes.
#[derive(Clone, Debug)]
pub struct Measured {
    /// Outcome rates (Wilson intervals), returns and mean length.
    pub report: EvalReport,
    /// Episode length with its interval.
    pub steps: Estimate,
    /// Each metric's mean over episodes with its interval, indexed like [`Metric::ALL`].
    pub metrics: Vec<Estimate>,
}

impl Measured {
    /// Summarises `records`.
    pub fn of(records: &[EpisodeRecord]) -> Self {
        let outcomes: Vec<EpisodeOutcome> = records.iter().map(|r| r.outcome.clone()).collect();
        let steps: Vec<f64> = records
            .iter()
            .map(|r| f64::from(r.outcome.ending.steps()))
            .collect();
        let metrics = Metric::ALL
            .iter()
            .map(|m| {
                let v: Vec<f64> = records.iter().map(|r| r.values[m.index()]).collect();
                let mut e = Estimate::of_mean(&v);
                // Distances and fractions cannot be negative, fractions not above 1.
                e.low = e.low.max(0.0);
                if m.is_fraction() {
                    e.high = e.high.min(1.0);
                }
                e
            })
            .collect();
        Self {
            report: EvalReport::from_outcomes(GameName::RangerPoacherUav, &outcomes),
            steps: Estimate::of_mean(&steps),
            metrics,
        }
    }

    /// One metric.
    pub fn metric(&self, m: Metric) -> Estimate {
        self.metrics[m.index()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use maddpg_world::policy::BuiltinPolicy;

    fn builtin(p: BuiltinPolicy) -> PolicySource {
        PolicySource::Builtin(p)
    }

    #[test]
    fn measures_match_the_evaluation_and_tell_baselines_apart() {
        let scripted = [
            builtin(BuiltinPolicy::Scripted),
            builtin(BuiltinPolicy::Scripted),
            builtin(BuiltinPolicy::Scripted),
        ];
        let recs = play_measured(&scripted, 40, 5, 50).unwrap();
        let m = Measured::of(&recs);
        let spec = crate::eval::EvalSpec {
            scenario: GameName::RangerPoacherUav,
            sources: scripted.to_vec(),
            episodes: 40,
            seed: 5,
            max_episode_len: 50,
            explore: false,
            gif: None,
            gif_episodes: 0,
        };
        let e = crate::eval::evaluate(&spec).unwrap();
        assert_eq!(m.report.caught, e.caught);
        assert_eq!(m.report.captured, e.captured);
        assert!((m.steps.mean - e.mean_steps).abs() < 1e-9);
        // The scripted poacher walks to an animal: closer on average than where it started.
        assert!(
            m.metric(Metric::PoacherAnimal).mean < m.metric(Metric::PoacherAnimalStart).mean,
            "{m:?}"
        );
        let idle = [
            builtin(BuiltinPolicy::Idle),
            builtin(BuiltinPolicy::Idle),
            builtin(BuiltinPolicy::Idle),
        ];
        let still = Measured::of(&play_measured(&idle, 10, 5, 50).unwrap());
        // Idle agents move only when a contact pushes them.
        assert!(still.metric(Metric::PoacherSpeed).mean < 0.05, "{still:?}");
        assert!(
            m.metric(Metric::RangerSpeed).mean > 10.0 * still.metric(Metric::RangerSpeed).mean,
            "{m:?} {still:?}"
        );
        assert_eq!(still.metric(Metric::RangerOutside).mean, 0.0);
        assert_eq!(still.steps.mean, 50.0, "nobody catches or captures");
        for r in &recs {
            let progress = r.values[Metric::CaptureProgress.index()];
            if matches!(
                r.outcome.ending,
                maddpg_world::Ending::AnimalCaptured { .. }
            ) {
                assert_eq!(progress, 1.0, "{r:?}");
            } else {
                // A catch on the step the hold completes ends the episode as a catch.
                assert!(progress <= 1.0, "{r:?}");
            }
        }
        for v in recs.iter().flat_map(|r| r.values) {
            assert!(v.is_finite() && v >= 0.0);
        }
    }
}
