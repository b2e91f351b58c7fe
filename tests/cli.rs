//! End-to-end tests of the `maddpg` program, run as a user runs it.

use std::path::Path;
use std::process::{Command, Output};

mod common;

use common::{SmallDisk, kill_after, kill_moments, maddpg, scratch, text, train};

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A quiet `maddpg train` of `simple` into `out` with `args`, which must succeed.
fn train_simple(out: &Path, args: &[&str]) -> Output {
    let mut all = vec!["--scenario", "simple", "--quiet"];
    all.extend_from_slice(args);
    train(out, &all)
}

/// A quiet `maddpg train --resume <run>` with `args`, which must succeed.
fn resume(run: &Path, args: &[&str]) -> Output {
    let mut all = vec!["train", "--resume", path(run), "--quiet"];
    all.extend_from_slice(args);
    let o = maddpg(&all);
    assert!(o.status.success(), "{}", text(&o));
    o
}

/// `maddpg render --out <gif>` with `args`, which must succeed.
fn render(gif: &Path, args: &[&str]) -> Output {
    let mut all = vec!["render", "--out", path(gif)];
    all.extend_from_slice(args);
    let o = maddpg(&all);
    assert!(o.status.success(), "{}", text(&o));
    o
}

/// Each `(args, want)` fails with exit status `code`, saying `want`, without a panic.
fn assert_each_fails(code: i32, cases: &[(Vec<&str>, &str)]) {
    for (args, want) in cases {
        let o = maddpg(args);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(want), "{args:?}: {}", text(&o));
        assert!(!text(&o).contains("panicked"), "{args:?}: {}", text(&o));
    }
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
    let o = render(
        &gif,
        &[
            "--scenario",
            "ranger_poacher_uav",
            "--poacher",
            "scripted",
            "--episodes",
            "2",
            "--size",
            "200",
        ],
    );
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
    let tag_file = d.join("tag.yaml");
    std::fs::write(
        &tag_file,
        "trainer:\n  ros__parameters:\n    scenario: tag\n",
    )
    .unwrap();
    let (none, no_gif) = (d.join("none"), d.join("no.gif"));
    let cases = [
        (
            vec!["render", "--poacher", "greedy"],
            "unknown policy 'greedy'",
        ),
        (
            vec!["render", "--scenario", "tag"],
            "known games: simple, ranger_poacher_uav",
        ),
        // Every way of naming a game gives the README's message, not serde's or clap's
        // "unknown variant".
        (vec!["train", "--scenario", "tag"], UNKNOWN_TAG),
        (vec!["train", "-p", "scenario=tag"], UNKNOWN_TAG),
        (vec!["train", "--config", path(&tag_file)], UNKNOWN_TAG),
        (vec!["eval", "--scenario", "tag"], UNKNOWN_TAG),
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
        (vec!["eval", "--run", path(&none)], "not a built-in"),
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
            vec!["render", "--episodes", "0", "--out", path(&no_gif)],
            "episodes must be at least 1",
        ),
    ];
    assert_each_fails(2, &cases);
    assert!(!no_gif.exists(), "a refused GIF leaves no file");
    let o = maddpg(&["train", "--config", path(&tag_file)]);
    assert!(
        text(&o).contains(&format!("{}: ", tag_file.display())),
        "the message names the file: {}",
        text(&o)
    );
    assert!(!text(&o).contains("unknown variant"), "{}", text(&o));
}

/// What every unknown game is told (README, "Errors").
const UNKNOWN_TAG: &str = "unknown game 'tag'; known games: simple, ranger_poacher_uav";

#[test]
fn a_file_that_cannot_be_written_is_a_failure_with_status_1() {
    // Not input that can be refused before running: the disk fails the command.
    let run = "/proc/maddpg-run";
    assert_each_fails(
        1,
        &[
            (
                vec!["render", "--out", "/nonexistent-dir/x.gif"],
                "/nonexistent-dir/x.gif",
            ),
            (
                vec!["train", "--episodes", "1", "--out", run, "--quiet"],
                "/proc/maddpg-run: cannot create run folder",
            ),
            (
                vec!["reproduce", "--quick", "--out", "/proc/maddpg-reproduce"],
                "/proc/maddpg-reproduce: cannot create folder",
            ),
        ],
    );
    // A plot that cannot be written fails the run as its CSV would.
    let d = scratch("unwritable-plot");
    std::fs::create_dir_all(d.join("curve.png")).unwrap();
    let args = [
        "train",
        "--scenario",
        "simple",
        "--episodes",
        "20",
        "--save-rate",
        "10",
    ];
    let o = maddpg(&[&args[..], &["--quiet", "--out", path(&d)]].concat());
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("curve.png"), "{}", text(&o));
}

