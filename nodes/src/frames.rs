//! The simulator's frames (REP 105), without DDS: each agent's `odom` and `base_link`
//! frame under its namespace, the static `world -> <agent>/odom` transforms, the
//! `<agent>/odom -> <agent>/base_link` transform and odometry of a body, and commands
//! given in `base_link` turned into the world frame.
//!
//! A particle has no orientation of its own, so `base_link`'s x axis is the heading of
//! its velocity ([`Heading`]): the transform shows where the agent is going, odometry's
//! twist in `base_link` is `(speed, 0)` with the turn rate about z, as a wheeled robot's
//! is, and the physics (golden-exact) gains no state the game does not have.

use maddpg_msgs::builtin_interfaces::Time;
use maddpg_msgs::geometry_msgs::{Point, Quaternion, Transform, TransformStamped, Twist, Vector3};
use maddpg_msgs::nav_msgs::Odometry;
use maddpg_msgs::std_msgs::Header;
use maddpg_world::{Vec2, wrap_angle};

/// Below this speed (m/s) an agent keeps the heading it had: a body at rest points nowhere.
pub const HEADING_MIN_SPEED: f64 = 1e-3;

/// The names of the frames of one simulator: `world`, and per agent `<prefix><agent>/odom`
/// and `<prefix><agent>/base_link`, the prefix being the node's namespace without its
/// leading slash (`s2/` for a simulator in `/s2`), as tf2 frame ids carry no slash first.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frames {
    /// The fixed frame every agent's `odom` hangs from.
    pub world: String,
    prefix: String,
    odom: String,
    base: String,
}

impl Frames {
    /// The frames of a simulator in `namespace` (`/`, `/s2`), with the given frame names.
    pub fn new(namespace: &str, world: &str, odom: &str, base: &str) -> Self {
        let ns = namespace.trim_matches('/');
        let prefix = if ns.is_empty() {
            String::new()
        } else {
            format!("{ns}/")
        };
        Self {
            world: world.to_string(),
            prefix,
            odom: odom.to_string(),
            base: base.to_string(),
        }
    }

    /// `agent`'s odometry frame, e.g. `poacher/odom` or `s2/poacher/odom`.
    pub fn odom(&self, agent: &str) -> String {
        format!("{}{agent}/{}", self.prefix, self.odom)
    }

    /// `agent`'s body frame, e.g. `poacher/base_link` or `s2/poacher/base_link`.
    pub fn base_link(&self, agent: &str) -> String {
        format!("{}{agent}/{}", self.prefix, self.base)
    }

    /// The static `world -> <agent>/odom` transform: the identity, since every episode
    /// places its bodies in the world frame (an `odom` at each episode's start would not
    /// be static).
    pub fn world_to_odom(&self, agent: &str, stamp: Time) -> TransformStamped {
        TransformStamped {
            header: Header {
                stamp,
                frame_id: self.world.clone(),
            },
            child_frame_id: self.odom(agent),
            transform: Transform::default(),
        }
    }

    /// `<agent>/odom -> <agent>/base_link` for a body at `pos` with `heading`.
    pub fn odom_to_base(
        &self,
        agent: &str,
        stamp: Time,
        pos: Vec2,
        heading: &Heading,
    ) -> TransformStamped {
        TransformStamped {
            header: Header {
                stamp,
                frame_id: self.odom(agent),
            },
            child_frame_id: self.base_link(agent),
            transform: Transform {
                translation: Vector3::planar(pos.x, pos.y),
                rotation: Quaternion::from_yaw(heading.yaw()),
            },
        }
    }

    /// The odometry of a body at `pos` moving at `vel` (world frame) with `heading`: the
    /// pose in `<agent>/odom` (the transform's), the twist in `<agent>/base_link`.
    pub fn odometry(
        &self,
        agent: &str,
        stamp: Time,
        pos: Vec2,
        vel: Vec2,
        heading: &Heading,
    ) -> Odometry {
        let mut odom = Odometry {
            header: Header {
                stamp,
                frame_id: self.odom(agent),
            },
            child_frame_id: self.base_link(agent),
            ..Default::default()
        };
        odom.pose.pose.position = Point::planar(pos.x, pos.y);
        odom.pose.pose.orientation = Quaternion::from_yaw(heading.yaw());
        let v = heading.to_base(vel);
        odom.twist.twist.linear = Vector3::planar(v.x, v.y);
        odom.twist.twist.angular.z = heading.turn_rate();
        odom
    }
}

/// Where an agent's `base_link` points: the heading of its velocity, kept while it is
/// slower than [`HEADING_MIN_SPEED`], along the world's x at each episode's start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heading {
    yaw: f64,
    /// Radians turned in the last step.
    turned: f64,
    /// The world's step, s.
    dt: f64,
}

impl Heading {
    /// Along the world's x axis, not turning, in a world stepping `dt` seconds.
    pub fn new(dt: f64) -> Self {
        Self {
            yaw: 0.0,
            turned: 0.0,
            dt,
        }
    }

    /// Along the world's x axis, not turning (an episode's start).
    pub fn reset(&mut self) {
        *self = Self::new(self.dt);
    }

