//! Evaluation: teams of learned or built-in policies play episodes; outcome rates and mean
//! returns with 95% intervals.

use std::path::PathBuf;

use serde::Serialize;

use maddpg_world::play::{play_episode, record_gif};
use maddpg_world::policy::{BuiltinPolicy, Policy as WorldPolicy};
use maddpg_world::render::{Camera, DEFAULT_FRAME_DELAY_CS, RenderError};
use maddpg_world::{AgentId, Ending, Env, EpisodeOutcome, GameName};

use maddpg_learn::policy_file::{PolicyFileError, read_policy_file};

pub use maddpg_learn::policy_file::PolicySource;
pub use maddpg_learn::select::LearnedPolicy;

/// Something that went wrong setting up or running an evaluation.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A policy file could not be used.
    #[error(transparent)]
    PolicyFile(#[from] PolicyFileError),
    /// A policy file of another game.
    #[error("{path}: the policies were trained on '{trained}', not '{asked}'")]
    WrongGame {
        /// The file.
        path: String,
        /// Its game.
        trained: GameName,
        /// The game asked for.
        asked: GameName,
    },
    /// Writing the GIF failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// A count that must be positive is zero.
    #[error("{what} must be at least 1, got 0")]
    Zero {
        /// The option, as the user gives it.
        what: &'static str,
    },
}

/// Builds agent `agent`'s policy from `source`.
pub fn build_policy(
    source: &PolicySource,
    game: GameName,
    agent: AgentId,
    explore: bool,
    seed: u64,
) -> Result<Box<dyn WorldPolicy>, EvalError> {
    match source {
        PolicySource::Builtin(b) => Ok(b.build(game, agent, seed)),
        PolicySource::Run(path) => {
            let set = read_policy_file(path)?;
            if set.scenario != game {
                return Err(EvalError::WrongGame {
                    path: path.display().to_string(),
                    trained: set.scenario,
                    asked: game,
                });
            }
            let policy =
                set.policies
                    .into_iter()
                    .nth(agent.0)
                    .ok_or_else(|| EvalError::WrongGame {
                        path: path.display().to_string(),
                        trained: set.scenario,
                        asked: game,
                    })?;
            Ok(Box::new(LearnedPolicy::new(policy, explore, seed)))
        }
    }
}

/// A mean with its 95% interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    /// The mean (or rate).
    pub mean: f64,
    /// Lower end of the 95% interval.
    pub low: f64,
    /// Upper end of the 95% interval.
    pub high: f64,
}

impl Estimate {
    /// Mean with a normal-approximation interval (1.96 standard errors).
    pub fn of_mean(values: &[f64]) -> Self {
        let n = values.len().max(1) as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = if values.len() > 1 {
            values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
        } else {
            0.0
        };
        let half = 1.96 * (var / n).sqrt();
        Self {
            mean,
            low: mean - half,
            high: mean + half,
        }
    }

    /// A rate with its Wilson score interval (sound near 0 and 1).
    pub fn of_rate(hits: usize, n: usize) -> Self {
        if n == 0 {
            return Self {
                mean: 0.0,
                low: 0.0,
                high: 1.0,
            };
        }
        let (k, n) = (hits as f64, n as f64);
        let z = 1.96f64;
        let p = k / n;
        let denom = 1.0 + z * z / n;
        let centre = (p + z * z / (2.0 * n)) / denom;
        let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
        Self {
            mean: p,
            low: (centre - half).max(0.0),
            high: (centre + half).min(1.0),
        }
    }
}

impl std::fmt::Display for Estimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.3} [{:.3}, {:.3}]", self.mean, self.low, self.high)
    }
}

/// The results of an evaluation. As JSON (`maddpg eval --json`) each of `returns` names
/// its agent: `{"agent": "poacher", "mean": ..., "low": ..., "high": ...}`.
#[derive(Clone, Debug)]
pub struct EvalReport {
    /// The game.
    pub scenario: GameName,
    /// Episodes played.
    pub episodes: usize,
    /// Poacher caught (ranger_poacher_uav).
    pub caught: Estimate,
    /// Animal captured (ranger_poacher_uav).
    pub captured: Estimate,
    /// Time-outs.
    pub timeout: Estimate,
    /// Each agent's mean return.
    pub returns: Vec<Estimate>,
    /// `simple`: mean final distance to the landmark.
    pub final_distance: Option<Estimate>,
    /// Mean episode length in steps.
    pub mean_steps: f64,
}

/// One agent's mean return with its name, the form `returns` takes in JSON.
#[derive(Serialize)]
struct NamedEstimate<'a> {
    agent: &'a str,
    #[serde(flatten)]
    estimate: &'a Estimate,
}