#[test]
fn act_takes_the_agents_ros_name_its_old_spelling_and_its_id() {
    let d = scratch("act-names");
    let o = train_simple(
        &d,
        &[
            "--episodes",
            "40",
            "--save-rate",
            "20",
            "--batch-size",
            "32",
        ],
    );
    // The reward kind is printed as its parameter is typed.
    assert!(text(&o).contains("reward original)"), "{}", text(&o));
    let act = |agent: &str| {
        maddpg(&[
            "act",
            "--policy",
            path(&d),
            "--agent",
            agent,
            "--obs",
            "0.1,-0.2,0.3,0.4",
        ])
    };
    let controls: Vec<String> = ["agent_0", "agent 0", "0"]
        .iter()
        .map(|a| {
            let o = act(a);
            assert!(o.status.success(), "{a}: {}", text(&o));
            String::from_utf8_lossy(&o.stdout).into_owned()
        })
        .collect();
    assert!(controls[0].contains("\"control\""), "{}", controls[0]);
    assert!(controls.iter().all(|c| *c == controls[0]), "{controls:?}");
    let o = act("agent_1");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("unknown agent 'agent_1' in simple; agents: agent_0"),
        "{}",
        text(&o)
    );
}

#[test]
fn render_plays_the_games_own_episode_length_and_eval_json_names_agents() {
    let d = scratch("render-length");
    let gif = d.join("simple.gif");
    let one_small = ["--scenario", "simple", "--episodes", "1", "--size", "64"];
    let o = render(&gif, &one_small);
    assert!(
        text(&o).contains("time-out after 25 steps"),
        "simple's episodes are 25 steps: {}",
        text(&o)
    );
    let o = render(
        &gif,
        &[&one_small[..], &["--max-episode-len", "7"]].concat(),
    );
    assert!(text(&o).contains("time-out after 7 steps"), "{}", text(&o));
    for (game, names) in [
        ("ranger_poacher_uav", &["poacher", "ranger", "uav"][..]),
        ("simple", &["agent_0"][..]),
    ] {
        let o = maddpg(&["eval", "--scenario", game, "--episodes", "3", "--json"]);
        assert!(o.status.success(), "{}", text(&o));
        let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let returns = report["returns"].as_array().unwrap();
        let agents: Vec<&str> = returns
            .iter()
            .map(|r| r["agent"].as_str().unwrap())
            .collect();
        assert_eq!(agents, names, "{report}");
        assert!(returns.iter().all(|r| r["mean"].is_f64()), "{report}");
        assert_eq!(report["episodes"], 3);
    }
}

