//! A policy node's observation built from the standard messages a robot stack already
//! publishes, instead of `maddpg_msgs/AgentObservation`: every agent's `nav_msgs/Odometry`
//! (pose, and twist in its `base_link`, as our simulator and REP 105 give them) and the
//! animals as a `geometry_msgs/PoseArray`. Who sees whom is the game's own rule (the
//! agents' sight radii), through [`GameName::observation_at`]: this module only reads
//! messages.

use maddpg_msgs::geometry_msgs::PoseArray;
use maddpg_msgs::nav_msgs::Odometry;
use maddpg_msgs::std_msgs::Header;
use maddpg_world::{AgentId, GameName, Observation, Vec2};

use crate::dds::{NodeError, RosNode, Subscription, Waiter, qos};

/// An odometry message's position and its velocity in the world frame: the twist is in
/// the child frame (`base_link`), turned by the pose's heading.
pub fn world_state(odom: &Odometry) -> (Vec2, Vec2) {
    let p = &odom.pose.pose.position;
    let v = &odom.twist.twist.linear;
    let yaw = odom.pose.pose.orientation.yaw();
    (
        Vec2::new(p.x, p.y),
        crate::frames::rotate(Vec2::new(v.x, v.y), yaw),
    )
}

/// The observation of `agent` in `game` from every agent's latest odometry (in id order)
/// and the animals' poses, with the header of the agent's own odometry (what its answer
/// is stamped with); `None` when the counts do not fit the game.
pub fn observation_from(
    game: GameName,
    agent: usize,
    odometry: &[Odometry],
    animals: &PoseArray,
) -> Option<(Header, Observation)> {
    let agents: Vec<(Vec2, Vec2)> = odometry.iter().map(world_state).collect();
    let landmarks: Vec<Vec2> = animals
        .poses
        .iter()
        .map(|p| Vec2::new(p.position.x, p.position.y))
        .collect();
    let obs = game.observation_at(&agents, &landmarks, AgentId(agent))?;
    Some((odometry.get(agent)?.header.clone(), obs))
}

/// The subscriptions and the latest message of each.
pub struct StandardInputs {
    game: GameName,
    agent: usize,
    odometry: Vec<Subscription<Odometry>>,
    animals: Subscription<PoseArray>,
    latest: Vec<Option<Odometry>>,
    latest_animals: Option<PoseArray>,
    topics: Vec<String>,
    animals_topic: String,
    /// The game's landmarks (animals): what the poses must count.
    landmarks: usize,
}

impl StandardInputs {
    /// Subscribes to `topics` (every agent's odometry, in id order; the policy node's
    /// `setup` checked their count) and `animals_topic`, waking `waiter` from `token` on.
    pub fn open(
        node: &RosNode,
        game: GameName,
        agent: usize,
        topics: &[String],
        animals_topic: &str,
        waiter: &Waiter,
        token: usize,
    ) -> Result<Self, NodeError> {
        let mut odometry = Vec::with_capacity(topics.len());
        for (k, t) in topics.iter().enumerate() {
            let mut sub = node.subscription(t, qos::best_effort(10))?;
            waiter.register(&mut sub, token + k)?;
            odometry.push(sub);
        }
        let mut animals = node.subscription(animals_topic, qos::best_effort(10))?;
        waiter.register(&mut animals, token + topics.len())?;
        let world = game.build();
        Ok(Self {
            game,
            agent,
            latest: vec![None; odometry.len()],
            odometry,
            animals,
            latest_animals: None,
            topics: topics.to_vec(),
            animals_topic: animals_topic.to_string(),
            landmarks: world.world().landmarks().len(),
        })
    }

    /// What keeps the node from an observation, if anything: topics not heard yet, or
    /// poses that do not count the game's animals.
    pub fn missing(&self) -> Option<String> {
        let mut not_heard: Vec<&str> = self
            .topics
            .iter()
            .zip(&self.latest)
            .filter(|(_, m)| m.is_none())
            .map(|(t, _)| t.as_str())
            .collect();
        match &self.latest_animals {
            None => not_heard.push(&self.animals_topic),
            Some(a) if a.poses.len() != self.landmarks => {
                return Some(format!(
                    "{} poses on {}; {} has {} animals",
                    a.poses.len(),
                    self.animals_topic,
                    self.game,
                    self.landmarks
                ));
            }
            Some(_) => {}
        }
        (!not_heard.is_empty()).then(|| format!("nothing yet on {}", not_heard.join(", ")))
    }

    /// Takes every waiting message, keeping the newest of each topic.
    pub fn take(&mut self) {
        for (k, sub) in self.odometry.iter().enumerate() {
            while let Ok(Some((m, _))) = sub.take() {
                self.latest[k] = Some(m);
            }
        }
        while let Ok(Some((m, _))) = self.animals.take() {
            self.latest_animals = Some(m);
        }
    }

    /// The observation now, once every agent's odometry and the animals have come.
    pub fn observation(&self) -> Option<(Header, Observation)> {
        let odometry: Option<Vec<Odometry>> = self.latest.iter().cloned().collect();
        observation_from(
            self.game,
            self.agent,
            &odometry?,
            self.latest_animals.as_ref()?,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::{Frames, Heading};
    use maddpg_msgs::builtin_interfaces::Time;
    use maddpg_msgs::geometry_msgs::{Point, Pose};
    use maddpg_world::{Control, Env};

    #[test]
    fn our_odometry_and_poses_give_the_games_observation() {
        let mut env = Env::new(GameName::RangerPoacherUav, 5, 50);
        for _ in 0..9 {
            env.step(&[Control(Vec2::new(0.3, -0.8)); 3]);
        }
        let world = env.game().world();
        let frames = Frames::new("/", "world", "odom", "base_link");
        let odometry: Vec<Odometry> = (0..3)
            .map(|i| {
                let b = &world.bodies[i];
                let mut h = Heading::new(0.1);
                h.follow(b.vel);
                frames.odometry("a", Time::from_nanos(900_000_000), b.pos, b.vel, &h)
            })
            .collect();
        let animals = PoseArray {
            header: Header::default(),
            poses: world
                .landmarks()
                .iter()
                .map(|b| Pose {
                    position: Point::planar(b.pos.x, b.pos.y),
                    ..Default::default()
                })
                .collect(),
        };
        for agent in 0..3 {
            let (header, obs) =
                observation_from(GameName::RangerPoacherUav, agent, &odometry, &animals).unwrap();
            assert_eq!(header.stamp, Time::from_nanos(900_000_000));
            let want = env.game().observation(AgentId(agent)).to_vec();
            let got = obs.to_vec();
            let worst = want
                .iter()
                .zip(&got)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-12, "agent {agent}: {worst}");
        }
        assert!(observation_from(GameName::Simple, 0, &odometry, &animals).is_none());
    }
}