impl Serialize for EvalReport {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let names = self.scenario.agent_names();
        // A reader of the JSON should not have to know the game's agent order.
        let returns: Vec<NamedEstimate<'_>> = self
            .returns
            .iter()
            .enumerate()
            .map(|(i, estimate)| NamedEstimate {
                agent: names.get(i).copied().unwrap_or("?"),
                estimate,
            })
            .collect();
        let mut st = s.serialize_struct("EvalReport", 8)?;
        st.serialize_field("scenario", &self.scenario)?;
        st.serialize_field("episodes", &self.episodes)?;
        st.serialize_field("caught", &self.caught)?;
        st.serialize_field("captured", &self.captured)?;
        st.serialize_field("timeout", &self.timeout)?;
        st.serialize_field("returns", &returns)?;
        st.serialize_field("final_distance", &self.final_distance)?;
        st.serialize_field("mean_steps", &self.mean_steps)?;
        st.end()
    }
}

impl EvalReport {
    /// Summarises finished episodes.
    pub fn from_outcomes(scenario: GameName, outcomes: &[EpisodeOutcome]) -> Self {
        let n = outcomes.len();
        let count = |f: fn(&Ending) -> bool| outcomes.iter().filter(|o| f(&o.ending)).count();
        let agents = outcomes.first().map_or(0, |o| o.returns.len());
        let returns = (0..agents)
            .map(|i| Estimate::of_mean(&outcomes.iter().map(|o| o.returns[i]).collect::<Vec<_>>()))
            .collect();
        let distances: Vec<f64> = outcomes.iter().filter_map(|o| o.final_distance).collect();
        Self {
            scenario,
            episodes: n,
            caught: Estimate::of_rate(count(|e| matches!(e, Ending::PoacherCaught { .. })), n),
            captured: Estimate::of_rate(count(|e| matches!(e, Ending::AnimalCaptured { .. })), n),
            timeout: Estimate::of_rate(count(|e| matches!(e, Ending::TimeOut { .. })), n),
            returns,
            final_distance: (!distances.is_empty()).then(|| Estimate::of_mean(&distances)),
            mean_steps: outcomes
                .iter()
                .map(|o| f64::from(o.ending.steps()))
                .sum::<f64>()
                / n.max(1) as f64,
        }
    }
}

/// What to play and how.
#[derive(Clone, Debug)]
pub struct EvalSpec {
    /// The game.
    pub scenario: GameName,
    /// One source per agent.
    pub sources: Vec<PolicySource>,
    /// Episodes to play.
    pub episodes: usize,
    /// Seed of the episodes (and of the policies' noise).
    pub seed: u64,
    /// Time limit.
    pub max_episode_len: u32,
    /// Sample actions (training behaviour) instead of taking the policy's mode.
    pub explore: bool,
    /// Also write the first `gif_episodes` episodes here.
    pub gif: Option<PathBuf>,
    /// Episodes in the GIF.
    pub gif_episodes: usize,
}