    /// Follows a step that left the body moving at `vel` (world frame).
    pub fn follow(&mut self, vel: Vec2) {
        if vel.x.hypot(vel.y) < HEADING_MIN_SPEED {
            self.turned = 0.0;
            return;
        }
        let yaw = vel.y.atan2(vel.x);
        self.turned = wrap_angle(yaw - self.yaw);
        self.yaw = yaw;
    }

    /// The heading about z, radians in (-pi, pi] from the world's x axis.
    pub fn yaw(&self) -> f64 {
        self.yaw
    }

    /// How fast it turned in the last step, rad/s.
    pub fn turn_rate(&self) -> f64 {
        self.turned / self.dt
    }

    /// A world-frame vector in `base_link`.
    pub fn to_base(&self, v: Vec2) -> Vec2 {
        rotate(v, -self.yaw)
    }

    /// The world-frame velocity a command in `base_link` asks for this step: its linear
    /// x/y turned by the heading plus the step's share of its angular z (w dt). The body
    /// takes a quarter of the way to a command each step (the world's damping), so its
    /// heading turns at about w / 4: angular z steers, it does not set the turn rate.
    pub fn command_to_world(&self, twist: &Twist) -> Vec2 {
        let turn = if twist.angular.z.is_finite() {
            twist.angular.z * self.dt
        } else {
            0.0
        };
        rotate(Vec2::new(twist.linear.x, twist.linear.y), self.yaw + turn)
    }
}

/// `v` turned by `angle` radians.
pub(crate) fn rotate(v: Vec2, angle: f64) -> Vec2 {
    let (s, c) = angle.sin_cos();
    Vec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn frames_follow_the_namespace_without_a_leading_slash() {
        let root = Frames::new("/", "world", "odom", "base_link");
        assert_eq!(root.odom("poacher"), "poacher/odom");
        assert_eq!(root.base_link("poacher"), "poacher/base_link");
        let s2 = Frames::new("/s2", "world", "odom", "base_link");
        assert_eq!(s2.base_link("poacher"), "s2/poacher/base_link");
        assert_eq!(s2.odom("uav"), "s2/uav/odom");
        let deep = Frames::new("/a/b/", "map", "odom", "base_footprint");
        assert_eq!(deep.base_link("ranger"), "a/b/ranger/base_footprint");
        let t = deep.world_to_odom("ranger", Time::default());
        assert_eq!(t.header.frame_id, "map");
        assert_eq!(t.child_frame_id, "a/b/ranger/odom");
        assert_eq!(t.transform.rotation, Quaternion::default());
    }

    #[test]
    fn the_heading_follows_the_velocity_and_holds_at_rest() {
        let mut h = Heading::new(0.1);
        assert_eq!(h.yaw(), 0.0);
        h.follow(Vec2::new(0.0, 2.0));
        assert!(close(h.yaw(), std::f64::consts::FRAC_PI_2));
        assert!(close(h.turn_rate(), std::f64::consts::FRAC_PI_2 / 0.1));
        h.follow(Vec2::new(0.0, 1e-4));
        assert!(close(h.yaw(), std::f64::consts::FRAC_PI_2));
        assert_eq!(h.turn_rate(), 0.0);
        // Across the -x axis the turn is the short way round.
        h.follow(Vec2::new(-1.0, 0.01));
        h.follow(Vec2::new(-1.0, -0.01));
        assert!(
            h.turn_rate() > 0.0 && h.turn_rate() < 1.0,
            "{}",
            h.turn_rate()
        );
        h.reset();
        assert_eq!(h, Heading::new(0.1));
    }

    #[test]
    fn odometry_and_its_transform_agree_and_the_twist_is_in_base_link() {
        let f = Frames::new("/", "world", "odom", "base_link");
        let mut h = Heading::new(0.1);
        let (pos, vel) = (Vec2::new(0.3, -0.2), Vec2::new(-0.5, 0.5));
        h.follow(vel);
        let stamp = Time::from_nanos(700_000_000);
        let odom = f.odometry("uav", stamp, pos, vel, &h);
        let tf = f.odom_to_base("uav", stamp, pos, &h);
        assert_eq!(odom.header, tf.header);
        assert_eq!(odom.child_frame_id, tf.child_frame_id);
        assert_eq!(odom.pose.pose.position.x, tf.transform.translation.x);
        assert_eq!(odom.pose.pose.orientation, tf.transform.rotation);
        assert!(close(
            odom.pose.pose.orientation.yaw(),
            0.75 * std::f64::consts::PI
        ));
        // Moving along its own x axis at its speed.
        assert!(close(odom.twist.twist.linear.x, 0.5f64.hypot(0.5)));
        assert!(odom.twist.twist.linear.y.abs() < 1e-12);
    }

    #[test]
    fn a_base_link_command_turns_with_the_heading_and_its_turn_rate() {
        let mut h = Heading::new(0.1);
        h.follow(Vec2::new(0.0, 1.0));
        let mut forward = Twist::default();
        forward.linear.x = 0.4;
        let v = h.command_to_world(&forward);
        assert!(close(v.x, 0.0) && close(v.y, 0.4), "{v:?}");
        let mut turning = forward;
        turning.angular.z = std::f64::consts::FRAC_PI_2 / 0.1;
        let v = h.command_to_world(&turning);
        assert!(close(v.x, -0.4) && close(v.y, 0.0), "{v:?}");
        turning.angular.z = f64::NAN;
        assert!(close(h.command_to_world(&turning).y, 0.4));
    }
}
