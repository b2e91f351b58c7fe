//! Scripted and random policies: baselines for evaluation and partners for tests.
//!
//! They act on what the agent observes (the same [`Observation`] a learned policy gets),
//! never on hidden world state, so they are fair opponents and can run as policy nodes.

use std::fmt;
use std::str::FromStr;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::game::{AgentId, GameName, Observation};
use crate::games::ranger_poacher_uav::{N_ANIMALS, RpuObservation};
use crate::physics::{Control, Vec2};

/// Something that turns an observation into a control.
pub trait Policy: Send {
    /// The control for this observation.
    fn act(&mut self, obs: &Observation) -> Control;
    /// Forgets any memory at the start of an episode.
    fn reset(&mut self) {}
}

/// Steers a disc toward `target`: proportional on the error, damped on velocity, clamped.
pub fn steer(pos: Vec2, vel: Vec2, target: Vec2) -> Control {
    steer_with(pos, vel, target, 10.0, 1.0)
}

/// [`steer`] with explicit gains: larger `damping` arrives slower with less overshoot.
pub fn steer_with(pos: Vec2, vel: Vec2, target: Vec2, gain: f64, damping: f64) -> Control {
    let u = (target - pos) * gain - vel * damping;
    Control::clamped(u.x, u.y)
}

/// `simple`'s baseline: steer to the landmark.
#[derive(Clone, Debug, Default)]
pub struct ScriptedSeeker;

impl Policy for ScriptedSeeker {
    fn act(&mut self, obs: &Observation) -> Control {
        match obs {
            Observation::Simple(o) => steer_with(o.pos, o.vel, o.landmark, 4.0, 2.0),
            _ => Control::ZERO,
        }
    }
}

fn rpu(obs: &Observation) -> Option<&RpuObservation> {
    match obs {
        Observation::RangerPoacherUav(o) => Some(o),
        _ => None,
    }
}

fn nearest_animal(obs: &RpuObservation) -> usize {
    let d = |k: usize| (obs.animals[k] - obs.pos).norm_squared();
    (0..N_ANIMALS)
        .min_by(|&a, &b| d(a).total_cmp(&d(b)))
        .unwrap_or(0)
}

/// The poacher's baseline: walk to the nearest animal and keep pressing on it.
#[derive(Clone, Debug, Default)]
pub struct ScriptedPoacher;

impl Policy for ScriptedPoacher {
    fn act(&mut self, obs: &Observation) -> Control {
        let Some(o) = rpu(obs) else {
            return Control::ZERO;
        };
        let animal = o.animals[nearest_animal(o)];
        // Aim at the animal's centre so the contact holds the poacher inside capture range;
        // strong damping keeps it from bouncing off the animal on arrival.
        steer_with(o.pos, o.vel, animal, 6.0, 4.0)
    }
}

/// Goes round the animals in order, starting from the nearest; next one once within reach.
#[derive(Clone, Debug, Default)]
struct Patrol {
    next: Option<usize>,
}

impl Patrol {
    const REACHED: f64 = 0.2;

    fn target(&mut self, o: &RpuObservation) -> Vec2 {
        let k = *self.next.get_or_insert_with(|| nearest_animal(o));
        if (o.animals[k] - o.pos).norm() < Self::REACHED {
            self.next = Some((k + 1) % N_ANIMALS);
        }
        o.animals[self.next.unwrap_or(k)]
    }
}

/// The ranger's baseline: chase the poacher whenever the team sees it, patrol the animals otherwise.
#[derive(Clone, Debug, Default)]
pub struct ScriptedRanger {
    patrol: Patrol,
}

impl Policy for ScriptedRanger {
    fn act(&mut self, obs: &Observation) -> Control {
        let Some(o) = rpu(obs) else {
            return Control::ZERO;
        };
        match o.poacher() {
            // Lead the target by one step of its velocity.
            Some(p) => steer(o.pos, o.vel, p.pos + p.vel * 0.1),
            None => {
                let t = self.patrol.target(o);
                steer(o.pos, o.vel, t)
            }
        }
    }

    fn reset(&mut self) {
        self.patrol = Patrol::default();
    }
}

/// The UAV's baseline: sweep the ring of animals, then shadow the poacher once it is seen.
#[derive(Clone, Debug, Default)]
pub struct ScriptedUav {
    patrol: Patrol,
}

