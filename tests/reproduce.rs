//! End-to-end test of `maddpg reproduce --quick`: every file is produced and well-formed,
//! and the report agrees with its CSVs.

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

mod common;

use common::{maddpg, scratch, text};

/// A CSV as its header and rows of fields; every row must have the header's width.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let t = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = t.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len(), "{} row {}", path.display(), i + 1);
    }
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

fn num(s: &str) -> f64 {
    s.parse()
        .unwrap_or_else(|e| panic!("'{s}' is not a number: {e}"))
}

/// Per game of `assets/reference/original-curves.csv`: the sum of its `block_seconds` and
/// its last block's episode, read from the file here, not through the program.
fn original_seconds_and_episodes() -> HashMap<String, (f64, u64)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/reference/original-curves.csv");
    let t = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = t.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let (scenario, episode, seconds) = (
        col(&header, "scenario"),
        col(&header, "episode"),
        col(&header, "block_seconds"),
    );
    let mut out: HashMap<String, (f64, u64)> = HashMap::new();
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let e = out.entry(f[scenario].to_string()).or_insert((0.0, 0));
        e.0 += num(f[seconds]);
        e.1 = num(f[episode]) as u64;
    }
    out
}

/// Width and height from a PNG's IHDR, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    assert_eq!(&b[12..16], b"IHDR");
    let w = u32::from_be_bytes(b[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(b[20..24].try_into().unwrap());
    (w, h)
}

/// Walks a GIF's blocks to the trailer; returns (width, height, frames).
fn gif_frames(path: &Path) -> (u16, u16, usize) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..6], b"GIF89a", "{}", path.display());
    let w = u16::from_le_bytes([b[6], b[7]]);
    let h = u16::from_le_bytes([b[8], b[9]]);
    let flags = b[10];
    let mut i = 13;
    if flags & 0x80 != 0 {
        i += 3 << ((flags & 7) + 1);
    }
    let skip_sub_blocks = |mut i: usize| {
        loop {
            let n = b[i] as usize;
            i += 1;
            if n == 0 {
                return i;
            }
            i += n;
        }
    };
    let mut frames = 0;
    loop {
        match b[i] {
            0x21 => i = skip_sub_blocks(i + 2),
            0x2C => {
                let f = b[i + 9];
                i += 10;
                if f & 0x80 != 0 {
                    i += 3 << ((f & 7) + 1);
                }
                i = skip_sub_blocks(i + 1);
                frames += 1;
            }
            0x3B => break,
            other => panic!("{}: bad block 0x{other:02x} at {i}", path.display()),
        }
    }
    (w, h, frames)
}

