//! How far the scripted baselines are from what the game allows: a hand-written team and
//! poacher that play the same observations better, on the evaluation's episodes (seed
//! 12345). Issue 19's goals ask a learned team or poacher to beat the baselines; these
//! show how much better than the baselines a policy can be.
//!
//! `cargo run --release -p maddpg-world --example script_bounds [EPISODES]`

use maddpg_world::episode::{Ending, Env};
use maddpg_world::game::{AgentId, GameName, Observation};
use maddpg_world::physics::{Control, Vec2};
use maddpg_world::play::play_episode;
use maddpg_world::policy::{BuiltinPolicy, Policy, ScriptedUav, steer, steer_with};

/// The team's alternative: while the poacher is unseen the ranger waits at the centre (no
/// animal is more than 0.7 away) and the UAV circles at `radius`, aiming `lead` radians
/// ahead; once seen, both chase as the baselines do.
struct Guard {
    uav: bool,
    radius: f64,
    lead: f64,
}

impl Policy for Guard {
    fn act(&mut self, obs: &Observation) -> Control {
        let Observation::RangerPoacherUav(o) = obs else {
            return Control::ZERO;
        };
        match (o.poacher(), self.uav) {
            (Some(p), false) => steer(o.pos, o.vel, p.pos + p.vel * 0.1),
            (Some(p), true) => {
                let away = o.pos - p.pos;
                let offset = away / away.norm().max(1e-9) * ScriptedUav::SHADOW_DISTANCE;
                steer(o.pos, o.vel, p.pos + offset)
            }
            (None, false) => steer(o.pos, o.vel, Vec2::new(0.0, 0.0)),
            (None, true) => {
                let angle = o.pos.y.atan2(o.pos.x) + self.lead;
                steer(
                    o.pos,
                    o.vel,
                    Vec2::new(angle.cos(), angle.sin()) * self.radius,
                )
            }
        }
    }
}

/// The poacher's alternative: the baseline's walk to the nearest animal, with `gain` and
/// `damping` for its steering (the baseline's are 6 and 4).
struct Poacher {
    gain: f64,
    damping: f64,
}

impl Policy for Poacher {
    fn act(&mut self, obs: &Observation) -> Control {
        let Observation::RangerPoacherUav(o) = obs else {
            return Control::ZERO;
        };
        let d = |a: &Vec2| (a - o.pos).norm_squared();
        let nearest = o
            .animals
            .iter()
            .min_by(|a, b| d(a).total_cmp(&d(b)))
            .copied()
            .unwrap_or(o.pos);
        steer_with(o.pos, o.vel, nearest, self.gain, self.damping)
    }
}

/// Shares of `episodes` evaluation episodes that end caught and captured.
fn play(mut policies: Vec<Box<dyn Policy>>, episodes: usize) -> (f64, f64) {
    let mut env = Env::new(GameName::RangerPoacherUav, 12345, 50);
    let (mut caught, mut captured) = (0, 0);
    for _ in 0..episodes {
        match play_episode(&mut env, &mut policies, |_, _| {}).ending {
            Ending::PoacherCaught { .. } => caught += 1,
            Ending::AnimalCaptured { .. } => captured += 1,
            Ending::TimeOut { .. } => {}
        }
    }
    let n = episodes as f64;
    (f64::from(caught) / n, f64::from(captured) / n)
}

fn main() {
    let episodes = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(2000);
    let game = GameName::RangerPoacherUav;
    let baseline = |agent| BuiltinPolicy::Scripted.build(game, AgentId(agent), 0);
    let (caught, captured) = play(vec![baseline(0), baseline(1), baseline(2)], episodes);
    println!(
        "{episodes} episodes, seed 12345\nbaselines: caught {caught:.3}, captured {captured:.3}, team return {:.2}",
        caught - 5.0 * captured
    );
    for (radius, lead) in [(0.4, 0.6), (0.4, 1.0), (0.45, 0.6), (0.35, 0.6)] {
        let guard = |uav| Box::new(Guard { uav, radius, lead }) as Box<dyn Policy>;
        let (caught, captured) = play(vec![baseline(0), guard(false), guard(true)], episodes);
        println!(
            "guard team (UAV circle {radius}, lead {lead}) vs scripted poacher: caught {caught:.3}, captured {captured:.3}, team return {:.2}",
            caught - 5.0 * captured
        );
    }
    for (gain, damping) in [(10.0, 2.0), (10.0, 4.0), (6.0, 2.0)] {
        let poacher = Box::new(Poacher { gain, damping }) as Box<dyn Policy>;
        let (_, captured) = play(vec![poacher, baseline(1), baseline(2)], episodes);
        println!(
            "poacher steering gain {gain}, damping {damping} vs scripted team: captured {captured:.3}"
        );
    }
}