impl ScriptedUav {
    /// How far from the poacher the UAV hovers: inside its sight, clear of the ranger.
    pub const SHADOW_DISTANCE: f64 = 0.25;
}

impl Policy for ScriptedUav {
    fn act(&mut self, obs: &Observation) -> Control {
        let Some(o) = rpu(obs) else {
            return Control::ZERO;
        };
        match o.poacher() {
            Some(p) => {
                let away = o.pos - p.pos;
                let n = away.norm();
                let offset = if n > 1e-9 {
                    away / n * Self::SHADOW_DISTANCE
                } else {
                    Vec2::new(Self::SHADOW_DISTANCE, 0.0)
                };
                steer(o.pos, o.vel, p.pos + offset)
            }
            None => {
                let t = self.patrol.target(o);
                steer(o.pos, o.vel, t)
            }
        }
    }

    fn reset(&mut self) {
        self.patrol = Patrol::default();
    }
}

/// Uniform random controls in [-1, 1]^2 from a seeded stream.
#[derive(Clone, Debug)]
pub struct RandomPolicy {
    rng: ChaCha8Rng,
}

impl RandomPolicy {
    /// A random policy with its own seeded stream.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl Policy for RandomPolicy {
    fn act(&mut self, _obs: &Observation) -> Control {
        let x = self.rng.random_range(-1.0..=1.0);
        let y = self.rng.random_range(-1.0..=1.0);
        Control::clamped(x, y)
    }
}

/// Stands still: the do-nothing baseline.
#[derive(Clone, Debug, Default)]
pub struct IdlePolicy;

impl Policy for IdlePolicy {
    fn act(&mut self, _obs: &Observation) -> Control {
        Control::ZERO
    }
}

/// The built-in policies, by the names the command line uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BuiltinPolicy {
    /// The agent's scripted baseline.
    Scripted,
    /// Uniform random controls.
    Random,
    /// Zero control.
    Idle,
}

impl BuiltinPolicy {
    /// Every built-in, with its name.
    pub const ALL: [(BuiltinPolicy, &'static str); 3] = [
        (BuiltinPolicy::Scripted, "scripted"),
        (BuiltinPolicy::Random, "random"),
        (BuiltinPolicy::Idle, "idle"),
    ];

    /// The name users type.
    pub fn as_str(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(p, _)| *p == self)
            .map(|(_, n)| *n)
            .unwrap_or("scripted")
    }

    /// This built-in for `agent` of `game` (scripted: the game's baseline for the role).
    pub fn build(self, game: GameName, agent: AgentId, seed: u64) -> Box<dyn Policy> {
        match self {
            BuiltinPolicy::Scripted => (game.spec().scripted)(agent),
            BuiltinPolicy::Random => Box::new(RandomPolicy::new(seed)),
            BuiltinPolicy::Idle => Box::new(IdlePolicy),
        }
    }
}

impl fmt::Display for BuiltinPolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A policy name that is not a built-in.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown policy '{given}'; built-in policies: scripted, random, idle")]
pub struct UnknownPolicy {
    /// What was asked for.
    pub given: String,
}

