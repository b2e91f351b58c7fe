//! Messages from the network never panic a node: arbitrary bytes, and real messages cut
//! short or with flipped bits, go through the CDR decoder RustDDS uses and then through
//! every check a node applies before using a message. Property tests beside the
//! libFuzzer target `fuzz/fuzz_targets/message.rs`; both start from the seed corpus.

use maddpg_msgs::geometry_msgs::TwistStamped;
use maddpg_msgs::{AgentObservation, PolicyWeights, RosMessage, StepMeta, TransitionBatch};
use maddpg_nodes::RosArgs;
use maddpg_nodes::untrusted::{decode, message};
use maddpg_world::{AgentId, Env, GameName};
use proptest::prelude::*;
use std::path::PathBuf;

fn encode<M: RosMessage>(m: &M) -> Vec<u8> {
    cdr_encoding::to_vec::<M, byteorder::LittleEndian>(m).expect("a real message encodes")
}

/// The fuzzers' seed corpus of messages, `fuzz/corpus/message/`.
fn corpus_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus/message")
}

/// The seed files: one real message of each kind the nodes read.
const SEEDS: [&str; 4] = [
    "observation.cdr",
    "transition_batch.cdr",
    "policy_weights.cdr",
    "cmd_vel.cdr",
];

/// Real messages of each kind, encoded, in the order of [`SEEDS`].
fn real_messages() -> Vec<Vec<u8>> {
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
    let mut cmd = TwistStamped::default();
    cmd.twist.linear.x = 0.3;
    cmd.twist.linear.y = -0.2;
    vec![encode(&obs), encode(&batch), encode(&weights), encode(&cmd)]
}

fn seeds() -> Vec<Vec<u8>> {
    SEEDS
        .iter()
        .map(|name| {
            let p = corpus_dir().join(name);
            std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        })
        .collect()
}

/// Writes the seed files again, after a message definition changes:
/// `cargo test -p maddpg_nodes --test network_input -- --ignored write_message_seeds`.
#[test]
#[ignore]
fn write_message_seeds() {
    std::fs::create_dir_all(corpus_dir()).unwrap();
    for (name, bytes) in SEEDS.iter().zip(real_messages()) {
        std::fs::write(corpus_dir().join(name), bytes).unwrap();
    }
    // What once stopped a policy node: a position finite as f64, infinite as f32.
    let regressions = corpus_dir().join("../../regressions/message");
    std::fs::create_dir_all(&regressions).unwrap();
    let mut far = decode::<AgentObservation>(&real_messages()[0]).unwrap();
    far.position.x = 1e300;
    std::fs::write(regressions.join("observation_beyond_f32.cdr"), encode(&far)).unwrap();
}

#[test]
fn the_seed_messages_are_todays_messages_and_pass_the_checks() {
    let s = seeds();
    assert_eq!(
        s,
        real_messages(),
        "run write_message_seeds to renew fuzz/corpus/message"
    );
    assert!(decode::<AgentObservation>(&s[0]).unwrap().encode().is_ok());
    let b = decode::<TransitionBatch>(&s[1]).unwrap();
    assert!(b.transitions[0].validate(&[34, 34, 34]).is_ok());
    let w = decode::<PolicyWeights>(&s[2]).unwrap();
    assert!(maddpg_nodes::weights::policy_from_message(&w, 0.1).is_ok());
    assert_eq!(decode::<TwistStamped>(&s[3]).unwrap().twist.linear.x, 0.3);
}

proptest! {
    // 2000 cases in the test suite; a longer run: PROPTEST_CASES=200000 cargo test ...
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000),
        ..ProptestConfig::default()
    })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        message(&bytes);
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
        message(&bytes[..n]);
        message(&bytes);
    }

    #[test]
    fn arbitrary_command_lines_are_errors_not_panics(
        args in proptest::collection::vec("(--ros-args|-p|-r|--params-file|--log-level|-e|--|[a-z_:=/.~ -]{0,12})", 0..8),
    ) {
        let _ = RosArgs::from_os_args(args.into_iter().map(std::ffi::OsString::from));
    }
}
