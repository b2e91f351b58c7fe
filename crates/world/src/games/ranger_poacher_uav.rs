//! `ranger_poacher_uav`: a poacher after animals, a ranger and a UAV after the poacher.
//!
//! The course's scenario (SCENARIO.md): the ranger catches the poacher by coming within
//! 0.15; the poacher captures an animal by staying within 0.135 of it for 20 steps in a
//! row; the ranger and the UAV share what they see of the poacher.

use serde::{Deserialize, Serialize};

use crate::game::{
    AgentId, Game, GameName, GameObservation, GameSpec, Observation, StepEvent, StepReport,
    TrainingDefaults,
};
use crate::physics::{Body, Control, PhysicsParams, Vec2, World};
use crate::policy::{IdlePolicy, Policy, ScriptedPoacher, ScriptedRanger, ScriptedUav};
use crate::render::{Disc, Scene};
use crate::shaping::{ShapingTerms, ShapingWeights};
use crate::symmetry::Symmetry;

/// Number of agents.
pub const N_AGENTS: usize = 3;
/// Number of animals.
pub const N_ANIMALS: usize = 8;
/// Observation length: own state 4, two others 7 each, animals 16.
pub const OBS_DIM: usize = 4 + 7 * (N_AGENTS - 1) + 2 * N_ANIMALS;
/// The poacher's id.
pub const POACHER: AgentId = AgentId(0);
/// The ranger's id.
pub const RANGER: AgentId = AgentId(1);
/// The UAV's id.
pub const UAV: AgentId = AgentId(2);
/// The ranger catches the poacher strictly closer than this.
pub const CATCH_DISTANCE: f64 = 0.15;
/// The poacher is on an animal strictly closer than this.
pub const CAPTURE_DISTANCE: f64 = 0.135;
/// Consecutive steps on an animal that capture it.
pub const CAPTURE_STEPS: u32 = 20;
/// Agents start uniformly in [-RESET_HALF_WIDTH, RESET_HALF_WIDTH]^2.
pub const RESET_HALF_WIDTH: f64 = 0.9;
/// Rewards (poacher, ranger, UAV) for a step in which the poacher is caught.
pub const CATCH_REWARD: [f64; 3] = [-1.0, 1.0, 1.0];
/// Rewards (poacher, ranger, UAV) for a step in which an animal is captured.
pub const CAPTURE_REWARD: [f64; 3] = [1.25, -5.0, -5.0];

/// The agents' names: without spaces, the original's spelling is the one users type.
const AGENT_NAMES: &[&str] = &["poacher", "ranger", "uav"];

/// What the rest of the workspace knows of `ranger_poacher_uav`.
pub static SPEC: GameSpec = GameSpec {
    name: "ranger_poacher_uav",
    agent_names: AGENT_NAMES,
    original_names: AGENT_NAMES,
    obs_dims: &[OBS_DIM; N_AGENTS],
    obs_layout: "own position x, y (m); own velocity x, y (m/s); for each other agent in id order (skipping self): its position relative to own x, y, its velocity x, y and a one-hot id (poacher, ranger, uav), or 7 zeros when not seen; each animal's position relative to own x, y (8 animals); world frame",
    // The poacher.
    num_adversaries: 1,
    // The UAV gets the ranger's reward (`CATCH_REWARD`, `CAPTURE_REWARD`).
    same_reward_as: &[None, None, Some(RANGER.0)],
    ends_early: true,
    defaults: TrainingDefaults {
        episodes: 3000,
        max_episode_len: 50,
        save_rate: 500,
    },
    build: || Box::new(RangerPoacherUav::new()),
    scripted,
    mirror_observation,
};

/// The animal that symmetry `s` moves animal `k` onto: animal `k` sits at 22.5° + 45° k
/// on the ring, so a mirror in `y` takes it to `7 - k` and a quarter turn to `k + 2`.
pub fn mirrored_animal(s: Symmetry, k: usize) -> usize {
    let k = if s.mirrors() { N_ANIMALS - 1 - k } else { k };
    (k + 2 * usize::from(s.quarter_turns())) % N_ANIMALS
}

