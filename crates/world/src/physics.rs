//! The particle physics of the Multi-Agent Particle Environment (`core.py`), step for step.
//!
//! Bodies are discs on a plane. Each step the force on every movable body is its
//! control plus soft contact forces from every colliding pair, then velocities are
//! damped, accelerated, clipped to the body's top speed, and positions move.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// A planar vector in world units (positions in m, velocities in m/s, forces in N).
pub type Vec2 = Vector2<f64>;

/// `angle` (radians) in (-pi, pi]: a heading, a turn taken the short way round.
pub fn wrap_angle(angle: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let a = angle.rem_euclid(TAU);
    if a > PI { a - TAU } else { a }
}

/// The force scale the original uses for a body without its own `accel`.
pub const DEFAULT_ACCEL: f64 = 5.0;

/// `logaddexp(0, v) = ln(1 + e^v)`, computed as numpy does so that large and small `v` stay exact.
#[inline]
pub fn softplus(v: f64) -> f64 {
    if v == 0.0 {
        std::f64::consts::LN_2
    } else if v < 0.0 {
        v.exp().ln_1p()
    } else {
        v + (-v).exp().ln_1p()
    }
}

/// The world constants of `core.World`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhysicsParams {
    /// Integration time step in seconds.
    pub dt: f64,
    /// Fraction of velocity lost per step.
    pub damping: f64,
    /// Stiffness of the soft contact.
    pub contact_force: f64,
    /// Softness length of the contact (the `k` of the penetration formula).
    pub contact_margin: f64,
}

impl Default for PhysicsParams {
    fn default() -> Self {
        Self {
            dt: 0.1,
            damping: 0.25,
            contact_force: 100.0,
            contact_margin: 1e-3,
        }
    }
}

/// One disc of the world: an agent or a landmark.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Body {
    /// The original's entity name (`"poacher"`, `"animal 3"`, ...).
    pub name: String,
    /// Position.
    pub pos: Vec2,
    /// Velocity.
    pub vel: Vec2,
    /// Radius.
    pub size: f64,
    /// Mass.
    pub mass: f64,
    /// Whether physics moves it (agents) or not (landmarks).
    pub movable: bool,
    /// Whether it takes part in contacts.
    pub collide: bool,
    /// Force per unit of control; `None` means [`DEFAULT_ACCEL`].
    pub accel: Option<f64>,
    /// Speed limit, if any.
    pub max_speed: Option<f64>,
    /// Colour for pictures, RGB in 0..1.
    pub color: [f32; 3],
}

impl Body {
    /// A body at rest at the origin with the original's entity defaults.
    pub fn new(name: impl Into<String>, movable: bool) -> Self {
        Self {
            name: name.into(),
            pos: Vec2::zeros(),
            vel: Vec2::zeros(),
            size: 0.05,
            mass: 1.0,
            movable,
            collide: true,
            accel: None,
            max_speed: None,
            color: [0.25, 0.25, 0.25],
        }
    }

    /// Force per unit of control, as `environment._set_action` scales it.
    pub fn sensitivity(&self) -> f64 {
        self.accel.unwrap_or(DEFAULT_ACCEL)
    }

    /// The speed, m/s, that a held full control (|u| = 1 on an axis) settles at:
    /// `accel * dt / (mass * damping)`, the fixed point of damping and force. The velocity
    /// command of a control `u` is `u` times this (see [`Control::to_velocity`]).
    pub fn command_speed(&self, params: &PhysicsParams) -> f64 {
        self.sensitivity() * params.dt / (self.mass * params.damping)
    }
}

/// An agent's planar control `u` in [-1, 1]^2, before scaling by the agent's `accel`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Control(pub Vec2);

impl Control {
    /// Values in a control: the plane's two axes (an actor's outputs, a transition's
    /// action per agent).
    pub const DIM: usize = 2;

    /// No control: the agent drifts.
    pub const ZERO: Control = Control(Vec2::new(0.0, 0.0));

    /// The original's map from a 5-way movement vector (no-op, +x, -x, +y, -y) to `u`.
    pub fn from_movement(a: &[f64; 5]) -> Self {
        Control(Vec2::new(a[1] - a[2], a[3] - a[4]))
    }

    /// A control with each component clamped into [-1, 1]; non-finite parts become 0.
    pub fn clamped(x: f64, y: f64) -> Self {
        let c = |v: f64| {
            if v.is_finite() {
                v.clamp(-1.0, 1.0)
            } else {
                0.0
            }
        };
        Control(Vec2::new(c(x), c(y)))
    }

