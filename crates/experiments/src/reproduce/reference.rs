//! The original code's learning curves (measured on this project's machine) and the
//! assignment's figures: what the reproduction is compared against.

use maddpg_world::GameName;

/// `assets/reference/original-curves.csv`, built into the program so it runs from anywhere.
pub const ORIGINAL_CURVES_CSV: &str =
    include_str!("../../../../assets/reference/original-curves.csv");

/// Where the reference curves come from, for the report.
pub const ORIGINAL_CURVES_SOURCE: &str = "assets/reference/original-curves.csv";

/// One block of the original code's curve.
#[derive(Clone, Debug, PartialEq)]
pub struct RefBlock {
    /// Episodes at the end of the block.
    pub episode: u64,
    /// Mean episode reward of each agent over the block.
    pub agents: Vec<f64>,
    /// Wall-clock seconds the block took.
    pub seconds: f64,
}

/// The original code's curve of `game`.
pub fn original_curve(game: GameName) -> Result<Vec<RefBlock>, String> {
    parse_curves(ORIGINAL_CURVES_CSV, game)
}

/// Parses curves in the layout of `original-curves.csv` (`#` comments, then
/// `scenario,episode,block,total,agent0,agent1,agent2,block_seconds`).
pub fn parse_curves(text: &str, game: GameName) -> Result<Vec<RefBlock>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let (_, header) = lines.next().ok_or("no header line")?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| {
        cols.iter()
            .position(|c| *c == name)
            .ok_or_else(|| format!("no column '{name}' in header '{header}'"))
    };
    let (scenario, episode, seconds) = (col("scenario")?, col("episode")?, col("block_seconds")?);
    let agent_cols: Vec<usize> = (0..)
        .map_while(|i| cols.iter().position(|c| *c == format!("agent{i}")))
        .collect();
    let n_agents = game.obs_dims().len();
    if agent_cols.len() < n_agents {
        return Err(format!(
            "header has {} agent columns, {game} needs {n_agents}",
            agent_cols.len()
        ));
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != cols.len() {
            return Err(format!(
                "line {}: {} fields, the header has {}",
                i + 1,
                f.len(),
                cols.len()
            ));
        }
        if f[scenario] != game.as_str() {
            continue;
        }
        let num = |k: usize| {
            f[k].parse::<f64>()
                .map_err(|e| format!("line {}: '{}' is not a number: {e}", i + 1, f[k]))
        };
        let agents = agent_cols[..n_agents]
            .iter()
            .map(|&k| num(k))
            .collect::<Result<Vec<_>, _>>()?;
        out.push(RefBlock {
            episode: f[episode]
                .parse()
                .map_err(|e| format!("line {}: bad episode '{}': {e}", i + 1, f[episode]))?,
            agents,
            seconds: num(seconds)?,
        });
    }
    if out.is_empty() {
        return Err(format!("no rows for {game}"));
    }
    Ok(out)
}

/// Where and how the reference curves were measured: the CSV's first comment line.
pub fn original_provenance() -> &'static str {
    ORIGINAL_CURVES_CSV
        .lines()
        .find_map(|l| l.strip_prefix('#'))
        .map_or("provenance not recorded", |l| {
            l.trim().trim_end_matches('.')
        })
}

/// Seconds the original's training took over `blocks`: the sum of its blocks' seconds
/// (the training loop, without the start-up before the first episode).
pub fn total_seconds(blocks: &[RefBlock]) -> f64 {
    blocks.iter().map(|b| b.seconds).sum()
}

/// Episodes `blocks` cover: the last block's end.
pub fn total_episodes(blocks: &[RefBlock]) -> u64 {
    blocks.last().map_or(0, |b| b.episode)
}

/// How many times more seconds per episode the original took than `ours_seconds` for
/// `ours_episodes`: per episode, since the two ran different episode counts. `None`
/// when either side has no time or no episodes.
pub fn original_over_ours(
    blocks: &[RefBlock],
    ours_seconds: f64,
    ours_episodes: u64,
) -> Option<f64> {
    let (theirs, theirs_episodes) = (total_seconds(blocks), total_episodes(blocks));
    if theirs_episodes == 0 || ours_episodes == 0 || ours_seconds <= 0.0 {
        return None;
    }
    Some((theirs / theirs_episodes as f64) / (ours_seconds / ours_episodes as f64))
}

/// The assignment's figures for the games it sets: each agent's final reward ("about -6";
/// "[-0.06, 0.06, 0.06]") and the training time, as it states them.
static ASSIGNMENT: [(GameName, &[f64], &str); 2] = [
    (
        GameName::Simple,
        &[-6.0],
        "10-15 s per 1000 episodes (50-75 s for 5000)",
    ),
    (
        GameName::RangerPoacherUav,
        &[-0.06, 0.06, 0.06],
        "60-100 s per 500 episodes (360-600 s for 3000)",
    ),
];

fn assignment(game: GameName) -> Option<&'static (GameName, &'static [f64], &'static str)> {
    ASSIGNMENT.iter().find(|(g, _, _)| *g == game)
}

/// The assignment's figure for the final reward of each agent (empty for a game it does
/// not set).
pub fn assignment_final(game: GameName) -> Vec<f64> {
    assignment(game).map_or_else(Vec::new, |(_, finals, _)| finals.to_vec())
}

/// The assignment's training time, as it states it.
pub fn assignment_time(game: GameName) -> Option<&'static str> {
    assignment(game).map(|(_, _, time)| *time)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_curves_parse_with_the_published_finals() {
        let s = original_curve(GameName::Simple).unwrap();
        assert_eq!(s.len(), 5);
        assert_eq!(s.last().unwrap().episode, 5000);
        assert!((s.last().unwrap().agents[0] + 6.3867).abs() < 1e-9);
        let r = original_curve(GameName::RangerPoacherUav).unwrap();
        assert_eq!(r.len(), 6);
        assert_eq!(r.last().unwrap().agents, vec![-0.072, 0.072, 0.072]);
        assert!(parse_curves("scenario,episode\n", GameName::Simple).is_err());
        let bad = "scenario,episode,block,total,agent0,block_seconds\nsimple,1,1,x,x,1\n";
        let e = parse_curves(bad, GameName::Simple).unwrap_err();
        assert!(e.contains("line 2"), "{e}");
    }

    #[test]
    fn the_originals_times_are_the_sums_of_its_blocks() {
        let s = original_curve(GameName::Simple).unwrap();
        assert!(
            (total_seconds(&s) - 80.1).abs() < 1e-9,
            "{}",
            total_seconds(&s)
        );
        assert_eq!(total_episodes(&s), 5000);
        let r = original_curve(GameName::RangerPoacherUav).unwrap();
        assert!((total_seconds(&r) - 546.3).abs() < 1e-9);
        // 80.1 s for 5000 episodes against 1 s for 500: 1.602 s against 1 s per 100.
        let ratio = original_over_ours(&s, 1.0, 500).unwrap();
        assert!((ratio - 8.01).abs() < 1e-9, "{ratio}");
        assert_eq!(original_over_ours(&s, 0.0, 500), None);
        assert_eq!(original_over_ours(&[], 1.0, 500), None);
        assert!(original_provenance().contains("2-core machine"));
        assert!(!original_provenance().starts_with('#'));
    }
}