/// The game's [`crate::GameSpec::mirror_observation`]: every position and velocity moves,
/// the one-hot ids stay, and the animals' slots follow [`mirrored_animal`]. A slice that
/// is not an observation of this game is left as it is (and stops debug builds).
fn mirror_observation(s: Symmetry, obs: &mut [f32]) {
    debug_assert_eq!(obs.len(), OBS_DIM, "a ranger_poacher_uav observation");
    if obs.len() != OBS_DIM {
        return;
    }
    s.apply_in_place(&mut obs[0..2]);
    s.apply_in_place(&mut obs[2..4]);
    for k in 0..N_AGENTS - 1 {
        let slot = 4 + 7 * k;
        s.apply_in_place(&mut obs[slot..slot + 2]);
        s.apply_in_place(&mut obs[slot + 2..slot + 4]);
    }
    let base = 4 + 7 * (N_AGENTS - 1);
    let mut animals = [[0.0f32; 2]; N_ANIMALS];
    for (k, rel) in obs[base..].chunks_exact(2).enumerate() {
        animals[mirrored_animal(s, k)] = s.apply([rel[0], rel[1]]);
    }
    for (k, rel) in animals.iter().enumerate() {
        obs[base + 2 * k..base + 2 * k + 2].copy_from_slice(rel);
    }
}

/// The scripted baseline of `agent`.
fn scripted(agent: AgentId) -> Box<dyn Policy> {
    match agent {
        POACHER => Box::new(ScriptedPoacher),
        RANGER => Box::new(ScriptedRanger::default()),
        UAV => Box::new(ScriptedUav::default()),
        _ => Box::new(IdlePolicy),
    }
}

/// The animals' fixed positions, on a circle of radius 0.70.
pub const ANIMALS: [[f64; 2]; N_ANIMALS] = [
    [0.647, 0.268],
    [0.268, 0.647],
    [-0.268, 0.647],
    [-0.647, 0.268],
    [-0.647, -0.268],
    [-0.268, -0.647],
    [0.268, -0.647],
    [0.647, -0.268],
];

/// Distance from the poacher to its nearest animal in a `ranger_poacher_uav` world.
pub fn poacher_to_nearest_animal(world: &World) -> f64 {
    let poacher = world.bodies[POACHER.0].pos;
    world
        .landmarks()
        .iter()
        .map(|l| (l.pos - poacher).norm())
        .fold(f64::INFINITY, f64::min)
}

/// Another agent as seen by the observer.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeenAgent {
    /// Who it is.
    pub id: AgentId,
    /// Its absolute position.
    pub pos: Vec2,
    /// Its absolute velocity.
    pub vel: Vec2,
}

/// What one agent of `ranger_poacher_uav` perceives, in a form another robot stack can fill in.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RpuObservation {
    /// The observer.
    pub observer: AgentId,
    /// Own absolute position.
    pub pos: Vec2,
    /// Own absolute velocity.
    pub vel: Vec2,
    /// The other agents in id order skipping the observer; `None` where not seen.
    pub others: [Option<SeenAgent>; N_AGENTS - 1],
    /// The animals' absolute positions.
    pub animals: [Vec2; N_ANIMALS],
    /// Each animal's capture counter (0..20), public knowledge; not part of the network input.
    pub capture_steps: [u32; N_ANIMALS],
}

impl RpuObservation {
    /// The ids of the two agents other than `observer`, in the slot order of `others`.
    pub fn other_ids(observer: AgentId) -> [AgentId; N_AGENTS - 1] {
        let mut ids = [AgentId(0); N_AGENTS - 1];
        let mut k = 0;
        for j in 0..N_AGENTS {
            if j != observer.0 {
                ids[k] = AgentId(j);
                k += 1;
            }
        }
        ids
    }

