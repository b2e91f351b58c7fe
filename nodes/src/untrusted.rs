//! Entry points for fuzzers: bytes from the network or from a user's parameter file,
//! taken through everything a node does with them before acting. None may panic or
//! allocate more than the bytes justify. `fuzz/` drives them with libFuzzer; the test
//! suite replays the seed corpus `fuzz/corpus/` through them.

use byteorder::LittleEndian;
use maddpg_msgs::geometry_msgs::TwistStamped;
use maddpg_msgs::{AgentObservation, PolicyWeights, RosMessage, TransitionBatch};
use maddpg_world::{Control, GameName, Vec2};

use crate::NodeIdentity;

/// The message `bytes` hold, decoded by the CDR decoder RustDDS uses.
pub fn decode<M: RosMessage>(bytes: &[u8]) -> Option<M> {
    cdr_encoding::from_bytes::<M, LittleEndian>(bytes)
        .ok()
        .map(|(m, _)| m)
}

/// One sample's bytes as each message type the nodes read, then every check a node
/// applies before using it: observation encoding, transition validation, weights to a
/// policy, and the command-to-control mapping.
pub fn message(bytes: &[u8]) {
    if let Some(o) = decode::<AgentObservation>(bytes) {
        observation(&o);
    }
    if let Some(b) = decode::<TransitionBatch>(bytes) {
        for t in &b.transitions {
            for game in GameName::ALL {
                let _ = t.validate(game.obs_dims());
            }
        }
    }
    if let Some(w) = decode::<PolicyWeights>(bytes)
        && let Ok(mut p) = crate::weights::policy_from_message(&w, TANH_NOISE_STD)
    {
        let dim = p.obs_dim();
        let _ = p.act(&vec![0.0; dim], true, &mut rng());
    }
    if let Some(c) = decode::<TwistStamped>(bytes) {
        let v = Vec2::new(c.twist.linear.x, c.twist.linear.y);
        if v.x.is_finite() && v.y.is_finite() {
            for speed in COMMAND_SPEEDS {
                let _ = Control::from_velocity(v, speed);
            }
        }
    }
}

/// The exploration noise of a tanh actor built from a weights message (the policy
/// node's default).
const TANH_NOISE_STD: f32 = 0.1;

/// Command speeds to map a command with: a small and a large agent's.
const COMMAND_SPEEDS: [f64; 2] = [0.5, 1.2];

fn rng() -> rand_chacha::ChaCha8Rng {
    <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0)
}

/// An observation as the policy node takes it: an input the node accepts must be one
/// the actor acts on (the node refuses, and never stops on, anything else).
fn observation(o: &AgentObservation) {
    let Ok(game) = o.scenario.parse::<GameName>() else {
        let _ = o.encode();
        return;
    };
    let Some(&dim) = game.obs_dims().get(usize::from(o.agent_id)) else {
        let _ = o.encode();
        return;
    };
    let mut input = vec![0.0f32; dim];
    if crate::policy::network_input(o, usize::from(o.agent_id), &mut input).is_err() {
        return;
    }
    let head = maddpg_learn::ActorHead::tanh();
    let critic = maddpg_learn::CriticAction::Control;
    let Ok(mut p) = maddpg_learn::Policy::new(dim, &[4], head, critic, &mut rng()) else {
        return;
    };
    assert!(
        p.act(&input, true, &mut rng()).is_ok(),
        "an input the policy node accepts must be one the actor acts on"
    );
}

/// A parameter file given to a node with `--params-file`, loaded into each kind of
/// node's declared parameters; the trainer's are then turned into its run settings.
pub fn node_parameter_file(bytes: &[u8]) {
    let kinds = [
        ("simulator", "/", crate::simulator::params()),
        ("policy", "/uav", crate::policy::params()),
        ("trainer", "/", crate::trainer::params(GameName::DEFAULT)),
    ];
    for (name, namespace, mut table) in kinds {
        let Ok(identity) = NodeIdentity::new(name, namespace) else {
            continue;
        };
        if table.load_file_bytes(bytes, "fuzz.yaml", &identity).is_ok()
            && name == "trainer"
            && let Ok(p) = crate::trainer::train_params(&table)
        {
            let _ = p.validate();
        }
    }
}
