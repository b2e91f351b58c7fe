//! Messages from the network never panic a node: arbitrary bytes, and real messages cut
//! short or with flipped bits, go through the CDR decoder RustDDS uses and then through
//! every check a node applies before using a message. A property test in place of a
//! fuzzer (the issue allows either); each case is seeded from a real message.

use byteorder::LittleEndian;
use maddpg_msgs::geometry_msgs::TwistStamped;
use maddpg_msgs::{AgentObservation, PolicyWeights, RosMessage, StepMeta, TransitionBatch};
use maddpg_nodes::RosArgs;
use maddpg_world::{AgentId, Env, GameName};
use proptest::prelude::*;

fn decode<M: RosMessage>(bytes: &[u8]) -> Option<M> {
    cdr_encoding::from_bytes::<M, LittleEndian>(bytes)
        .ok()
        .map(|(m, _)| m)
}

fn encode<M: RosMessage>(m: &M) -> Vec<u8> {
    cdr_encoding::to_vec::<M, LittleEndian>(m).expect("a real message encodes")
}

/// Everything the nodes do with a received message before acting on it.
fn take_all_checks(bytes: &[u8]) {
    if let Some(o) = decode::<AgentObservation>(bytes) {
        let _ = o.encode();
    }
    if let Some(b) = decode::<TransitionBatch>(bytes) {
        for t in &b.transitions {
            let _ = t.validate(&[34, 34, 34]);
            let _ = t.validate(&[4]);
        }
    }
    if let Some(w) = decode::<PolicyWeights>(bytes) {
        let _ = maddpg_nodes::weights::policy_from_message(&w, 0.1);
    }
    if let Some(c) = decode::<TwistStamped>(bytes) {
        let v = maddpg_world::Vec2::new(c.twist.linear.x, c.twist.linear.y);
        if v.x.is_finite() && v.y.is_finite() {
            let _ = maddpg_world::Control::from_velocity(v, 1.2);
        }
    }
}

/// Real messages of each kind, encoded: the seed corpus.
fn seeds() -> Vec<Vec<u8>> {
    let env = Env::new(GameName::RangerPoacherUav, 3, 50);
    let meta = StepMeta {
        stamp: Default::default(),
        episode: 2,
        step: 7,
        stream_id: "/simulator".into(),
    };
    let obs = AgentObservation::from_observation(&env.game().observation(AgentId(1)), &meta);
    let batch = TransitionBatch {
        transitions: vec![maddpg_msgs::Transition {
            stream_id: "/simulator".into(),
            episode: 2,
            step: 8,
            obs_dims: vec![34, 34, 34],
            obs: vec![0.5; 102],
            next_obs: vec![0.25; 102],
            actions: vec![0.1; 6],
            rewards: vec![0.0; 3],
            original_rewards: vec![0.0; 3],
            done: false,
            episode_over: false,
        }],
    };
    let weights = PolicyWeights {
        agent_id: 0,
        agent_name: "poacher".into(),
        version: 1,
        train_step: 100,
        layer_sizes: vec![34, 4, 2],
        actor_head: "tanh".into(),
        params: vec![0.01; 34 * 4 + 4 + 4 * 2 + 2],
    };
    vec![
        encode(&obs),
        encode(&batch),
        encode(&weights),
        encode(&TwistStamped::default()),
    ]
}

#[test]
fn the_seed_messages_decode_and_pass_the_checks() {
    let s = seeds();
    assert!(decode::<AgentObservation>(&s[0]).unwrap().encode().is_ok());
    let b = decode::<TransitionBatch>(&s[1]).unwrap();
    assert!(b.transitions[0].validate(&[34, 34, 34]).is_ok());
    let w = decode::<PolicyWeights>(&s[2]).unwrap();
    assert!(maddpg_nodes::weights::policy_from_message(&w, 0.1).is_ok());
}

proptest! {
    // 2000 cases in the test suite; a longer run: PROPTEST_CASES=200000 cargo test ...
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000),
        ..ProptestConfig::default()
    })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        take_all_checks(&bytes);
    }

    #[test]
    fn corrupted_real_messages_never_panic(
        which in 0usize..4,
        cut in any::<prop::sample::Index>(),
        flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..8),
    ) {
        let mut bytes = seeds()[which].clone();
        for (at, x) in flips {
            let i = at.index(bytes.len());
            bytes[i] ^= x;
        }
        let n = cut.index(bytes.len() + 1);
        take_all_checks(&bytes[..n]);
        take_all_checks(&bytes);
    }

    #[test]
    fn arbitrary_command_lines_are_errors_not_panics(
        args in proptest::collection::vec("(--ros-args|-p|-r|--params-file|--log-level|-e|--|[a-z_:=/.~ -]{0,12})", 0..8),
    ) {
        let _ = RosArgs::from_os_args(args.into_iter().map(std::ffi::OsString::from));
    }
}