    /// The poacher as this observer sees it, if it does (ranger and UAV only).
    pub fn poacher(&self) -> Option<SeenAgent> {
        self.others
            .iter()
            .flatten()
            .find(|o| o.id == POACHER)
            .copied()
    }
}

impl GameObservation for RpuObservation {
    fn encoded_len(&self) -> usize {
        OBS_DIM
    }

    /// Writes the original's 34 values: own pos, own vel, per other agent
    /// (relative pos, velocity, one-hot id) or 7 zeros, then animals relative to self.
    fn encode(&self, out: &mut [f64]) {
        assert_eq!(
            out.len(),
            OBS_DIM,
            "ranger_poacher_uav observation has 34 values"
        );
        out[..4].copy_from_slice(&[self.pos.x, self.pos.y, self.vel.x, self.vel.y]);
        for (k, other) in self.others.iter().enumerate() {
            let slot = &mut out[4 + 7 * k..4 + 7 * (k + 1)];
            slot.fill(0.0);
            if let Some(o) = other {
                let rel = o.pos - self.pos;
                slot[..4].copy_from_slice(&[rel.x, rel.y, o.vel.x, o.vel.y]);
                if let Some(hot) = slot.get_mut(4 + o.id.0) {
                    *hot = 1.0;
                }
            }
        }
        let base = 4 + 7 * (N_AGENTS - 1);
        for (k, a) in self.animals.iter().enumerate() {
            let rel = a - self.pos;
            out[base + 2 * k] = rel.x;
            out[base + 2 * k + 1] = rel.y;
        }
    }
}

/// The `ranger_poacher_uav` scenario.
#[derive(Clone, Debug)]
pub struct RangerPoacherUav {
    world: World,
    /// Per animal: consecutive steps the poacher has been on it.
    pub capture_steps: [u32; N_ANIMALS],
    /// Per animal: captured this episode.
    pub captured: [bool; N_ANIMALS],
    /// The ranger caught the poacher this episode.
    pub poacher_caught: bool,
    sight: [f64; N_AGENTS],
}

impl Default for RangerPoacherUav {
    fn default() -> Self {
        Self::new()
    }
}

fn agent(name: &str, size: f64, accel: f64, max_speed: f64, color: [f32; 3]) -> Body {
    let mut b = Body::new(name, true);
    b.size = size;
    b.accel = Some(accel);
    b.max_speed = Some(max_speed);
    b.color = color;
    b
}

