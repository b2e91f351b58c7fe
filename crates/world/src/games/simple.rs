//! `simple`: one agent, one landmark, reward the negative squared distance.

use serde::{Deserialize, Serialize};

use crate::game::{
    AgentId, Game, GameName, GameObservation, GameSpec, Observation, StepReport, TrainingDefaults,
};
use crate::physics::{Body, Control, PhysicsParams, Vec2, World};
use crate::policy::ScriptedSeeker;
use crate::render::{Disc, Scene};

/// Observation length: own velocity (2) and landmark position relative to the agent (2).
pub const OBS_DIM: usize = 4;

/// What the rest of the workspace knows of `simple`.
pub static SPEC: GameSpec = GameSpec {
    name: "simple",
    agent_names: &["agent_0"],
    original_names: &["agent 0"],
    obs_dims: &[OBS_DIM],
    obs_layout: "own velocity x, y (m/s); the landmark's position relative to own x, y (m); world frame",
    num_adversaries: 0,
    same_reward_as: &[None],
    ends_early: false,
    defaults: TrainingDefaults {
        episodes: 5000,
        max_episode_len: 25,
        save_rate: 1000,
    },
    build: || Box::new(Simple::new()),
    scripted: |_| Box::new(ScriptedSeeker),
    // Both halves of the observation are vectors; the reset is uniform on [-1, 1]^2.
    mirror_observation: |s, obs| obs.chunks_exact_mut(2).for_each(|v| s.apply_in_place(v)),
};

/// What the agent of `simple` perceives.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimpleObservation {
    /// Own velocity.
    pub vel: Vec2,
    /// Own position (not part of the network input; kept for displays and messages).
    pub pos: Vec2,
    /// The landmark's absolute position.
    pub landmark: Vec2,
}

impl GameObservation for SimpleObservation {
    fn encoded_len(&self) -> usize {
        OBS_DIM
    }

    /// Writes `[v, p_landmark - p_agent]`.
    fn encode(&self, out: &mut [f64]) {
        assert_eq!(out.len(), OBS_DIM, "simple observation has 4 values");
        let rel = self.landmark - self.pos;
        out.copy_from_slice(&[self.vel.x, self.vel.y, rel.x, rel.y]);
    }
}

/// The `simple` scenario.
#[derive(Clone, Debug)]
pub struct Simple {
    world: World,
}

impl Default for Simple {
    fn default() -> Self {
        Self::new()
    }
}

impl Simple {
    /// The world of `simple.py`: a grey agent and a red landmark, neither colliding.
    pub fn new() -> Self {
        let mut agent = Body::new(SPEC.original_names[0], true);
        agent.collide = false;
        agent.color = [0.25, 0.25, 0.25];
        let mut landmark = Body::new("landmark 0", false);
        landmark.collide = false;
        landmark.color = [0.75, 0.25, 0.25];
        Self {
            world: World::new(vec![agent], vec![landmark], PhysicsParams::default()),
        }
    }

    /// Distance from the agent to the landmark (the game's figure of merit).
    pub fn distance(&self) -> f64 {
        (self.world.bodies[0].pos - self.world.bodies[1].pos).norm()
    }
}

impl Game for Simple {
    fn name(&self) -> GameName {
        GameName::Simple
    }

    fn world(&self) -> &World {
        &self.world
    }

    fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    fn reset(&mut self, uniform: &mut dyn FnMut() -> f64) {
        for body in &mut self.world.bodies {
            let x = -1.0 + 2.0 * uniform();
            let y = -1.0 + 2.0 * uniform();
            body.pos = Vec2::new(x, y);
            body.vel = Vec2::zeros();
        }
    }

    fn step(&mut self, controls: &[Control], rewards: &mut [f64]) -> StepReport {
        self.world.step(controls);
        let d = self.world.bodies[0].pos - self.world.bodies[1].pos;
        rewards[0] = -(d.x * d.x + d.y * d.y);
        StepReport {
            done: false,
            event: None,
        }
    }

    fn observation(&self, agent: AgentId) -> Observation {
        assert_eq!(agent.0, 0, "simple has one agent");
        Observation::Simple(SimpleObservation {
            vel: self.world.bodies[0].vel,
            pos: self.world.bodies[0].pos,
            landmark: self.world.bodies[1].pos,
        })
    }

    fn final_distance(&self) -> Option<f64> {
        Some(self.distance())
    }

    fn scene(&self) -> Scene {
        let discs = self
            .world
            .bodies
            .iter()
            .map(|b| Disc {
                pos: [b.pos.x, b.pos.y],
                radius: b.size,
                color: b.color,
                alpha: if b.movable { 0.5 } else { 1.0 },
                sight: None,
                progress: None,
            })
            .collect();
        Scene {
            discs,
            status: None,
        }
    }
}
