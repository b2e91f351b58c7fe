//! The exported ONNX actors run in a Rust ONNX runtime (tract), without Python: for both
//! heads and both games, on seeded random observations in a batch, `control` equals the
//! policy's own deterministic action and `velocity` is it times the command speed.

use maddpg_learn::maddpg::{ActorHead, Algorithm, Config, Maddpg, Policy};
use maddpg_learn::onnx::{ModelInfo, actor_model};
use maddpg_world::GameName;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tract_onnx::prelude::*;

fn policies(game: GameName, head: ActorHead) -> Vec<Policy> {
    let config = Config {
        actor_head: head,
        batch_size: 4,
        buffer_capacity: 1000,
        max_episode_len: 25,
        ..Config::default()
    };
    let dims = game.obs_dims();
    let learner = Maddpg::new(dims, &vec![Algorithm::Maddpg; dims.len()], config, 11).unwrap();
    (0..dims.len())
        .map(|i| learner.policy(i).unwrap().clone())
        .collect()
}

#[test]
fn tract_runs_every_exported_actor_as_the_policy_acts() {
    const BATCH: usize = 64;
    let mut rng = ChaCha8Rng::seed_from_u64(12345);
    let mut worst: f32 = 0.0;
    for game in [GameName::RangerPoacherUav, GameName::Simple] {
        for head in [ActorHead::Gumbel, ActorHead::Tanh { noise_std: 0.1 }] {
            let world = game.build();
            for (agent, policy) in policies(game, head).iter_mut().enumerate() {
                let info = ModelInfo {
                    game,
                    agent,
                    command_speed: world.world().command_speed(agent),
                };
                let bytes = actor_model(policy, &info);
                let n = policy.obs_dim();
                let model = tract_onnx::onnx()
                    .model_for_read(&mut bytes.as_slice())
                    .unwrap()
                    .with_input_fact(0, f32::fact([BATCH, n]).into())
                    .unwrap()
                    .into_optimized()
                    .unwrap()
                    .into_runnable()
                    .unwrap();
                let obs: Vec<f32> = (0..BATCH * n)
                    .map(|_| rng.random_range(-2.0..2.0))
                    .collect();
                let input = tract_ndarray::Array2::from_shape_vec((BATCH, n), obs.clone()).unwrap();
                let out = model.run(tvec!(Tensor::from(input).into())).unwrap();
                let control = out[0].to_array_view::<f32>().unwrap();
                let velocity = out[1].to_array_view::<f32>().unwrap();
                assert_eq!(control.shape(), [BATCH, 2]);
                for k in 0..BATCH {
                    let action = policy
                        .act(&obs[k * n..(k + 1) * n], false, &mut rng)
                        .unwrap();
                    for (d, &u) in action.control().iter().enumerate() {
                        let diff = (control[[k, d]] - u).abs();
                        worst = worst.max(diff);
                        assert!(
                            diff <= 1e-5,
                            "{game} {head:?} agent {agent}: tract {} vs {u}",
                            control[[k, d]]
                        );
                        let v = control[[k, d]] * info.command_speed as f32;
                        assert!(
                            (velocity[[k, d]] - v).abs() <= 1e-6,
                            "velocity is control times speed"
                        );
                    }
                }
            }
        }
    }
    println!("largest difference between tract and the policy: {worst:e}");
}
