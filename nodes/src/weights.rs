//! Between [`PolicyWeights`] messages and the learner's actor: what the trainer sends and
//! what a policy node rebuilds, with nothing lost on the way.

use maddpg_learn::policy_file::head_name;
use maddpg_learn::{ActorHead, CriticAction, Mlp, Policy};
use maddpg_msgs::PolicyWeights;

/// The message carrying `policy`, agent `agent_id` (`agent_name`) at `version`.
pub fn weights_message(
    agent_id: usize,
    agent_name: &str,
    version: u64,
    train_step: u64,
    policy: &Policy,
) -> PolicyWeights {
    let net = policy.network();
    PolicyWeights {
        agent_id: agent_id as u8,
        agent_name: agent_name.to_string(),
        version,
        train_step,
        layer_sizes: net.sizes().iter().map(|&s| s as u32).collect(),
        actor_head: head_name(policy.head()).to_string(),
        params: net.params().to_vec(),
    }
}

/// The actor a message describes; `tanh_noise_std` is the exploration of a `tanh` head
/// (the message carries only the network). The error says what is wrong with the message.
pub fn policy_from_message(msg: &PolicyWeights, tanh_noise_std: f32) -> Result<Policy, String> {
    msg.validate().map_err(|e| e.to_string())?;
    let sizes: Vec<usize> = msg.layer_sizes.iter().map(|&s| s as usize).collect();
    let mut net = Mlp::zeros(&sizes).map_err(|e| e.to_string())?;
    net.params_mut().copy_from_slice(&msg.params);
    let head = match msg.actor_head.as_str() {
        "tanh" => ActorHead::Tanh {
            noise_std: tanh_noise_std,
        },
        _ => ActorHead::Gumbel,
    };
    Policy::from_network(net, head, CriticAction::Control).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn an_actor_survives_the_message_exactly() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let policy = Policy::new(
            34,
            &[64, 64],
            ActorHead::Gumbel,
            CriticAction::Control,
            &mut rng,
        )
        .unwrap();
        let msg = weights_message(1, "ranger", 7, 700, &policy);
        assert_eq!(msg.layer_sizes, [34, 64, 64, 5]);
        let back = policy_from_message(&msg, 0.1).unwrap();
        assert_eq!(back.network(), policy.network());
        let mut bad = msg.clone();
        bad.params.pop();
        assert!(
            policy_from_message(&bad, 0.1)
                .unwrap_err()
                .contains("params")
        );
        let mut bad = msg;
        bad.params[3] = f32::NAN;
        assert!(
            policy_from_message(&bad, 0.1)
                .unwrap_err()
                .contains("finite")
        );
    }
}