/// Plays the evaluation. Episodes come from their own seeded streams, so two teams
/// evaluated with the same seed face the same starting positions.
pub fn evaluate(spec: &EvalSpec) -> Result<EvalReport, EvalError> {
    // An estimate of nothing would print as a rate with a full-width interval.
    if spec.episodes == 0 {
        return Err(EvalError::Zero { what: "episodes" });
    }
    if spec.max_episode_len == 0 {
        return Err(EvalError::Zero {
            what: "max_episode_len",
        });
    }
    if spec.gif.is_some() && spec.gif_episodes == 0 {
        return Err(EvalError::Zero {
            what: "gif_episodes",
        });
    }
    let mut policies = spec
        .sources
        .iter()
        .enumerate()
        .map(|(i, s)| {
            build_policy(
                s,
                spec.scenario,
                AgentId(i),
                spec.explore,
                maddpg_world::play::policy_seed(spec.seed, AgentId(i)),
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut env = Env::new(spec.scenario, spec.seed, spec.max_episode_len);
    let mut outcomes = Vec::with_capacity(spec.episodes);
    if let Some(path) = &spec.gif {
        let n = spec.gif_episodes.min(spec.episodes);
        outcomes.extend(record_gif(
            &mut env,
            &mut policies,
            n,
            path,
            Camera::default(),
            DEFAULT_FRAME_DELAY_CS,
        )?);
    }
    while outcomes.len() < spec.episodes {
        outcomes.push(play_episode(&mut env, &mut policies, |_, _| {}));
    }
    Ok(EvalReport::from_outcomes(spec.scenario, &outcomes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_brackets_the_rate() {
        let e = Estimate::of_rate(5, 100);
        assert!(e.low < 0.05 && e.high > 0.05 && e.low > 0.0);
        let z = Estimate::of_rate(0, 50);
        assert_eq!(z.mean, 0.0);
        assert_eq!(z.low, 0.0);
        assert!(z.high > 0.0 && z.high < 0.1);
        let m = Estimate::of_mean(&[1.0, 2.0, 3.0]);
        assert_eq!(m.mean, 2.0);
        assert!(m.low < 2.0 && m.high > 2.0);
    }

    #[test]
    fn scripted_rangers_catch_more_than_idle_ones() {
        let spec = |ranger| EvalSpec {
            scenario: GameName::RangerPoacherUav,
            sources: vec![
                PolicySource::Builtin(BuiltinPolicy::Scripted),
                PolicySource::Builtin(ranger),
                PolicySource::Builtin(ranger),
            ],
            episodes: 60,
            seed: 3,
            max_episode_len: 50,
            explore: false,
            gif: None,
            gif_episodes: 0,
        };
        let scripted = evaluate(&spec(BuiltinPolicy::Scripted)).unwrap();
        let idle = evaluate(&spec(BuiltinPolicy::Idle)).unwrap();
        assert!(
            scripted.caught.mean > idle.caught.mean + 0.2,
            "{scripted:?} vs {idle:?}"
        );
        assert!(idle.captured.mean > scripted.captured.mean);
        assert_eq!(scripted.episodes, 60);
        let none = EvalSpec {
            episodes: 0,
            ..spec(BuiltinPolicy::Idle)
        };
        let e = evaluate(&none).unwrap_err().to_string();
        assert_eq!(e, "episodes must be at least 1, got 0");
        let instant = EvalSpec {
            max_episode_len: 0,
            ..spec(BuiltinPolicy::Idle)
        };
        assert!(matches!(
            evaluate(&instant),
            Err(EvalError::Zero {
                what: "max_episode_len"
            })
        ));
    }

    #[test]
    fn the_json_report_names_each_agents_return() {
        let spec = EvalSpec {
            scenario: GameName::RangerPoacherUav,
            sources: vec![PolicySource::Builtin(BuiltinPolicy::Scripted); 3],
            episodes: 4,
            seed: 1,
            max_episode_len: 50,
            explore: false,
            gif: None,
            gif_episodes: 0,
        };
        let report = evaluate(&spec).unwrap();
        let json = serde_json::to_value(&report).unwrap();
        let mut keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        keys.sort_unstable();
        let mut want = vec![
            "scenario",
            "episodes",
            "caught",
            "captured",
            "timeout",
            "returns",
            "final_distance",
            "mean_steps",
        ];
        want.sort_unstable();
        assert_eq!(keys, want);
        let returns = json["returns"].as_array().unwrap();
        for (i, (r, name)) in returns.iter().zip(["poacher", "ranger", "uav"]).enumerate() {
            assert_eq!(r["agent"], name);
            assert_eq!(r["mean"], report.returns[i].mean);
            assert_eq!(r["low"], report.returns[i].low);
            assert_eq!(r["high"], report.returns[i].high);
        }
        assert_eq!(returns.len(), 3);
        let simple = EvalSpec {
            scenario: GameName::Simple,
            sources: vec![PolicySource::Builtin(BuiltinPolicy::Scripted)],
            max_episode_len: 25,
            ..spec
        };
        let json = serde_json::to_value(evaluate(&simple).unwrap()).unwrap();
        assert_eq!(json["returns"][0]["agent"], "agent_0");
        assert_eq!(json["scenario"], "simple");
    }

    #[test]
    fn unknown_policy_names_both_readings() {
        let e = "nope-no-such-run".parse::<PolicySource>().unwrap_err();
        assert!(
            e.contains("not a built-in") && e.contains("nope-no-such-run"),
            "{e}"
        );
    }
}

/// One pairing of a poacher with a ranger/UAV team, for cross-play tables.
#[derive(Clone, Debug)]
pub struct Matchup {
    /// Row label, e.g. "learned poacher vs scripted team".
    pub label: String,
    /// The poacher.
    pub poacher: PolicySource,
    /// The ranger and the UAV.
    pub team: PolicySource,
}

/// Evaluates each matchup of `ranger_poacher_uav` on the same seeded episodes.
pub fn crossplay(
    matchups: &[Matchup],
    episodes: usize,
    seed: u64,
    max_episode_len: u32,
) -> Result<Vec<(Matchup, EvalReport)>, EvalError> {
    matchups
        .iter()
        .map(|m| {
            let spec = EvalSpec {
                scenario: GameName::RangerPoacherUav,
                sources: vec![m.poacher.clone(), m.team.clone(), m.team.clone()],
                episodes,
                seed,
                max_episode_len,
                explore: false,
                gif: None,
                gif_episodes: 0,
            };
            evaluate(&spec).map(|r| (m.clone(), r))
        })
        .collect()
}

/// The standard matchups of a trained run against itself and the scripted baselines.
pub fn baseline_matchups(run: &std::path::Path) -> Vec<Matchup> {
    let learned = || PolicySource::Run(run.to_path_buf());
    let scripted = || PolicySource::Builtin(BuiltinPolicy::Scripted);
    vec![
        Matchup {
            label: "learned poacher vs learned team".into(),
            poacher: learned(),
            team: learned(),
        },
        Matchup {
            label: "scripted poacher vs learned team".into(),
            poacher: scripted(),
            team: learned(),
        },
        Matchup {
            label: "learned poacher vs scripted team".into(),
            poacher: learned(),
            team: scripted(),
        },
        Matchup {
            label: "scripted poacher vs scripted team".into(),
            poacher: scripted(),
            team: scripted(),
        },
    ]
}