impl RangerPoacherUav {
    /// The course's world: poacher, ranger, UAV and the eight animals.
    pub fn new() -> Self {
        let [poacher, ranger, uav] = [POACHER, RANGER, UAV].map(|a| SPEC.original_names[a.0]);
        let agents = vec![
            agent(poacher, 0.075, 2.0, 1.0, [0.85, 0.35, 0.35]),
            agent(ranger, 0.075, 2.15, 1.0, [0.35, 0.35, 0.85]),
            agent(uav, 0.05, 3.0, 1.3, [0.35, 0.85, 0.35]),
        ];
        let animals = ANIMALS
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let mut b = Body::new(format!("animal {k}"), false);
                b.size = 0.06;
                b.color = [0.5, 0.5, 0.5];
                b.pos = Vec2::new(p[0], p[1]);
                b
            })
            .collect();
        Self {
            world: World::new(agents, animals, PhysicsParams::default()),
            capture_steps: [0; N_ANIMALS],
            captured: [false; N_ANIMALS],
            poacher_caught: false,
            sight: [0.3, 0.3, 0.5],
        }
    }

    /// The physical state (without going through the [`Game`] trait).
    pub fn world_ref(&self) -> &World {
        &self.world
    }

    /// A game at rest with the agents at the given positions (for scripted set-ups and tests).
    pub fn with_agents_at(poacher: Vec2, ranger: Vec2, uav: Vec2) -> Self {
        let mut g = Self::new();
        for (body, p) in g.world.bodies.iter_mut().zip([poacher, ranger, uav]) {
            body.pos = p;
        }
        g
    }

    /// How far each agent sees (poacher, ranger, UAV).
    pub fn sight(&self, agent: AgentId) -> f64 {
        self.sight[agent.0]
    }

    fn pos(&self, agent: AgentId) -> Vec2 {
        self.world.bodies[agent.0].pos
    }

    /// Whether `observer` sees `target` now (the ranger and UAV share sightings of the poacher).
    pub fn sees(&self, observer: AgentId, target: AgentId) -> bool {
        let dist = |a: AgentId, b: AgentId| (self.pos(a) - self.pos(b)).norm();
        if observer == POACHER {
            dist(POACHER, target) < self.sight[POACHER.0]
        } else if target == POACHER {
            dist(RANGER, POACHER) < self.sight[RANGER.0] || dist(UAV, POACHER) < self.sight[UAV.0]
        } else {
            true
        }
    }

    /// The structured observation of `observer`.
    pub fn observe_structured(&self, observer: AgentId) -> RpuObservation {
        let me = &self.world.bodies[observer.0];
        let others = RpuObservation::other_ids(observer).map(|id| {
            self.sees(observer, id).then(|| SeenAgent {
                id,
                pos: self.world.bodies[id.0].pos,
                vel: self.world.bodies[id.0].vel,
            })
        });
        let mut animals = [Vec2::zeros(); N_ANIMALS];
        for (a, b) in animals.iter_mut().zip(self.world.landmarks()) {
            *a = b.pos;
        }
        RpuObservation {
            observer,
            pos: me.pos,
            vel: me.vel,
            others,
            animals,
            capture_steps: self.capture_steps,
        }
    }

    /// Sets the capture counters and flags, for replaying a recorded state.
    pub fn set_progress(&mut self, capture_steps: [u32; N_ANIMALS], poacher_caught: bool) {
        self.capture_steps = capture_steps;
        self.poacher_caught = poacher_caught;
        self.captured = capture_steps.map(|c| c >= CAPTURE_STEPS);
    }
}

impl Game for RangerPoacherUav {
    fn name(&self) -> GameName {
        GameName::RangerPoacherUav
    }

    fn world(&self) -> &World {
        &self.world
    }

    fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    fn reset(&mut self, uniform: &mut dyn FnMut() -> f64) {
        let w = RESET_HALF_WIDTH;
        for body in &mut self.world.bodies[..N_AGENTS] {
            let x = -w + 2.0 * w * uniform();
            let y = -w + 2.0 * w * uniform();
            body.pos = Vec2::new(x, y);
            body.vel = Vec2::zeros();
        }
        self.capture_steps = [0; N_ANIMALS];
        self.captured = [false; N_ANIMALS];
        self.poacher_caught = false;
    }

    fn step(&mut self, controls: &[Control], rewards: &mut [f64]) -> StepReport {
        self.world.step(controls);
        let poacher = self.pos(POACHER);
        let caught = (self.pos(RANGER) - poacher).norm() < CATCH_DISTANCE;
        self.poacher_caught |= caught;
        let mut captured_now = None;
        for (k, animal) in self.world.landmarks().iter().enumerate() {
            if (poacher - animal.pos).norm() < CAPTURE_DISTANCE {
                self.capture_steps[k] += 1;
            } else {
                self.capture_steps[k] = 0;
            }
            if self.capture_steps[k] >= CAPTURE_STEPS {
                self.captured[k] = true;
                captured_now.get_or_insert(k);
            }
        }
        let (event, reward) = match (caught, captured_now) {
            (true, _) => (Some(StepEvent::PoacherCaught), CATCH_REWARD),
            (false, Some(k)) => (Some(StepEvent::AnimalCaptured(k)), CAPTURE_REWARD),
            (false, None) => (None, [0.0; 3]),
        };
        rewards.copy_from_slice(&reward);
        StepReport {
            done: event.is_some(),
            event,
        }
    }

    fn observation(&self, agent: AgentId) -> Observation {
        Observation::RangerPoacherUav(self.observe_structured(agent))
    }