    /// The velocity command, m/s in the world frame, that stands for this control: `u` times
    /// the agent's [`Body::command_speed`], i.e. the velocity the agent would settle at if the
    /// command were held (before any `max_speed` clip). The one map between `cmd_vel` and `u`.
    pub fn to_velocity(self, command_speed: f64) -> Vec2 {
        Vec2::new(self.0.x * command_speed, self.0.y * command_speed)
    }

    /// The inverse of [`Control::to_velocity`]: `v / command_speed`, clamped into [-1, 1]
    /// (a faster command is a full control; a non-finite one is no control).
    pub fn from_velocity(v: Vec2, command_speed: f64) -> Self {
        Self::clamped(v.x / command_speed, v.y / command_speed)
    }
}

/// Below this, `exp` underflows to exactly zero, so a contact contributes exactly nothing.
const SOFTPLUS_ZERO_BELOW: f64 = -746.0;

/// The bodies (agents first, then landmarks) and the constants that move them.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct World {
    /// Agents `0..n_agents`, then landmarks.
    pub bodies: Vec<Body>,
    /// How many of `bodies` are agents.
    pub n_agents: usize,
    /// World constants.
    pub params: PhysicsParams,
    /// Per-body force of the current step; kept to avoid allocating each step.
    #[serde(skip)]
    forces: Vec<Vec2>,
}

impl World {
    /// Body `i`'s [`Body::command_speed`] under this world's constants.
    pub fn command_speed(&self, i: usize) -> f64 {
        self.bodies[i].command_speed(&self.params)
    }

    /// A world of `agents` followed by `landmarks`.
    pub fn new(agents: Vec<Body>, landmarks: Vec<Body>, params: PhysicsParams) -> Self {
        let n_agents = agents.len();
        let mut bodies = agents;
        bodies.extend(landmarks);
        let forces = vec![Vec2::zeros(); bodies.len()];
        Self {
            bodies,
            n_agents,
            params,
            forces,
        }
    }

    /// The agents, in id order.
    pub fn agents(&self) -> &[Body] {
        &self.bodies[..self.n_agents]
    }

    /// The landmarks, in order.
    pub fn landmarks(&self) -> &[Body] {
        &self.bodies[self.n_agents..]
    }

    /// Advances the world by one `dt` with one control per agent (`core.World.step`).
    ///
    /// # Panics
    /// If `controls.len()` differs from the number of agents: the caller builds that slice.
    pub fn step(&mut self, controls: &[Control]) {
        assert_eq!(controls.len(), self.n_agents, "one control per agent");
        if self.forces.len() != self.bodies.len() {
            self.forces.resize(self.bodies.len(), Vec2::zeros());
        }
        for (i, f) in self.forces.iter_mut().enumerate() {
            *f = match controls.get(i) {
                Some(u) => u.0 * self.bodies[i].sensitivity(),
                None => Vec2::zeros(),
            };
        }
        self.add_contact_forces();
        self.integrate();
    }

    /// The force each agent's control produced this step (`agent.action.u` of the original).
    pub fn control_force(&self, agent: usize, control: Control) -> Vec2 {
        control.0 * self.bodies[agent].sensitivity()
    }

    fn add_contact_forces(&mut self) {
        let PhysicsParams {
            contact_force,
            contact_margin: k,
            ..
        } = self.params;
        let n = self.bodies.len();
        for a in 0..n {
            let (ba_pos, ba_size, ba_collide, ba_movable) = {
                let b = &self.bodies[a];
                (b.pos, b.size, b.collide, b.movable)
            };
            if !ba_collide {
                continue;
            }
            for b in a + 1..n {
                let bb = &self.bodies[b];
                if !bb.collide || !(ba_movable || bb.movable) {
                    continue;
                }
                let delta = ba_pos - bb.pos;
                let dist_min = ba_size + bb.size;
                let dist2 = delta.x * delta.x + delta.y * delta.y;
                // Far pairs: -(d - dmin)/k < -746 makes the penetration exactly 0.
                let far = dist_min - SOFTPLUS_ZERO_BELOW * k;
                if dist2 > far * far {
                    continue;
                }
                let dist = dist2.sqrt();
                let penetration = softplus(-(dist - dist_min) / k) * k;
                let force = Vec2::new(
                    contact_force * delta.x / dist * penetration,
                    contact_force * delta.y / dist * penetration,
                );
                if ba_movable {
                    self.forces[a] += force;
                }
                if bb.movable {
                    self.forces[b] -= force;
                }
            }
        }
    }

