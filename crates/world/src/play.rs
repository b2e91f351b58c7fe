//! Playing whole episodes with a policy per agent: the one loop that evaluation,
//! pictures and tests share.

use std::path::Path;

use crate::episode::{Ending, Env, EpisodeOutcome};
use crate::game::{AgentId, Game};
use crate::physics::Control;
use crate::policy::Policy;
use crate::render::{Camera, GifRecorder, Outcome, RenderError, Scene, SceneStatus};

/// The seed of agent `agent`'s policy in an evaluation of episodes of seed `seed`:
/// evaluations and validations seed them alike, so they play the same episodes alike.
pub fn policy_seed(seed: u64, agent: AgentId) -> u64 {
    seed.wrapping_add(1 + agent.0 as u64)
}

/// Plays the current episode of `env` to its end and starts the next one.
///
/// `on_state` sees the game after the reset and after every step (the final state
/// included), e.g. to draw frames. Each policy is reset first.
///
/// # Panics
/// If `policies.len()` differs from the number of agents.
pub fn play_episode(
    env: &mut Env,
    policies: &mut [Box<dyn Policy>],
    mut on_state: impl FnMut(&dyn Game, u32),
) -> EpisodeOutcome {
    assert_eq!(policies.len(), env.n_agents(), "one policy per agent");
    policies.iter_mut().for_each(|p| p.reset());
    let mut controls = vec![Control::ZERO; policies.len()];
    on_state(env.game(), 0);
    loop {
        for (i, (c, p)) in controls.iter_mut().zip(policies.iter_mut()).enumerate() {
            *c = p.act(&env.game().observation(AgentId(i)));
        }
        let result = env.step(&controls);
        let outcome = result.outcome;
        on_state(env.game(), env.step_in_episode());
        if let Some(outcome) = outcome {
            env.reset();
            return outcome;
        }
    }
}

/// Plays `episodes` episodes and writes them, one frame per state, as an animated GIF.
pub fn record_gif(
    env: &mut Env,
    policies: &mut [Box<dyn Policy>],
    episodes: usize,
    path: &Path,
    camera: Camera,
    frame_delay_cs: u16,
) -> Result<Vec<EpisodeOutcome>, RenderError> {
    // Checked before the file is created, so a refused call leaves nothing behind.
    if episodes == 0 {
        return Err(RenderError::Empty { what: "episodes" });
    }
    let mut gif = GifRecorder::new(path, camera, frame_delay_cs)?;
    let max_steps = env.max_episode_len() as usize;
    let mut outcomes = Vec::with_capacity(episodes);
    let mut scenes: Vec<Scene> = Vec::with_capacity(max_steps + 1);
    for _ in 0..episodes {
        scenes.clear();
        let outcome = play_episode(env, policies, |game, t| {
            let mut scene = game.scene();
            scene.status = Some(SceneStatus {
                step: t as usize,
                max_steps,
                outcome: None,
            });
            scenes.push(scene);
        });
        if let Some(status) = scenes.last_mut().and_then(|s| s.status.as_mut()) {
            status.outcome = match outcome.ending {
                Ending::PoacherCaught { .. } => Some(Outcome::Caught),
                Ending::AnimalCaptured { .. } => Some(Outcome::Captured),
                Ending::TimeOut { .. } => None,
            };
        }
        for scene in &scenes {
            gif.add(scene)?;
        }
        outcomes.push(outcome);
    }
    gif.finish()?;
    Ok(outcomes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::Ending;
    use crate::game::GameName;
    use crate::policy::BuiltinPolicy;

    #[test]
    fn a_gif_of_nothing_is_refused_and_no_file_is_made() {
        let path = std::env::temp_dir().join(format!("empty-{}.gif", std::process::id()));
        let mut pols: Vec<Box<dyn Policy>> = (0..3)
            .map(|i| BuiltinPolicy::Idle.build(GameName::RangerPoacherUav, AgentId(i), 0))
            .collect();
        let mut env = Env::new(GameName::RangerPoacherUav, 1, 7);
        let e = record_gif(&mut env, &mut pols, 0, &path, Camera::default(), 10);
        assert!(matches!(e, Err(RenderError::Empty { what: "episodes" })));
        assert!(!path.exists());
    }

    #[test]
    fn plays_to_the_time_limit_and_sees_every_state() {
        let mut env = Env::new(GameName::RangerPoacherUav, 1, 7);
        let mut pols: Vec<Box<dyn Policy>> = (0..3)
            .map(|i| BuiltinPolicy::Idle.build(GameName::RangerPoacherUav, AgentId(i), 0))
            .collect();
        let mut seen = Vec::new();
        let o = play_episode(&mut env, &mut pols, |_, t| seen.push(t));
        assert_eq!(o.ending, Ending::TimeOut { steps: 7 });
        assert_eq!(seen, (0..=7).collect::<Vec<_>>());
        assert_eq!(env.episode(), 1);
        assert_eq!(o.returns, vec![0.0; 3]);
    }
}