    fn shaping_terms(&self, weights: &ShapingWeights) -> Option<ShapingTerms> {
        Some(weights.terms(self))
    }

    fn scene(&self) -> Scene {
        let mut discs = Vec::with_capacity(self.world.bodies.len());
        for (i, b) in self.world.bodies.iter().enumerate() {
            let is_agent = i < N_AGENTS;
            discs.push(Disc {
                pos: [b.pos.x, b.pos.y],
                radius: b.size,
                color: b.color,
                alpha: if is_agent { 0.5 } else { 1.0 },
                sight: is_agent.then(|| self.sight[i]),
                progress: (!is_agent).then(|| {
                    let k = i - N_AGENTS;
                    f64::from(self.capture_steps[k]) / f64::from(CAPTURE_STEPS)
                }),
            });
        }
        Scene {
            discs,
            status: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encoded(g: &RangerPoacherUav, agent: AgentId) -> Vec<f32> {
        let mut out = vec![0.0; OBS_DIM];
        g.observation(agent).encode(&mut out);
        out.iter().map(|&v| v as f32).collect()
    }

    proptest::proptest! {
        // The symmetry is what makes replaying mirrored experience sound: the world moved
        // by a symmetry, and driven by the moved controls, is observed as the moved
        // observations, step after step (catches, captures and sight included).
        #[test]
        fn a_mirrored_world_is_observed_as_the_mirrored_observations(
            start in proptest::collection::vec(-0.9f64..0.9, 6),
            controls in proptest::collection::vec(-1.0f64..1.0, 6 * 12),
            which in 0usize..Symmetry::COUNT,
        ) {
            let s = Symmetry::from_index(which);
            let at = |k: usize| Vec2::new(start[2 * k], start[2 * k + 1]);
            let moved = |v: Vec2| {
                let [x, y] = s.apply([v.x, v.y]);
                Vec2::new(x, y)
            };
            let mut g = RangerPoacherUav::with_agents_at(at(0), at(1), at(2));
            let mut m = RangerPoacherUav::with_agents_at(moved(at(0)), moved(at(1)), moved(at(2)));
            let mut rewards = [[0.0; N_AGENTS]; 2];
            for step in controls.chunks_exact(6) {
                for a in 0..N_AGENTS {
                    let mut want = encoded(&g, AgentId(a));
                    (SPEC.mirror_observation)(s, &mut want);
                    let got = encoded(&m, AgentId(a));
                    for (k, (w, o)) in want.iter().zip(&got).enumerate() {
                        proptest::prop_assert!((w - o).abs() < 1e-5, "agent {a} value {k}: {w} vs {o}");
                    }
                }
                let u: Vec<Control> = step
                    .chunks_exact(2)
                    .map(|c| Control(Vec2::new(c[0], c[1])))
                    .collect();
                let mu: Vec<Control> = u.iter().map(|c| Control(moved(c.0))).collect();
                let r = g.step(&u, &mut rewards[0]);
                let mr = m.step(&mu, &mut rewards[1]);
                proptest::prop_assert_eq!(rewards[0], rewards[1]);
                proptest::prop_assert_eq!(r.event.is_some(), mr.event.is_some());
                if r.event.is_some() {
                    break;
                }
            }
        }
    }

    #[test]
    fn each_symmetry_moves_the_ring_of_animals_onto_itself() {
        for s in Symmetry::all() {
            for (k, a) in ANIMALS.iter().enumerate() {
                let [x, y] = s.apply(*a);
                let b = ANIMALS[mirrored_animal(s, k)];
                assert!(
                    (x - b[0]).abs() < 1e-12 && (y - b[1]).abs() < 1e-12,
                    "{s:?} {k}"
                );
            }
        }
    }

    #[test]
    fn the_stated_layout_counts_the_animals_and_values_there_are() {
        assert!(SPEC.obs_layout.contains(&format!("({N_ANIMALS} animals)")));
        assert_eq!(OBS_DIM, 4 + 7 * (N_AGENTS - 1) + 2 * N_ANIMALS);
    }
}