    fn integrate(&mut self) {
        let PhysicsParams { dt, damping, .. } = self.params;
        for (body, force) in self.bodies.iter_mut().zip(&self.forces) {
            if !body.movable {
                continue;
            }
            body.vel *= 1.0 - damping;
            body.vel += (force / body.mass) * dt;
            if let Some(max_speed) = body.max_speed {
                let speed = (body.vel.x * body.vel.x + body.vel.y * body.vel.y).sqrt();
                if speed > max_speed {
                    body.vel = body.vel / speed * max_speed;
                }
            }
            body.pos += body.vel * dt;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn softplus_matches_logaddexp_at_key_points() {
        assert_eq!(softplus(0.0), std::f64::consts::LN_2);
        assert!((softplus(1.0) - (1.0f64 + 1.0f64.exp()).ln()).abs() < 1e-15);
        assert!((softplus(-1.0) - (1.0f64 + (-1.0f64).exp()).ln()).abs() < 1e-15);
        assert_eq!(softplus(800.0), 800.0);
        assert_eq!(softplus(-800.0), 0.0);
        assert_eq!(softplus(SOFTPLUS_ZERO_BELOW), 0.0);
    }

    #[test]
    fn a_held_velocity_command_is_the_speed_the_agent_settles_at() {
        let mut agent = Body::new("a", true);
        agent.collide = false;
        agent.accel = Some(3.0);
        let params = PhysicsParams::default();
        let speed = agent.command_speed(&params);
        let u = Control(Vec2::new(0.5, -0.25));
        let v = u.to_velocity(speed);
        let mut world = World::new(vec![agent], vec![], params);
        for _ in 0..400 {
            world.step(&[u]);
        }
        let settled = world.bodies[0].vel;
        assert!((settled.x - v.x).abs() < 1e-9 && (settled.y - v.y).abs() < 1e-9);
        let back = Control::from_velocity(v, speed);
        assert!((back.0.x - 0.5).abs() < 1e-15 && (back.0.y + 0.25).abs() < 1e-15);
        assert_eq!(
            Control::from_velocity(Vec2::new(1e9, f64::NAN), speed),
            Control(Vec2::new(1.0, 0.0))
        );
    }

    #[test]
    fn damping_then_force_then_clip_then_move() {
        let mut agent = Body::new("a", true);
        agent.collide = false;
        agent.accel = Some(2.0);
        agent.max_speed = Some(0.5);
        agent.vel = Vec2::new(1.0, 0.0);
        let mut world = World::new(vec![agent], vec![], PhysicsParams::default());
        world.step(&[Control(Vec2::new(0.0, 1.0))]);
        // v = (0.75, 0) + (0, 2) * 0.1 = (0.75, 0.2), then clipped to speed 0.5.
        let v = Vec2::new(0.75, 0.2);
        let expect = v / v.norm() * 0.5;
        assert!((world.bodies[0].vel - expect).norm() < 1e-15);
        assert!((world.bodies[0].pos - expect * 0.1).norm() < 1e-15);
    }

    #[test]
    fn contact_pushes_overlapping_agents_apart_equally() {
        let mut a = Body::new("a", true);
        let mut b = Body::new("b", true);
        a.pos = Vec2::new(-0.04, 0.0);
        b.pos = Vec2::new(0.04, 0.0);
        let mut world = World::new(vec![a, b], vec![], PhysicsParams::default());
        world.step(&[Control::ZERO, Control::ZERO]);
        let (va, vb) = (world.bodies[0].vel, world.bodies[1].vel);
        assert!(va.x < 0.0 && vb.x > 0.0);
        assert_eq!(va.x, -vb.x);
        // Penetration 0.02 with k = 1e-3: softplus(20) * 1e-3 * 100 * dt.
        let expect = 100.0 * softplus(20.0) * 1e-3 * 0.1;
        assert!((vb.x - expect).abs() < 1e-12);
    }

    #[test]
    fn landmarks_never_move() {
        let agent = Body::new("a", true);
        let mut lm = Body::new("l", false);
        lm.pos = Vec2::new(0.05, 0.0);
        let mut world = World::new(vec![agent], vec![lm], PhysicsParams::default());
        for _ in 0..10 {
            world.step(&[Control(Vec2::new(1.0, 0.0))]);
        }
        assert_eq!(world.landmarks()[0].pos, Vec2::new(0.05, 0.0));
        assert_eq!(world.landmarks()[0].vel, Vec2::zeros());
    }
}
