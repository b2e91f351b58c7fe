//! End-to-end tests of the `maddpg` program, run as a user runs it.

use std::path::Path;
use std::process::Command;

mod common;

use common::{kill_moments, maddpg, scratch, text};

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Curve rows as (episode, agent rewards).
fn curve(dir: &Path) -> Vec<(u64, Vec<f64>)> {
    let csv = std::fs::read_to_string(dir.join("curve.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let agents: Vec<usize> = (0..header.len())
        .filter(|&i| header[i].starts_with("agent"))
        .collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[1].parse().unwrap(),
                agents.iter().map(|&i| f[i].parse().unwrap()).collect(),
            )
        })
        .collect()
}

#[test]
fn render_writes_a_gif_and_reports_each_episode() {
    let d = scratch("render");
    let gif = d.join("ep.gif");
    let o = maddpg(&[
        "render",
        "--scenario",
        "ranger_poacher_uav",
        "--poacher",
        "scripted",
        "--episodes",
        "2",
        "--size",
        "200",
        "--out",
        path(&gif),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let bytes = std::fs::read(&gif).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
    assert_eq!(u16::from_le_bytes([bytes[6], bytes[7]]), 200);
    assert_eq!(text(&o).matches("episode ").count(), 2, "{}", text(&o));
}

#[test]
fn bad_input_is_an_error_that_names_it_with_status_2() {
    let d = scratch("bad");
    let bad_gamma = d.join("hand-edited.yaml");
    std::fs::write(&bad_gamma, "trainer:\n  ros__parameters:\n    gamma: 2.0\n").unwrap();
    let gamma_from_file = format!("{}: invalid configuration: gamma", bad_gamma.display());
    for (args, want) in [
        (
            vec!["render", "--poacher", "greedy"],
            "unknown policy 'greedy'",
        ),
        (
            vec!["render", "--scenario", "tag"],
            "known games: simple, ranger_poacher_uav",
        ),
        (
            vec!["render", "--out", "/nonexistent-dir/x.gif"],
            "/nonexistent-dir/x.gif",
        ),
        (
            vec!["train", "-p", "nosuch=1"],
            "unknown parameter 'nosuch'",
        ),
        (vec!["train", "--gamma", "3"], "gamma must be in [0, 1]"),
        (
            vec!["train", "--scenario", "simple", "--reward", "shaped"],
            "shaped",
        ),
        (
            vec!["train", "--config", "/nonexistent.yaml"],
            "/nonexistent.yaml",
        ),
        (
            vec!["eval", "--run", path(&d.join("none"))],
            "not a built-in",
        ),
        (
            vec!["train", "--config", path(&bad_gamma)],
            &gamma_from_file,
        ),
        (
            vec!["train", "--episodes", "0"],
            "command line: episodes must be at least 1",
        ),
        (
            vec!["eval", "--episodes", "0"],
            "episodes must be at least 1",
        ),
        (
            vec![
                "render",
                "--episodes",
                "0",
                "--out",
                path(&d.join("no.gif")),
            ],
            "episodes must be at least 1",
        ),
    ] {
        let o = maddpg(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(want), "{args:?}: {}", text(&o));
        assert!(!text(&o).contains("panicked"), "{args:?}: {}", text(&o));
    }
    assert!(!d.join("no.gif").exists(), "a refused GIF leaves no file");
}

#[test]
fn a_short_run_writes_its_folder_and_resumes_without_gap_or_duplicate() {
    let d = scratch("run");
    let run = d.join("run");
    let common = [
        "--scenario",
        "simple",
        "--save-rate",
        "50",
        "--batch-size",
        "64",
        "--quiet",
    ];
    let mut first = vec!["train", "--episodes", "150", "--out", path(&run)];
    first.extend(common);
    let o = maddpg(&first);
    assert!(o.status.success(), "{}", text(&o));
    for f in [
        "params.yaml",
        "curve.csv",
        "curve.png",
        "simple_rewards.pkl",
        "simple_agrewards.pkl",
        "checkpoint.json",
        "policy.safetensors",
    ] {
        assert!(run.join(f).is_file(), "missing {f}");
    }
    let before = curve(&run);
    assert_eq!(
        before.iter().map(|b| b.0).collect::<Vec<_>>(),
        vec![50, 100, 150]
    );

    let o = maddpg(&[
        "train",
        "--resume",
        path(&run),
        "--episodes",
        "250",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let after = curve(&run);
    assert_eq!(
        after.iter().map(|b| b.0).collect::<Vec<_>>(),
        vec![50, 100, 150, 200, 250]
    );
    assert_eq!(after[..3], before[..], "resuming keeps the earlier blocks");

    // The run's own parameter file trains the same way.
    let o = maddpg(&[
        "train",
        "--config",
        path(&run.join("params.yaml")),
        "--episodes",
        "50",
        "--out",
        path(&d.join("again")),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        curve(&d.join("again"))[0],
        before[0],
        "same parameters, same seed, same curve"
    );

    // A checkpoint cannot continue another game.
    let o = maddpg(&[
        "train",
        "--resume",
        path(&run),
        "--scenario",
        "ranger_poacher_uav",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("simple") && text(&o).contains("ranger_poacher_uav"),
        "{}",
        text(&o)
    );

    // Its policies play.
    let o = maddpg(&["eval", "--run", path(&run), "--episodes", "20"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("final distance"), "{}", text(&o));
}

#[test]
fn pickles_load_in_python_as_lists_of_floats() {
    let d = scratch("pickle");
    let o = maddpg(&[
        "train",
        "--scenario",
        "simple",
        "--episodes",
        "40",
        "--save-rate",
        "20",
        "--out",
        path(&d),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let Ok(py) = Command::new("python3")
        .arg("-c")
        .arg(format!(
            "import pickle; r = pickle.load(open('{}', 'rb')); a = pickle.load(open('{}', 'rb')); \
             assert isinstance(r, list) and len(r) == 2 and all(isinstance(x, float) for x in r), r; \
             assert len(a) == 2; print(r)",
            d.join("simple_rewards.pkl").display(),
            d.join("simple_agrewards.pkl").display()
        ))
        .output()
    else {
        panic!("python3 is needed to check the pickle files");
    };
    assert!(py.status.success(), "{}", text(&py));
}

/// The CI learning smoke test: a fixed-seed `simple` run must clearly beat random play.
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "needs a release build: cargo test --release"
)]
fn smoke_training_on_simple_beats_random_play() {
    let d = scratch("smoke");
    let start = std::time::Instant::now();
    let o = maddpg(&[
        "train",
        "--scenario",
        "simple",
        "--episodes",
        "3000",
        "--seed",
        "1",
        "--out",
        path(&d),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let learned = curve(&d).last().unwrap().1[0];
    let o = maddpg(&[
        "eval",
        "--scenario",
        "simple",
        "--run",
        "random",
        "--episodes",
        "1000",
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let random = report["returns"][0]["mean"].as_f64().unwrap();
    eprintln!(
        "learned {learned:.2} vs random {random:.2} in {:?}",
        start.elapsed()
    );
    assert!(
        learned > random + 10.0,
        "learned {learned} vs random {random}"
    );
    assert!(learned > -10.0, "learned {learned}");
    assert!(start.elapsed().as_secs() < 60);
}

#[test]
fn a_training_run_killed_again_and_again_resumes_each_time_without_gap_or_duplicate() {
    use std::time::{Duration, Instant};
    let d = scratch("kill-resume");
    let run = d.join("run");
    // Every run's errors, in order, for the failure message.
    let errors = d.join("stderr.log");
    let spawn = |args: &[&str]| {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&errors)
            .unwrap();
        Command::new(env!("CARGO_BIN_EXE_maddpg"))
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(log)
            .spawn()
            .expect("maddpg starts")
    };
    let blocks = || curve_rows(&run);
    let total = 400u64;
    let train_args = [
        "--scenario",
        "simple",
        "--episodes",
        "400",
        "--save-rate",
        "10",
        "--batch-size",
        "32",
        "--quiet",
    ];
    let mut first = vec!["train", "--out", path(&run)];
    first.extend(train_args);
    let mut child = spawn(&first);
    // Kills at random moments after each start (between block writes, inside one, during
    // an update), each followed by a resume.
    let mut kills = 0;
    let mut seen_before_kill = Vec::new();
    for delay_ms in kill_moments(5, 150) {
        let start = Instant::now();
        while blocks().is_empty() && start.elapsed() < Duration::from_secs(30) {
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(delay_ms));
        if child.try_wait().unwrap().is_some() {
            break;
        }
        child.kill().unwrap();
        child.wait().unwrap();
        kills += 1;
        // What the kill left is a loadable run: its checkpoint and a consistent curve.
        let rows = blocks();
        assert!(!rows.is_empty());
        seen_before_kill.push(rows.len());
        let mut resume = vec!["train", "--resume", path(&run)];
        resume.extend(["--episodes", "400", "--quiet"]);
        child = spawn(&resume);
    }
    let status = child.wait().unwrap();
    let said = std::fs::read_to_string(&errors).unwrap_or_default();
    assert!(status.success(), "{status} after {kills} kills: {said}");
    assert!(kills >= 2, "the run was killed {kills} times");
    let episodes: Vec<u64> = blocks();
    assert_eq!(
        episodes,
        (1..=total / 10).map(|k| 10 * k).collect::<Vec<_>>(),
        "every block once after {kills} kills (blocks seen at each kill: {seen_before_kill:?})"
    );
}

#[test]
fn a_run_stopped_before_its_first_checkpoint_resumes_from_the_start() {
    let d = scratch("resume-early");
    let run = d.join("run");
    let o = maddpg(&[
        "train",
        "--scenario",
        "simple",
        "--episodes",
        "20",
        "--save-rate",
        "10",
        "--quiet",
        "--out",
        path(&run),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    // What a kill before the first block leaves: the folder and its params.yaml.
    for f in std::fs::read_dir(&run).unwrap() {
        let f = f.unwrap().path();
        if f.file_name().unwrap() != "params.yaml" {
            std::fs::remove_file(f).unwrap();
        }
    }
    let o = maddpg(&["train", "--resume", path(&run), "--quiet"]);
    let said = text(&o);
    assert!(o.status.success(), "{said}");
    assert!(said.contains("has no checkpoint yet"), "{said}");
    assert_eq!(curve_rows(&run), vec![10, 20]);
}

#[test]
fn a_folder_mixing_two_games_runs_is_refused_on_resume() {
    let d = scratch("resume-mixed");
    let train = |game: &str, out: &Path| {
        let o = maddpg(&[
            "train",
            "--scenario",
            game,
            "--episodes",
            "10",
            "--save-rate",
            "10",
            "--max-episode-len",
            "5",
            "--quiet",
            "--out",
            path(out),
        ]);
        assert!(o.status.success(), "{}", text(&o));
    };
    let (simple, rpu) = (d.join("simple"), d.join("rpu"));
    train("simple", &simple);
    train("ranger_poacher_uav", &rpu);
    std::fs::copy(simple.join("checkpoint.json"), rpu.join("checkpoint.json")).unwrap();
    let o = maddpg(&["train", "--resume", path(&rpu), "--quiet"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("the folder mixes two runs"),
        "{}",
        text(&o)
    );
}

/// The episode column of a run's curve, or nothing while it has none (the file is
/// replaced whole, never seen half-written).
fn curve_rows(run: &Path) -> Vec<u64> {
    if !run.join("curve.csv").is_file() {
        return Vec::new();
    }
    curve(run).into_iter().map(|(episode, _)| episode).collect()
}

#[test]
fn a_full_disk_is_an_error_that_keeps_the_last_checkpoint() {
    // A 3.3 MB filesystem holds the first block's files and checkpoint (1.7 MB) but not
    // the second checkpoint beside it. Mounting needs root, which CI has.
    let d = scratch("full-disk");
    let mnt = d.join("mnt");
    std::fs::create_dir_all(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=3300k", "tmpfs", path(&mnt)])
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI runs as root and must be able to mount a small tmpfs"
        );
        println!("NOTICE: cannot mount a tmpfs (not root): full-disk test skipped");
        return;
    }
    let run = mnt.join("run");
    let o = maddpg(&[
        "train",
        "--episodes",
        "100",
        "--save-rate",
        "20",
        "--out",
        path(&run),
        "--quiet",
    ]);
    let out = text(&o);
    let kept = std::fs::read(run.join("checkpoint.json"));
    let _ = Command::new("umount").arg(path(&mnt)).status();
    assert_eq!(o.status.code(), Some(2), "{out}");
    assert!(
        out.contains("No space left on device") && out.contains("the disk is full"),
        "{out}"
    );
    // The checkpoint of the first block is whole: a run elsewhere continues from it.
    let elsewhere = d.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    std::fs::write(
        elsewhere.join("checkpoint.json"),
        kept.expect("a checkpoint"),
    )
    .unwrap();
    let o = maddpg(&[
        "train",
        "--resume",
        path(&elsewhere),
        "--episodes",
        "40",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(
        curve(&elsewhere).iter().map(|b| b.0).collect::<Vec<_>>(),
        vec![20, 40]
    );
}