/// Link targets `](...)` of a markdown text.
fn links(md: &str) -> Vec<String> {
    md.split("](")
        .skip(1)
        .filter_map(|rest| rest.split_once(')').map(|(t, _)| t.to_string()))
        .collect()
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "needs a release build: cargo test --release"
)]
fn quick_reproduction_writes_every_file_and_a_consistent_report() {
    let out = scratch("quick");
    let start = Instant::now();
    let o = maddpg(&[
        "reproduce",
        "--quick",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let secs = start.elapsed().as_secs_f64();
    assert!(o.status.success(), "{}", text(&o));
    assert!(secs < 60.0, "quick variant took {secs:.1} s");
    assert!(text(&o).contains("total time"), "{}", text(&o));

    for name in ["simple", "ranger_poacher_uav", "ranger_poacher_uav_shaped"] {
        assert_eq!(png_size(&out.join(format!("{name}.png"))), (1000, 600));
    }
    for name in ["ranger_poacher_uav", "ranger_poacher_uav_shaped"] {
        let (w, h, frames) = gif_frames(&out.join(format!("{name}.gif")));
        assert_eq!(w, h);
        assert!(w >= 700, "{w}");
        // Two episodes, each at least its first and last state.
        assert!(frames >= 4, "{name}.gif has {frames} frames");
    }

    // Curves: 300 episodes in blocks of 50 (6 rows) plus the original's 5; 200 in blocks of
    // 50 (4) plus the original's 6.
    let (h, rows) = csv(&out.join("simple.csv"));
    assert_eq!(
        h,
        [
            "episode",
            "agent0_mean",
            "agent0_min",
            "agent0_max",
            "original_agent0"
        ]
    );
    assert_eq!(rows.len(), 11);
    let ours: Vec<&Vec<String>> = rows.iter().filter(|r| !r[1].is_empty()).collect();
    assert_eq!(
        ours.iter().map(|r| num(&r[0]) as u64).collect::<Vec<_>>(),
        [50, 100, 150, 200, 250, 300]
    );
    for r in &ours {
        let (mean, lo, hi) = (num(&r[1]), num(&r[2]), num(&r[3]));
        assert!(lo <= mean && mean <= hi, "{r:?}");
    }
    let reference: Vec<f64> = rows
        .iter()
        .filter(|r| !r[4].is_empty())
        .map(|r| num(&r[4]))
        .collect();
    assert_eq!(reference.len(), 5);
    assert!((reference[4] + 6.3867).abs() < 1e-9);
    for name in ["ranger_poacher_uav", "ranger_poacher_uav_shaped"] {
        let (h, rows) = csv(&out.join(format!("{name}.csv")));
        assert_eq!(h.len(), 13, "{h:?}");
        assert_eq!(h[0], "episode");
        assert_eq!(h[12], "original_uav");
        assert_eq!(rows.len(), 10, "{name}.csv");
        assert_eq!(rows.iter().filter(|r| !r[1].is_empty()).count(), 4);
    }

    // Cross-play: 2 seeds x 9 matchups, then 9 pooled rows.
    let (h, rows) = csv(&out.join("crossplay.csv"));
    assert_eq!(&h[..4], ["seed", "poacher", "team", "episodes"]);
    assert_eq!(rows.len(), 27);
    let (caught, captured, timeout) = (col(&h, "caught"), col(&h, "captured"), col(&h, "timeout"));
    let mut pooled = HashMap::new();
    for r in &rows {
        let total = num(&r[caught]) + num(&r[captured]) + num(&r[timeout]);
        assert!((total - 1.0).abs() < 1e-9, "{r:?}");
        let want = if r[0] == "pooled" { 80 } else { 40 };
        assert_eq!(num(&r[3]) as usize, want, "{r:?}");
        if r[0] == "pooled" {
            pooled.insert((r[1].clone(), r[2].clone()), r.clone());
        }
    }
    for p in ["unshaped", "shaped", "scripted"] {
        for t in ["unshaped", "shaped", "scripted"] {
            assert!(
                pooled.contains_key(&(p.to_string(), t.to_string())),
                "{p} vs {t}"
            );
        }
    }

    let (h, rows) = csv(&out.join("summary.csv"));
    assert_eq!(rows.len(), 1 + 3 + 3);
    let mean = col(&h, "final_mean");
    let simple_final = num(&rows[0][mean]);
    assert_eq!(rows[0][0], "simple");

    let (times_h, times) = csv(&out.join("times.csv"));
    assert_eq!(
        times_h,
        ["stage", "seed", "episodes", "steps", "seconds"],
        "times.csv header"
    );
    assert_eq!(times.last().unwrap()[0], "total");
    let seconds = col(&times_h, "seconds");

    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for section in [
        "## Setup",
        "## Learning curves",
        "## Final rewards",
        "## Wall time",
        "## Cross-play",
        "## Task 2.3",
        "## Task 3.1",
        "## Task 3.4",
        "## Files",
    ] {
        assert!(md.contains(section), "report.md lacks '{section}'");
    }
    let targets = links(&md);
    for f in [
        "simple.png",
        "ranger_poacher_uav.png",
        "ranger_poacher_uav_shaped.png",
        "ranger_poacher_uav.gif",
        "ranger_poacher_uav_shaped.gif",
        "crossplay.csv",
    ] {
        assert!(
            targets.iter().any(|t| t == f),
            "report.md does not link {f}"
        );
    }
    for t in &targets {
        assert!(
            out.join(t).exists(),
            "report.md links {t}, which is not there"
        );
    }
    // Numbers in the report are the CSVs' numbers.
    let s = format!("{simple_final:.3}");
    assert!(md.contains(&format!("| simple | agent_0 | {s} [")), "{s}");
    // The reward each experiment trained on, spelled as the parameter a user types.
    for row in ["| simple | original |", "| ranger_poacher_uav | shaped |"] {
        assert!(md.contains(row), "report.md lacks '{row}'");
    }
    assert!(!md.contains("Original |") && !md.contains("Shaped |"));
    let uu = &pooled[&("unshaped".to_string(), "unshaped".to_string())];
    let c = format!(
        "{:.3} [{:.3}, {:.3}]",
        num(&uu[caught]),
        num(&uu[caught + 1]),
        num(&uu[caught + 2])
    );
    assert!(
        md.contains(&format!("| unshaped poacher | {c} |")),
        "caught rate {c} of unshaped vs unshaped not in the report"
    );
    let total = num(&times.last().unwrap()[seconds]);
    assert!(md.contains(&format!("Total, start to report: {total:.1} s")));

    // The wall-time table recomputes from times.csv and the original's reference CSV: each
    // experiment's per-seed mean [min, max], and the original / ours ratio per episode.
    let reference = original_seconds_and_episodes();
    for (name, game) in [
        ("simple", "simple"),
        ("ranger_poacher_uav", "ranger_poacher_uav"),
        ("ranger_poacher_uav_shaped", "ranger_poacher_uav"),
    ] {
        let stage = format!("train_{name}");
        let seeds: Vec<&Vec<String>> = times
            .iter()
            .filter(|r| r[0] == stage && r[1] != "all")
            .collect();
        assert_eq!(seeds.len(), 2, "{stage}: a row per seed in times.csv");
        let secs: Vec<f64> = seeds.iter().map(|r| num(&r[seconds])).collect();
        let episodes = num(&seeds[0][2]) as u64;
        assert!(seeds.iter().all(|r| num(&r[2]) as u64 == episodes));
        assert!(seeds.iter().all(|r| num(&r[3]) >= num(&r[2])), "{stage}");
        let mean = secs.iter().sum::<f64>() / secs.len() as f64;
        let lo = secs.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = secs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let all = times
            .iter()
            .find(|r| r[0] == stage && r[1] == "all")
            .unwrap_or_else(|| panic!("{stage}: no row for all seeds"));
        assert!(num(&all[seconds]) >= hi, "{all:?}");
        let (theirs, theirs_episodes) = reference[game];
        let ratio = (theirs / theirs_episodes as f64) / (mean / episodes as f64);
        let row = format!(
            "| {name} | 2 | {episodes} | {:.1} s | {mean:.1} s [{lo:.1}, {hi:.1}] | {theirs:.1} s for {theirs_episodes} episodes",
            num(&all[seconds])
        );
        let line = md
            .lines()
            .find(|l| l.starts_with(&row))
            .unwrap_or_else(|| panic!("report.md has no row '{row}'"));
        assert!(
            line.contains(&format!("| {ratio:.1}x |")),
            "{name}: ratio {ratio:.1}x from times.csv and the reference CSV, report says {line}"
        );
    }
    assert!(
        md.contains("80.1 s for 5000 episodes") && md.contains("546.3 s for 3000 episodes"),
        "the original's times are the sums of the reference CSV's block_seconds"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_reproduce_input_is_an_error_that_names_it() {
    let d = scratch("bad");
    let o = maddpg(&[
        "reproduce",
        "--quick",
        "--seeds",
        "1,1",
        "--out",
        d.join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("repeat"), "{}", text(&o));
    let file = d.join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let inside = file.join("out");
    let o = maddpg(&["reproduce", "--quick", "--out", inside.to_str().unwrap()]);
    // A folder that cannot be made fails the command as it runs (1), not its input (2).
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("a-file"), "{}", text(&o));
    let _ = std::fs::remove_dir_all(&d);
}
