//! Files from outside (parameter files, checkpoints, policy files) never panic the loaders:
//! arbitrary, truncated and corrupted inputs give errors that name the file.

use std::path::{Path, PathBuf};

use maddpg_learn::policy_file::{read_policy_file, write_policy_file};
use maddpg_learn::run::read_checkpoint;
use maddpg_learn::settings::{TrainParams, read_ros_params, resolve};
use maddpg_learn::train::Trainer;
use maddpg_params::Params;
use maddpg_world::GameName;
use proptest::prelude::*;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bad-files-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Why `bytes`, written as `dir/name`, are refused as a policy file.
fn policy_error(dir: &Path, name: &str, bytes: &[u8]) -> String {
    read_policy_file(&write(dir, name, bytes))
        .unwrap_err()
        .to_string()
}

/// Why `bytes`, written as `dir/name`, are refused as a checkpoint.
fn checkpoint_error(dir: &Path, name: &str, bytes: &[u8]) -> String {
    read_checkpoint(&write(dir, name, bytes))
        .map(|_| ())
        .unwrap_err()
        .to_string()
}

/// A real policy file and checkpoint of a tiny run, to corrupt.
fn real_files(dir: &Path) -> (Vec<u8>, Vec<u8>) {
    let params = TrainParams {
        episodes: 3,
        max_episode_len: 5,
        save_rate: 1,
        batch_size: 4,
        hidden: vec![4, 4],
        ..TrainParams::for_game(GameName::RangerPoacherUav)
    };
    maddpg_learn::run::execute(&params, dir, None, &mut ()).unwrap();
    let mut t = Trainer::new(params).unwrap();
    t.run(&mut ()).unwrap();
    let policy = dir.join("p.safetensors");
    write_policy_file(
        &policy,
        GameName::RangerPoacherUav,
        &maddpg_learn::select::actors_of(t.learner()).unwrap(),
    )
    .unwrap();
    (
        std::fs::read(policy).unwrap(),
        std::fs::read(dir.join("checkpoint.json")).unwrap(),
    )
}

#[test]
fn truncated_and_corrupted_real_files_are_errors_naming_the_file() {
    let dir = scratch("real");
    let (policy, checkpoint) = real_files(&dir);
    assert!(read_policy_file(&write(&dir, "ok.safetensors", &policy)).is_ok());
    assert!(read_checkpoint(&write(&dir, "ok.json", &checkpoint)).is_ok());
    for cut in [0, 1, 8, policy.len() / 3, policy.len() - 1] {
        let e = policy_error(&dir, "cut.safetensors", &policy[..cut]);
        assert!(e.contains("cut.safetensors"), "{e}");
    }
    for cut in [0, 1, checkpoint.len() / 2, checkpoint.len() - 1] {
        let e = checkpoint_error(&dir, "cut.json", &checkpoint[..cut]);
        assert!(e.contains("cut.json"), "{e}");
    }
    // A NaN weight: the header is intact, the last f32 of the data is replaced.
    let mut nan = policy.clone();
    let n = nan.len();
    nan[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
    let e = policy_error(&dir, "nan.safetensors", &nan);
    assert!(e.contains("finite"), "{e}");
    // A checkpoint of a format this program does not read.
    let text = String::from_utf8(checkpoint)
        .unwrap()
        .replacen("\"format\":1", "\"format\":9", 1);
    let e = checkpoint_error(&dir, "v9.json", text.as_bytes());
    assert!(e.contains("format 9"), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// A safetensors file with its metadata string `from` replaced by `to` (the header's
/// length prefix rewritten to match).
fn edit_header(file: &[u8], from: &str, to: &str) -> Vec<u8> {
    let n = u64::from_le_bytes(file[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&file[8..8 + n]).unwrap();
    assert!(header.contains(from), "{header}");
    let header = header.replacen(from, to, 1);
    let mut out = (header.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(&file[8 + n..]);
    out
}

#[test]
fn network_sizes_beyond_what_the_file_holds_are_refused_before_allocating() {
    let dir = scratch("sizes");
    let (policy, checkpoint) = real_files(&dir);
    // 10^10 weights (40 GB) named by a 3.7 KB file: refused, not allocated.
    let big = edit_header(
        &policy,
        r#""hidden":"[4,4]""#,
        r#""hidden":"[100000,100000]""#,
    );
    let e = policy_error(&dir, "big.safetensors", &big);
    assert!(e.contains("need more weights than the file's"), "{e}");
    // Sizes whose parameter count overflows: an error, not an overflow.
    let text = String::from_utf8(checkpoint).unwrap();
    let first = text.find(r#""sizes":["#).unwrap();
    let end = first + text[first..].find(']').unwrap() + 1;
    let huge = format!(
        "{}\"sizes\":[{m},{m},{m}]{}",
        &text[..first],
        &text[end..],
        m = usize::MAX / 2
    );
    let e = checkpoint_error(&dir, "huge.json", huge.as_bytes());
    assert!(e.contains("needs more parameters"), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic_the_loaders(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let dir = scratch("any");
        let p = write(&dir, "x.bin", &bytes);
        let _ = read_policy_file(&p);
        let _ = read_checkpoint(&p);
        let _ = read_ros_params(&p, "trainer");
        let _ = resolve(Some(&p), "trainer", &Default::default());
    }

    #[test]
    fn arbitrary_parameter_values_are_checked_not_trusted(
        name in prop::sample::select(TrainParams::names()),
        value in prop_oneof![
            any::<i64>().prop_map(|v| v.to_string()),
            any::<f64>().prop_map(|v| v.to_string()),
            "[a-z_]{0,12}",
            Just("[1, -2]".to_string()),
            Just(".nan".to_string()),
        ],
    ) {
        let dir = scratch("val");
        let text = format!("trainer:\n  ros__parameters:\n    {name}: {value}\n");
        let p = write(&dir, "p.yaml", text.as_bytes());
        match resolve(Some(&p), "trainer", &Default::default()) {
            Ok(params) => {
                let _ = params.validate();
            }
            Err(e) => prop_assert!(e.to_string().contains("p.yaml"), "{}", e),
        }
    }
}