#[test]
fn a_short_run_writes_its_folder_and_resumes_without_gap_or_duplicate() {
    let d = scratch("run");
    let run = d.join("run");
    train_simple(
        &run,
        &[
            "--episodes",
            "150",
            "--save-rate",
            "50",
            "--batch-size",
            "64",
        ],
    );
    for f in [
        "params.yaml",
        "curve.csv",
        "curve.png",
        "simple_rewards.pkl",
        "simple_agrewards.pkl",
        "checkpoint.json",
        "policy.safetensors",
        "policy/agent_0.onnx",
    ] {
        assert!(run.join(f).is_file(), "missing {f}");
    }
    let before = curve(&run);
    assert_eq!(
        before.iter().map(|b| b.0).collect::<Vec<_>>(),
        vec![50, 100, 150]
    );

    resume(&run, &["--episodes", "250"]);
    let after = curve(&run);
    assert_eq!(
        after.iter().map(|b| b.0).collect::<Vec<_>>(),
        vec![50, 100, 150, 200, 250]
    );
    assert_eq!(after[..3], before[..], "resuming keeps the earlier blocks");

    // The run's own parameter file trains the same way.
    let params = run.join("params.yaml");
    train(
        &d.join("again"),
        &["--config", path(&params), "--episodes", "50", "--quiet"],
    );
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
    train_simple(&d, &["--episodes", "40", "--save-rate", "20"]);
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

/// The number at the start of `s` (digits, sign, point), or a panic naming `what`.
fn leading_number(s: &str, what: &str) -> f64 {
    let end = s
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .unwrap_or(s.len());
    s[..end]
        .parse()
        .unwrap_or_else(|e| panic!("{what}: '{}' is not a number: {e}", &s[..end]))
}

/// The number just after `prefix` in `line`.
fn float_after(line: &str, prefix: &str) -> f64 {
    let (_, rest) = line
        .split_once(prefix)
        .unwrap_or_else(|| panic!("no '{prefix}' in '{line}'"));
    leading_number(rest, prefix)
}

/// Half of the last printed digit of a number printed with `decimals` decimals: how far
/// the printed number may be from the true one.
fn half(decimals: i32) -> f64 {
    0.5 * 10f64.powi(-decimals)
}

/// Whether `shown` can be `num / den` given how far each printed number may be from its
/// true value (`(value, that distance)`): the true quotient's bounds from the printed
/// operands, widened by `shown`'s own rounding.
fn quotient_fits(shown: (f64, f64), num: (f64, f64), den: (f64, f64)) -> bool {
    let lo = (num.0 - num.1) / (den.0 + den.1);
    let hi = (num.0 + num.1) / (den.0 - den.1).max(f64::MIN_POSITIVE);
    shown.0 >= lo - shown.1 && shown.0 <= hi + shown.1
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "needs a release build: cargo test --release"
)]
fn a_quick_benchmark_prints_this_machines_figures_and_they_agree() {
    let d = scratch("benchmark");
    let start = std::time::Instant::now();
    let o = maddpg(&[
        "benchmark",
        "--quick",
        "--seeds",
        "0",
        "--eval-episodes",
        "5",
        "--out",
        path(&d),
    ]);
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    eprintln!("quick benchmark took {:?}", start.elapsed());
    let lines: Vec<&str> = out.lines().collect();
    let line = |prefix: &str, from: usize| -> (usize, &str) {
        lines[from..]
            .iter()
            .position(|l| l.starts_with(prefix))
            .map(|i| (from + i, lines[from + i]))
            .unwrap_or_else(|| panic!("no line starting '{prefix}' after line {from}:\n{out}"))
    };
    assert!(line("this machine: ", 0).1.contains(" cores, "), "{out}");
    // (game, blocks of the quick run, products of its update round, the original's episodes
    // and seconds: the sums of assets/reference/original-curves.csv).
    for (game, blocks, products, theirs) in [
        ("simple", 6, 28, "5000 episodes in 80.1 s"),
        ("ranger_poacher_uav", 4, 102, "3000 episodes in 546.3 s"),
    ] {
        let (at, _) = line(&format!("== {game}: "), 0);
        // Outside a terminal there is no bar but a line per block, with the outcome counts
        // in ranger_poacher_uav.
        let block_lines: Vec<&&str> = lines[at..]
            .iter()
            .take_while(|l| !l.starts_with("seed "))
            .filter(|l| l.starts_with(&format!("{game} seed 0: steps: ")))
            .collect();
        assert_eq!(block_lines.len(), blocks, "{game}:\n{out}");
        if game == "ranger_poacher_uav" {
            assert!(
                block_lines.iter().all(|l| l.contains("episodes caught ")),
                "{out}"
            );
        }

        let (at, seed) = line("seed 0: ", at);
        let episodes = leading_number(&seed["seed 0: ".len()..], "episodes");
        let steps = float_after(seed, " episodes, ");
        let secs = float_after(seed, " steps in ");
        let steps_per_s = float_after(seed, " episodes/s, ");
        assert!(
            quotient_fits((steps_per_s, half(0)), (steps, 0.0), (secs, half(2))),
            "{steps_per_s} steps/s is not {steps} steps / {secs} s: {seed}"
        );

        let (at, round) = line("update round (batch ", at);
        let one = float_after(round, " ms on 2 threads, ");
        let floor = float_after(round, &format!("sgemm floor of its {products} products "));
        let all = float_after(round, "all products ");
        let ratio = float_after(round, "round / floor ");
        assert!(all >= floor, "{round}");
        assert!(
            quotient_fits((ratio, half(2)), (one, half(3)), (floor, half(3))),
            "round / floor {ratio} is not {one} / {floor}: {round}"
        );

        let (at, _) = line("original code (assets/reference/original-curves.csv: ", at);
        assert!(lines[at + 1].contains(theirs), "{}", lines[at + 1]);
        let (_, vs) = line("original / ours, per episode: ", at);
        let x = float_after(vs, "per episode: ");
        let their_secs = float_after(vs, "x (");
        let their_eps = float_after(vs, " s for ");
        let (_, ours) = vs
            .split_once(" episodes against ")
            .expect("ours after theirs");
        let our_secs = leading_number(ours, "our seconds");
        let our_eps = float_after(ours, " s for ");
        assert_eq!(our_eps, episodes, "{vs}");
        // Per episode: the original's figures are the CSV's, exact to the digit printed.
        assert!(
            quotient_fits(
                (x, half(1)),
                (their_secs / their_eps, half(1) / their_eps),
                (our_secs / our_eps, half(2) / our_eps)
            ),
            "{x}x is not ({their_secs} / {their_eps}) / ({our_secs} / {our_eps}): {vs}"
        );
        assert!(vs.contains("measured on different occasions"), "{vs}");
    }
    assert!(
        out.contains("scripted poacher vs scripted team"),
        "the baselines' table is missing:\n{out}"
    );
    let _ = std::fs::remove_dir_all(&d);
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
    train_simple(&d, &["--episodes", "3000", "--seed", "1"]);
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
    // Long enough that two kills, each at most 150 ms after a restart's first block, come
    // long before the end even if this thread is held up: a whole 400-episode run takes
    // only a few hundred milliseconds.
    let total = 2000u64;
    let train_args = [
        "--scenario",
        "simple",
        "--episodes",
        "2000",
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
        if !kill_after(&mut child, delay_ms) {
            break;
        }
        kills += 1;
        // What the kill left is a loadable run: its checkpoint and a consistent curve.
        let rows = blocks();
        assert!(!rows.is_empty());
        seen_before_kill.push(rows.len());
        let mut resume = vec!["train", "--resume", path(&run)];
        resume.extend(["--episodes", "2000", "--quiet"]);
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
    train_simple(&run, &["--episodes", "20", "--save-rate", "10"]);
    // What a kill before the first block leaves: the folder and its params.yaml.
    for f in std::fs::read_dir(&run).unwrap() {
        let f = f.unwrap().path();
        if f.is_dir() {
            std::fs::remove_dir_all(f).unwrap();
        } else if f.file_name().unwrap() != "params.yaml" {
            std::fs::remove_file(f).unwrap();
        }
    }
    let said = text(&resume(&run, &[]));
    assert!(said.contains("has no checkpoint yet"), "{said}");
    assert_eq!(curve_rows(&run), vec![10, 20]);
}

#[test]
fn a_folder_mixing_two_games_runs_is_refused_on_resume() {
    let d = scratch("resume-mixed");
    let short = [
        "--episodes",
        "10",
        "--save-rate",
        "10",
        "--max-episode-len",
        "5",
    ];
    let (simple, rpu) = (d.join("simple"), d.join("rpu"));
    train_simple(&simple, &short);
    train(
        &rpu,
        &[&["--scenario", "ranger_poacher_uav", "--quiet"], &short[..]].concat(),
    );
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
#[cfg_attr(not_root, ignore = "mounts a small tmpfs: run as root (CI does)")]
fn a_full_disk_is_an_error_that_keeps_the_last_checkpoint() {
    // A 3.3 MB filesystem holds the first block's files and checkpoint (1.7 MB) but not
    // the second checkpoint beside it. Mounting needs root (build.rs ignores the test for
    // anyone else), which CI has.
    let d = scratch("full-disk");
    let disk = SmallDisk::mount(&d, "3300k");
    let run = disk.0.join("run");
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
    drop(disk);
    assert_eq!(o.status.code(), Some(1), "a failure while running: {out}");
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
    resume(&elsewhere, &["--episodes", "40"]);
    assert_eq!(
        curve(&elsewhere).iter().map(|b| b.0).collect::<Vec<_>>(),
        vec![20, 40]
    );
}

/// `selection.csv` as (episode, score, kept) rows.
fn selection_rows(run: &Path) -> Vec<(u64, f64, bool)> {
    let csv = std::fs::read_to_string(run.join("selection.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("episode,team,score,kept"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f[1], "adversaries", "only the learning team: {l}");
            (
                f[0].parse().unwrap(),
                f[2].parse().unwrap(),
                f[3].parse().unwrap(),
            )
        })
        .collect()
}

/// The poacher's mean return of `maddpg eval --poacher <policy> --rangers scripted` on `seed`.
fn poacher_return(policy: &Path, episodes: &str, seed: &str) -> f64 {
    let o = maddpg(&[
        "eval",
        "--poacher",
        path(policy),
        "--rangers",
        "scripted",
        "--episodes",
        episodes,
        "--seed",
        seed,
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    report["returns"][0]["mean"].as_f64().unwrap()
}

#[test]
fn a_selecting_run_keeps_its_best_validated_actors_and_eval_on_the_validation_seed_agrees() {
    let d = scratch("select");
    let run = d.join("run");
    let o = train(
        &run,
        &[
            "--scenario",
            "ranger_poacher_uav",
            "--quiet",
            "--good-policy",
            "scripted",
            "--episodes",
            "300",
            "--save-rate",
            "50",
            "--batch-size",
            "32",
            "--num-units",
            "16",
            "-p",
            "select_every=100",
            "-p",
            "select_episodes=40",
            "-p",
            "select_seed=7",
        ],
    );
    assert!(
        text(&o).contains("validation at episode 100: adversaries mean return"),
        "{}",
        text(&o)
    );
    let rows = selection_rows(&run);
    assert_eq!(
        rows.iter().map(|r| r.0).collect::<Vec<_>>(),
        vec![100, 200, 300]
    );
    // A row is kept exactly when it beats every earlier one.
    for (k, row) in rows.iter().enumerate() {
        let beats = rows[..k].iter().all(|r| row.1 > r.1);
        assert_eq!(row.2, beats, "{rows:?}");
    }
    let best = rows.iter().rfind(|r| r.2).unwrap();
    let last = rows.last().unwrap();
    // These options' poacher changes between validations (seed 0 scores -0.40, -0.575,
    // -0.775), so the kept and the last policies differ.
    assert!(rows.iter().any(|r| r.1 != best.1), "{rows:?}");
    // The run's policy is the kept poacher and last_policy the last one: eval on the
    // validation episodes measures what the validation did.
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(poacher_return(&run, "40", "7"), best.1), "{rows:?}");
    let last_return = poacher_return(&run.join("last_policy.safetensors"), "40", "7");
    assert!(close(last_return, last.1), "{last_return} {rows:?}");

    // Resumed, the run keeps its validations and goes on from them.
    resume(&run, &["--episodes", "400"]);
    let resumed = selection_rows(&run);
    assert_eq!(resumed[..3], rows[..], "{resumed:?}");
    assert_eq!(
        resumed.iter().map(|r| r.0).collect::<Vec<_>>(),
        vec![100, 200, 300, 400]
    );
    let best = resumed.iter().rfind(|r| r.2).unwrap();
    assert!(
        close(poacher_return(&run, "40", "7"), best.1),
        "{resumed:?}"
    );

    // Measured another way, the earlier validations do not compare: they start again.
    resume(&run, &["--episodes", "500", "-p", "select_seed=8"]);
    let remeasured = selection_rows(&run);
    assert_eq!(remeasured.len(), 1, "{remeasured:?}");
    assert_eq!((remeasured[0].0, remeasured[0].2), (500, true));
    assert!(close(poacher_return(&run, "40", "8"), remeasured[0].1));

    // Resumed without validations, the run keeps its last actors and no stale files.
    resume(&run, &["--episodes", "550", "-p", "select_every=0"]);
    assert!(!run.join("selection.csv").exists());
    assert!(!run.join("last_policy.safetensors").exists());

    // Validations with no learning team are refused by name.
    assert_each_fails(
        2,
        &[(
            vec![
                "train",
                "--scenario",
                "ranger_poacher_uav",
                "--good-policy",
                "scripted",
                "--adv-policy",
                "scripted",
                "-p",
                "select_every=15",
            ],
            "select_every 15 validates the learning teams, and both play their scripts",
        )],
    );
}