impl FromStr for BuiltinPolicy {
    type Err = UnknownPolicy;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .iter()
            .find(|(_, n)| *n == s)
            .map(|(p, _)| *p)
            .ok_or_else(|| UnknownPolicy {
                given: s.to_string(),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{Ending, Env};
    use crate::game::Game;
    use crate::games::ranger_poacher_uav::{CAPTURE_STEPS, POACHER, RANGER, RangerPoacherUav};

    fn play(
        game: &mut RangerPoacherUav,
        policies: &mut [Box<dyn Policy>],
        steps: u32,
    ) -> Option<(u32, crate::game::StepEvent)> {
        let mut rewards = [0.0; 3];
        for t in 1..=steps {
            let controls: Vec<Control> = (0..3)
                .map(|i| policies[i].act(&game.observation(AgentId(i))))
                .collect();
            let report = game.step(&controls, &mut rewards);
            if let Some(e) = report.event {
                return Some((t, e));
            }
        }
        None
    }

    #[test]
    fn chasing_ranger_catches_a_standing_poacher() {
        let mut g = RangerPoacherUav::with_agents_at(
            Vec2::new(0.0, 0.0),
            Vec2::new(0.2, 0.1),
            Vec2::new(-0.8, -0.8),
        );
        let mut pols: Vec<Box<dyn Policy>> = vec![
            Box::new(IdlePolicy),
            Box::new(ScriptedRanger::default()),
            Box::new(IdlePolicy),
        ];
        let (t, e) = play(&mut g, &mut pols, 50).expect("the ranger catches the poacher");
        assert_eq!(e, crate::game::StepEvent::PoacherCaught);
        assert!(t <= 10, "caught after {t} steps");
    }

    #[test]
    fn ranger_finds_an_unseen_poacher_with_the_uav() {
        // Poacher out of the ranger's sight; the UAV's search brings it into the team's view.
        let mut g = RangerPoacherUav::with_agents_at(
            Vec2::new(0.6, 0.0),
            Vec2::new(-0.6, 0.0),
            Vec2::new(0.0, -0.6),
        );
        assert!(!g.sees(RANGER, POACHER));
        let mut pols: Vec<Box<dyn Policy>> = vec![
            Box::new(IdlePolicy),
            Box::new(ScriptedRanger::default()),
            Box::new(ScriptedUav::default()),
        ];
        let (_, e) = play(&mut g, &mut pols, 200).expect("the team catches the poacher");
        assert_eq!(e, crate::game::StepEvent::PoacherCaught);
    }

    #[test]
    fn lone_poacher_captures_an_animal_about_twenty_steps_after_arriving() {
        let mut g = RangerPoacherUav::with_agents_at(
            Vec2::new(0.3, 0.1),
            Vec2::new(-0.8, -0.8),
            Vec2::new(-0.8, 0.8),
        );
        let mut policy = ScriptedPoacher;
        let mut rewards = [0.0; 3];
        let mut arrived = None;
        for t in 1..=100u32 {
            let u = policy.act(&g.observation(POACHER));
            let report = g.step(&[u, Control::ZERO, Control::ZERO], &mut rewards);
            if arrived.is_none() && g.capture_steps.iter().any(|&c| c > 0) {
                arrived = Some(t);
            }
            if let Some(e) = report.event {
                let arrived = arrived.expect("arrived before capturing");
                assert_eq!(e, crate::game::StepEvent::AnimalCaptured(0));
                assert_eq!(
                    t - arrived + 1,
                    CAPTURE_STEPS,
                    "held on from step {arrived} to {t}"
                );
                assert_eq!(rewards, [1.25, -5.0, -5.0]);
                return;
            }
        }
        panic!("no capture in 100 steps (arrived at {arrived:?})");
    }

    #[test]
    fn scripted_teams_play_whole_episodes() {
        let mut env = Env::new(GameName::RangerPoacherUav, 3, 50);
        let mut pols: Vec<Box<dyn Policy>> = (0..3)
            .map(|i| BuiltinPolicy::Scripted.build(GameName::RangerPoacherUav, AgentId(i), 0))
            .collect();
        let mut endings = Vec::new();
        let mut controls = vec![Control::ZERO; 3];
        while endings.len() < 20 {
            for (i, c) in controls.iter_mut().enumerate() {
                *c = pols[i].act(&env.game().observation(AgentId(i)));
            }
            if let Some(o) = env.step(&controls).outcome {
                endings.push(o.ending);
                env.reset();
                pols.iter_mut().for_each(|p| p.reset());
            }
        }
        assert!(
            endings
                .iter()
                .any(|e| matches!(e, Ending::PoacherCaught { .. }))
        );
    }

    #[test]
    fn seeker_reaches_the_landmark_in_simple() {
        let mut env = Env::new(GameName::Simple, 5, 25);
        let mut p = ScriptedSeeker;
        loop {
            let u = p.act(&env.game().observation(AgentId(0)));
            if let Some(o) = env.step(&[u]).outcome {
                assert!(o.final_distance.unwrap() < 0.05, "{o:?}");
                break;
            }
        }
    }

    #[test]
    fn policy_names_parse_and_unknown_is_listed() {
        for (p, n) in BuiltinPolicy::ALL {
            assert_eq!(n.parse::<BuiltinPolicy>().unwrap(), p);
        }
        let e = "greedy".parse::<BuiltinPolicy>().unwrap_err().to_string();
        assert!(e.contains("'greedy'") && e.contains("scripted"), "{e}");
    }
}
