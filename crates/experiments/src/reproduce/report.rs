//! `report.md`: the write-up, generated from the measurements only. Each sentence that
//! states a finding is chosen by a condition on the numbers it quotes (differences are
//! claimed only when the 95% intervals do not overlap); anything else is reported as "no
//! clear difference".

use std::fmt::Write as _;

use maddpg_world::GameName;
use maddpg_world::shaping::ShapingWeights;

use super::measure::{Measured, Metric};
use super::reference::{self, ORIGINAL_CURVES_SOURCE};
use super::{CrossCell, ExperimentId, ExperimentResult, Reproduction, SeedCurve, Side};
use crate::eval::Estimate;

/// The section headings, in order (the end-to-end test checks them).
pub const SECTIONS: [&str; 9] = [
    "## Setup",
    "## Learning curves",
    "## Final rewards",
    "## Wall time",
    "## Cross-play",
    "## Task 2.3: what the learned policies do",
    "## Task 3.1: the shaped reward",
    "## Task 3.4: does shaping help?",
    "## Files",
];

/// How two estimates compare, by their 95% intervals.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cmp {
    /// The first is higher and the intervals do not overlap.
    Higher,
    /// The first is lower and the intervals do not overlap.
    Lower,
    /// The intervals overlap.
    Unclear,
}

/// Compares `a` with `b`.
pub fn compare(a: Estimate, b: Estimate) -> Cmp {
    if a.low > b.high {
        Cmp::Higher
    } else if a.high < b.low {
        Cmp::Lower
    } else {
        Cmp::Unclear
    }
}

/// Whether one side did better than another for its own (original) reward.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Clearly better.
    Better,
    /// Clearly worse.
    Worse,
    /// No clear difference.
    Unclear,
}

/// A team against a poacher: better when its return is clearly higher, or (returns not
/// clearly apart) it catches clearly more without being captured clearly more; worse the
/// other way round.
pub fn team_verdict(a: &Measured, b: &Measured) -> Verdict {
    side_verdict(
        compare(a.report.returns[1], b.report.returns[1]),
        compare(a.report.caught, b.report.caught),
        compare(a.report.captured, b.report.captured),
    )
}

/// A poacher against a team: better when its return is clearly higher, or it captures
/// clearly more without being caught clearly more; worse the other way round.
pub fn poacher_verdict(a: &Measured, b: &Measured) -> Verdict {
    side_verdict(
        compare(a.report.returns[0], b.report.returns[0]),
        compare(a.report.captured, b.report.captured),
        compare(a.report.caught, b.report.caught),
    )
}

fn side_verdict(ret: Cmp, good: Cmp, bad: Cmp) -> Verdict {
    match ret {
        Cmp::Higher => Verdict::Better,
        Cmp::Lower => Verdict::Worse,
        Cmp::Unclear => match (good, bad) {
            (Cmp::Higher, Cmp::Lower | Cmp::Unclear) => Verdict::Better,
            (Cmp::Lower, Cmp::Higher | Cmp::Unclear) => Verdict::Worse,
            (Cmp::Unclear, Cmp::Lower) => Verdict::Better,
            (Cmp::Unclear, Cmp::Higher) => Verdict::Worse,
            _ => Verdict::Unclear,
        },
    }
}

fn f3(v: f64) -> String {
    format!("{v:.3}")
}

fn spread(v: &[f64; 3]) -> String {
    format!("{:.3} [{:.3}, {:.3}]", v[0], v[1], v[2])
}

fn seeds_list(seeds: &[u64]) -> String {
    seeds
        .iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

fn side_name(s: Side, role: &str) -> String {
    match s {
        Side::Unshaped => format!("unshaped {role}"),
        Side::Shaped => format!("shaped {role}"),
        Side::Scripted => format!("scripted {role}"),
    }
}

/// Renders the report.
pub fn render(r: &Reproduction) -> String {
    let mut s = String::new();
    header(&mut s, r);
    setup(&mut s, r);
    curves(&mut s, r);
    finals(&mut s, r);
    times(&mut s, r);
    crossplay(&mut s, r);
    task_2_3(&mut s, r);
    task_3_1(&mut s);
    task_3_4(&mut s, r);
    files(&mut s, r);
    s
}

fn header(s: &mut String, r: &Reproduction) {
    let _ = writeln!(
        s,
        "# MADDPG on ranger/poacher/UAV: the assignment reproduced\n"
    );
    let _ = writeln!(
        s,
        "Written by `maddpg reproduce` ({} variant) from this run's measurements only: every \
         number below is read from the CSV files in this folder, and a difference is claimed \
         only when the 95% intervals of the numbers it compares do not overlap. Training seeds: {}. The original code's \
         figures come from `{ORIGINAL_CURVES_SOURCE}` (openai/maddpg run on this project's \
         machine), the assignment's from its text.\n",
        r.plan.variant,
        seeds_list(&r.plan.seeds)
    );
    if r.plan.variant != "full" {
        let _ = writeln!(
            s,
            "> **Quick variant**: short runs with small blocks and batches. The files have the \
             full run's shape, but the numbers are a smoke test and say nothing about what \
             MADDPG learns. Run `maddpg reproduce` without `--quick` for the real figures.\n"
        );
    }
}

fn setup(s: &mut String, r: &Reproduction) {
    let _ = writeln!(s, "{}\n", SECTIONS[0]);
    let _ = writeln!(
        s,
        "| experiment | task | game | trained on reward | episodes per seed | block (save rate) | batch | seeds |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for e in &r.experiments {
        let p = &e.experiment.params;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            e.experiment.id.name(),
            e.experiment.id.task(),
            p.scenario,
            p.reward,
            p.episodes,
            p.save_rate,
            p.batch_size,
            e.runs.len()
        );
    }
    let pooled = r.plan.eval_episodes * r.plan.seeds.len();
    let _ = writeln!(
        s,
        "\nOther parameters are the original's defaults (each run's `params.yaml` lists them). \
         Evaluation uses deterministic policies (each actor's mode): {} episodes per matchup \
         and training seed; the episodes of training seed `s` start from episode stream \
         `{} + s`, so all matchups of a seed play the same starting positions. *Pooled* \
         figures put the episodes of all seeds together ({pooled} per matchup). Intervals are \
         95%: Wilson intervals for rates, 1.96 standard errors for means, over episodes; they \
         do not include the variation between training seeds, which the per-seed rows of \
         [crossplay.csv](crossplay.csv) show. A difference is called clear when the 95% \
         intervals do not overlap; for distances the means must also be at least \
         {MIN_DISTANCE_CHANGE} apart.\n",
        r.plan.eval_episodes, r.plan.eval_seed
    );
}

fn curves(s: &mut String, r: &Reproduction) {
    let _ = writeln!(s, "{} (Tasks 2.1, 2.2, 3.3)\n", SECTIONS[1]);
    let _ = writeln!(
        s,
        "x: episodes trained; y: mean episode reward over the last block of episodes (each \
         agent's own reward, always the game's original reward); line: mean over seeds, \
         band: min to max over seeds; dashed: the original code.\n"
    );
    for e in &r.experiments {
        let id = e.experiment.id;
        let name = id.name();
        let _ = writeln!(s, "### {name} ({})\n", id.task());
        let _ = writeln!(s, "![{name} learning curve]({name}.png)\n");
        let _ = writeln!(
            s,
            "Data: [{name}.csv]({name}.csv) (per block: each agent's mean, min and max over \
             seeds, and the original code's value).\n"
        );
        warmup_note(s, e);
        if let Some(tc) = &e.trained_curve {
            trained_curve_note(s, e, tc);
        }
    }
}

/// When learning started: the learner updates only once the replay buffer holds
/// `batch_size * max_episode_len` transitions.
fn warmup_note(s: &mut String, e: &ExperimentResult) {
    let p = &e.experiment.params;
    let warmup = p.batch_size as u64 * u64::from(p.max_episode_len);
    let Some(run) = e.runs.first() else { return };
    let before: Vec<u64> = run
        .blocks
        .iter()
        .filter(|b| b.train_step < warmup)
        .map(|b| b.episode)
        .collect();
    let Some(&last_before) = before.last() else {
        return;
    };
    let _ = writeln!(
        s,
        "Updates start once the replay buffer holds batch size x episode length = {} x {} = \
         {warmup} transitions; in seed {}'s run the block ending at episode {last_before} \
         still had fewer steps than that, so the blocks up to it show the initial, untrained \
         policies (with exploration noise).\n",
        p.batch_size, p.max_episode_len, run.seed
    );
}

/// First and last block of a curve over seeds, and whether the change is beyond the spread.
fn change(curve: &SeedCurve, agent: usize) -> Option<([f64; 3], [f64; 3], Cmp)> {
    let first = curve.first()?.1.get(agent).copied()?;
    let last = curve.last()?.1.get(agent).copied()?;
    let c = if last[1] > first[2] {
        Cmp::Higher
    } else if last[2] < first[1] {
        Cmp::Lower
    } else {
        Cmp::Unclear
    };
    Some((first, last, c))
}

fn trained_curve_note(s: &mut String, e: &ExperimentResult, tc: &SeedCurve) {
    let names = e.experiment.params.scenario.agent_names();
    let (Some((e0, _)), Some((e1, _))) = (tc.first(), tc.last()) else {
        return;
    };
    let _ = write!(
        s,
        "The shaped reward these learners were trained on (the run folders' \
         `shaped_curve.csv`), mean [min, max] over seeds, block ending at episode {e0} → {e1}:"
    );
    for (i, n) in names.iter().enumerate() {
        if let Some((a, b, c)) = change(tc, i) {
            let how = match c {
                Cmp::Higher => "rose beyond the spread of the seeds",
                Cmp::Lower => "fell beyond the spread of the seeds",
                Cmp::Unclear => "no change beyond the spread of the seeds",
            };
            let _ = write!(s, " {n} {} → {} ({how});", spread(&a), spread(&b));
        }
    }
    s.pop();
    let _ = writeln!(s, ".\n");
}

fn finals(s: &mut String, r: &Reproduction) {
    let _ = writeln!(s, "{}\n", SECTIONS[2]);
    let _ = writeln!(
        s,
        "The last block of each curve ([summary.csv](summary.csv)). Original reward; \
         higher is better for that agent.\n"
    );
    let _ = writeln!(
        s,
        "| experiment | agent | this port: mean [min, max] over seeds | original code (this machine) | assignment |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for e in &r.experiments {
        let game = e.experiment.params.scenario;
        let Some(f) = e.final_rewards() else { continue };
        let orig = e.reference.last();
        let assign = reference::assignment_final(game);
        for (i, n) in game.agent_names().iter().enumerate() {
            let o = orig
                .and_then(|b| b.agents.get(i))
                .map_or("—".to_string(), |v| f3(*v));
            let a = match e.experiment.id {
                ExperimentId::RpuShaped => "— (no figure)".to_string(),
                _ => assign.get(i).map_or("—".to_string(), |v| format!("{v}")),
            };
            let o = if e.experiment.id == ExperimentId::RpuShaped {
                format!("{o} (unshaped run)")
            } else {
                o
            };
            let _ = writeln!(
                s,
                "| {} | {n} | {} | {o} | {a} |",
                e.experiment.id.name(),
                spread(&f[i])
            );
        }
    }
    s.push('\n');
    for e in &r.experiments {
        let Some(f) = e.final_rewards() else { continue };
        let Some(o) = e.reference.last() else {
            continue;
        };
        let game = e.experiment.params.scenario;
        // The UAV's reward is the ranger's, so the ranger speaks for the team.
        let spec = game.spec();
        let agents = (0..spec.n_agents()).filter(|&i| spec.same_reward_as[i].is_none());
        let mut parts = Vec::new();
        for i in agents {
            let Some(&ov) = o.agents.get(i) else { continue };
            let v = f[i];
            let name = game.agent_names()[i];
            let rel = if ov >= v[1] && ov <= v[2] {
                "inside the spread of the seeds"
            } else if ov < v[1] {
                "below every seed"
            } else {
                "above every seed"
            };
            parts.push(format!(
                "the original code's final {name} reward {} is {rel} ({} to {})",
                f3(ov),
                f3(v[1]),
                f3(v[2])
            ));
        }
        if !parts.is_empty() {
            let _ = writeln!(s, "- {}: {}.", e.experiment.id.name(), parts.join("; "));
        }
    }
    s.push('\n');
}

fn times(s: &mut String, r: &Reproduction) {
    let _ = writeln!(s, "{}\n", SECTIONS[3]);
    let _ = writeln!(
        s,
        "Wall-clock time on the machine this report was made on ([times.csv](times.csv), one \
         row per seed and stage); training runs one seed after another. The original code's \
         times are the sums of its blocks' seconds in `{ORIGINAL_CURVES_SOURCE}` ({}), \
         measured on another occasion: the ratio holds for this machine only if it is that \
         one.\n",
        reference::original_provenance()
    );
    let _ = writeln!(
        s,
        "| experiment | seeds | episodes per seed | wall time, all seeds | per seed: mean [min, max] | original code, one run | original / this port, per episode | assignment |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for e in &r.experiments {
        let game = e.experiment.params.scenario;
        let secs: Vec<f64> = e.runs.iter().map(|r| r.summary.seconds).collect();
        let n = secs.len().max(1) as f64;
        let mean = secs.iter().sum::<f64>() / n;
        let lo = secs.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = secs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let orig = reference::total_seconds(&e.reference);
        let orig_eps = reference::total_episodes(&e.reference);
        let ratio = reference::original_over_ours(&e.reference, mean, e.experiment.params.episodes)
            .map_or("—".into(), |x| format!("{x:.1}x"));
        let which = if e.experiment.id == ExperimentId::RpuShaped {
            " (unshaped run)"
        } else {
            ""
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.1} s | {:.1} s [{:.1}, {:.1}] | {:.1} s for {orig_eps} episodes{which} | {ratio} | {} |",
            e.experiment.id.name(),
            e.runs.len(),
            e.experiment.params.episodes,
            e.wall_seconds,
            mean,
            lo,
            hi,
            orig,
            reference::assignment_time(game).unwrap_or("—")
        );
    }
    let train: f64 = r.experiments.iter().map(|e| e.wall_seconds).sum();
    let _ = writeln!(
        s,
        "\nTraining, all experiments: {train:.1} s. Evaluation (cross-play and GIFs): {:.1} s. \
         Total, start to report: {:.1} s.\n",
        r.eval_seconds, r.total_seconds
    );
}

/// A poacher-by-team table under `title`, each played cell as `f` gives it ("—" where
/// none was played).
fn matrix(s: &mut String, r: &Reproduction, title: &str, f: impl Fn(&CrossCell) -> String) {
    let _ = writeln!(s, "{title}\n");
    let _ = writeln!(
        s,
        "| poacher \\ ranger+UAV | unshaped team | shaped team | scripted team |"
    );
    let _ = writeln!(s, "|---|---|---|---|");
    for p in Side::ALL {
        let row: Vec<String> = Side::ALL
            .iter()
            .map(|t| r.cell(p, *t).map_or("—".into(), &f))
            .collect();
        let _ = writeln!(s, "| {} poacher | {} |", p.label(), row.join(" | "));
    }
    s.push('\n');
}

/// A pooled rate of each played cell, for [`matrix`].
fn pooled(f: impl Fn(&Measured) -> Estimate) -> impl Fn(&CrossCell) -> String {
    move |c| f(&c.pooled).to_string()
}

fn crossplay(s: &mut String, r: &Reproduction) {
    let _ = writeln!(s, "{}\n", SECTIONS[4]);
    let _ = writeln!(
        s,
        "Each poacher against each ranger+UAV team, on the same seeded episodes: *unshaped* \
         are the policies trained on the original reward, *shaped* those trained on the \
         shaped reward (with training seed `s`, each plays the policies of its own seed `s`), \
         *scripted* the built-in baselines (the poacher walks to the nearest animal and stays; \
         the ranger chases a seen poacher and patrols the animals otherwise; the UAV sweeps \
         the animals and then shadows the poacher). Pooled over seeds; rate [95% interval].\n"
    );
    let title = "**Poacher caught** (good for the team):";
    matrix(s, r, title, pooled(|m| m.report.caught));
    let title = "**Animal captured** (good for the poacher):";
    matrix(s, r, title, pooled(|m| m.report.captured));
    matrix(s, r, "**Time-out**:", pooled(|m| m.report.timeout));
    let seeds: Vec<String> = r.plan.seeds.iter().map(|x| format!("seed {x}")).collect();
    let title = format!("**Poacher caught, per seed** ({}):", seeds.join(" / "));
    matrix(s, r, &title, |c| {
        c.per_seed
            .iter()
            .map(|(_, m)| f3(m.report.caught.mean))
            .collect::<Vec<_>>()
            .join(" / ")
    });
    let _ = writeln!(
        s,
        "**Behaviour** (pooled means; intervals in [crossplay.csv](crossplay.csv)). \
         Distances in world units (the field is [-1, 1]^2, the animals sit on a circle of \
         radius 0.7, the ranger catches within 0.15); fractions are of steps.\n"
    );
    let cols = [
        ("length", None),
        ("team sees P", Some(Metric::TeamSees)),
        ("R-P start", Some(Metric::RangerPoacherStart)),
        ("R-P", Some(Metric::RangerPoacher)),
        ("U-P", Some(Metric::UavPoacher)),
        ("P-animal start", Some(Metric::PoacherAnimalStart)),
        ("P-animal", Some(Metric::PoacherAnimal)),
        ("P on animal", Some(Metric::PoacherOnAnimal)),
        ("P out", Some(Metric::PoacherOutside)),
        ("R out", Some(Metric::RangerOutside)),
        ("U out", Some(Metric::UavOutside)),
        ("P speed", Some(Metric::PoacherSpeed)),
        ("R speed", Some(Metric::RangerSpeed)),
        ("U speed", Some(Metric::UavSpeed)),
    ];
    let head: Vec<&str> = cols.iter().map(|c| c.0).collect();
    let _ = writeln!(s, "| poacher | team | {} |", head.join(" | "));
    let _ = writeln!(s, "|---|---|{}", "---|".repeat(cols.len()));
    for c in &r.crossplay {
        let vals: Vec<String> = cols
            .iter()
            .map(|(_, m)| match m {
                Some(m) => f3(c.pooled.metric(*m).mean),
                None => format!("{:.1}", c.pooled.steps.mean),
            })
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} |",
            c.poacher.label(),
            c.team.label(),
            vals.join(" | ")
        );
    }
    let _ = writeln!(
        s,
        "\nP poacher, R ranger, U UAV; *start* is the state at the episode's start, the \
         others are means over its steps; *length* is the mean episode length in steps \
         (at most {}).\n",
        r.experiment(ExperimentId::Rpu)
            .map_or(50, |e| e.experiment.params.max_episode_len)
    );
}

/// "x [lo, hi]" of a metric.
fn m(c: &CrossCell, metric: Metric) -> String {
    c.pooled.metric(metric).to_string()
}

/// "a, b and c".
fn join_and(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// Smallest change of a distance that the report calls a change (a third of the catch
/// distance): smaller ones can be statistically clear yet mean nothing on the field.
pub const MIN_DISTANCE_CHANGE: f64 = 0.05;

/// [`compare`] for distances: also needs the means at least [`MIN_DISTANCE_CHANGE`] apart.
pub fn compare_distance(a: Estimate, b: Estimate) -> Cmp {
    if (a.mean - b.mean).abs() < MIN_DISTANCE_CHANGE {
        Cmp::Unclear
    } else {
        compare(a, b)
    }
}

/// How the mean over steps compares with the start: the agent closes in, moves away, or neither.
fn approach(c: &CrossCell, over: Metric, start: Metric, what: &str) -> String {
    let (a, b) = (c.pooled.metric(over), c.pooled.metric(start));
    let how = match compare_distance(a, b) {
        Cmp::Lower => format!("it closes in on {what}"),
        Cmp::Higher => format!("it moves away from {what}"),
        Cmp::Unclear => format!("it stays at about its starting distance from {what}"),
    };
    format!("{how}: the mean distance over an episode is {a}, against {b} at the start")
}

fn versus(a: Estimate, b: Estimate) -> &'static str {
    match compare(a, b) {
        Cmp::Higher => "clearly more",
        Cmp::Lower => "clearly less",
        Cmp::Unclear => "no clear difference",
    }
}

fn outside_sentence(
    c: &CrossCell,
    metric: Metric,
    who: &str,
    scripted: Option<&CrossCell>,
) -> String {
    let e = c.pooled.metric(metric);
    let base = scripted.map_or(String::new(), |b| {
        format!(" (the scripted {who}: {})", b.pooled.metric(metric))
    });
    if e.low > 0.05 {
        format!("It spends {e} of its steps outside the field [-1, 1]^2{base}.")
    } else {
        format!("It stays inside the field: outside in {e} of its steps{base}.")
    }
}

/// What the policies of `side` do when they play each other, next to the scripted baselines.
fn describe(s: &mut String, r: &Reproduction, side: Side) {
    let (Some(own), Some(vs_scripted_team), Some(scripted_vs_team), Some(ss)) = (
        r.cell(side, side),
        r.cell(side, Side::Scripted),
        r.cell(Side::Scripted, side),
        r.cell(Side::Scripted, Side::Scripted),
    ) else {
        let _ = writeln!(s, "No evaluation of these policies was run.\n");
        return;
    };
    let rep = &own.pooled.report;
    let _ = writeln!(
        s,
        "Playing each other (pooled over seeds): poacher caught {}, animal captured {}, \
         time-out {}; mean episode length {} steps.\n",
        rep.caught, rep.captured, rep.timeout, own.pooled.steps
    );
    let team = side_name(side, "team");
    let poacher = side_name(side, "poacher");
    // Poacher.
    let sp = vs_scripted_team.pooled.report.captured;
    let ss_captured = ss.pooled.report.captured;
    let _ = writeln!(
        s,
        "- **Poacher.** Against the {team}, {}. It is on an animal in {} of its steps (the \
         scripted poacher, which walks to the nearest animal and stays, against the same \
         team: {}); its longest hold on one animal reaches {} of the 20 steps a capture \
         needs, on average over episodes (scripted poacher: {}). Against the scripted team \
         it captures an animal in {sp} of episodes, the scripted poacher in {ss_captured} \
         ({} for the learned poacher). {} Mean speed {} (scripted poacher: {}).",
        approach(
            own,
            Metric::PoacherAnimal,
            Metric::PoacherAnimalStart,
            "the nearest animal"
        ),
        m(own, Metric::PoacherOnAnimal),
        m(scripted_vs_team, Metric::PoacherOnAnimal),
        m(own, Metric::CaptureProgress),
        m(scripted_vs_team, Metric::CaptureProgress),
        versus(sp, ss_captured),
        outside_sentence(
            own,
            Metric::PoacherOutside,
            "poacher",
            Some(scripted_vs_team)
        ),
        m(own, Metric::PoacherSpeed),
        m(scripted_vs_team, Metric::PoacherSpeed),
    );
    // Ranger.
    let caught_own = own.pooled.report.caught;
    let caught_scripted_team = vs_scripted_team.pooled.report.caught;
    let _ = writeln!(
        s,
        "- **Ranger.** Against the {poacher}, {}. The {team} catches that poacher in \
         {caught_own} of episodes; the scripted team, against the same poacher on the same \
         starting positions, in {caught_scripted_team} ({} for the learned team). Against \
         the scripted poacher the {team} catches in {} of episodes, the scripted team in {}. \
         {} Mean speed {} (scripted ranger: {}).",
        approach(
            own,
            Metric::RangerPoacher,
            Metric::RangerPoacherStart,
            "the poacher"
        ),
        versus(caught_own, caught_scripted_team),
        scripted_vs_team.pooled.report.caught,
        ss.pooled.report.caught,
        outside_sentence(own, Metric::RangerOutside, "ranger", Some(vs_scripted_team)),
        m(own, Metric::RangerSpeed),
        m(vs_scripted_team, Metric::RangerSpeed),
    );
    // UAV.
    let sees = own.pooled.metric(Metric::TeamSees);
    let sees_scripted = vs_scripted_team.pooled.metric(Metric::TeamSees);
    let _ = writeln!(
        s,
        "- **UAV.** With it the team sees the poacher in {sees} of steps; the scripted team \
         against the same poacher sees it in {sees_scripted} ({} for the learned team). Its \
         mean distance to the poacher is {} (scripted UAV: {}). {} Mean speed {} (scripted \
         UAV: {}).",
        versus(sees, sees_scripted),
        m(own, Metric::UavPoacher),
        m(vs_scripted_team, Metric::UavPoacher),
        outside_sentence(own, Metric::UavOutside, "UAV", Some(vs_scripted_team)),
        m(own, Metric::UavSpeed),
        m(vs_scripted_team, Metric::UavSpeed),
    );
    // Put together: the bullets above in a sentence, each clause chosen by its comparison.
    let pc = compare_distance(
        own.pooled.metric(Metric::PoacherAnimal),
        own.pooled.metric(Metric::PoacherAnimalStart),
    );
    let stays = compare(
        own.pooled.metric(Metric::PoacherOnAnimal),
        scripted_vs_team.pooled.metric(Metric::PoacherOnAnimal),
    );
    let mut poacher_does = match (pc, stays) {
        (Cmp::Lower, Cmp::Lower) => {
            "heads for the animals but stays on one far less than the scripted poacher"
        }
        (Cmp::Lower, _) => "walks to the animals",
        (Cmp::Unclear, Cmp::Lower) => {
            "keeps about its starting distance from the animals and rarely stays on one"
        }
        (Cmp::Unclear, _) => "keeps about its starting distance from the animals",
        (Cmp::Higher, _) => "moves away from the animals",
    }
    .to_string();
    if own.pooled.metric(Metric::PoacherOutside).low > 0.05 {
        poacher_does.push_str(" and often leaves the field");
    }
    let ranger_does = match compare_distance(
        own.pooled.metric(Metric::RangerPoacher),
        own.pooled.metric(Metric::RangerPoacherStart),
    ) {
        Cmp::Lower => "the ranger closes in on it",
        Cmp::Higher => "the ranger ends up further from it than it started",
        Cmp::Unclear => "the ranger stays at about its starting distance from it",
    };
    let sees_does = match compare(sees, sees_scripted) {
        Cmp::Lower => "the team sees it less often than the scripted team would",
        Cmp::Higher => "the team sees it more often than the scripted team would",
        Cmp::Unclear => "the team sees it about as often as the scripted team would",
    };
    let ending = if rep.timeout.low > 0.5 {
        format!(
            "; most of their games end by time-out ({}), with a catch in {} and a capture \
             in {}",
            rep.timeout, rep.caught, rep.captured
        )
    } else {
        format!(
            "; their games end with a catch in {}, a capture in {} and a time-out in {}",
            rep.caught, rep.captured, rep.timeout
        )
    };
    let _ = writeln!(
        s,
        "- **Put together.** The {poacher} {poacher_does}; {ranger_does}, and \
         {sees_does}{ending}."
    );
    // In short: each learned side against the other side's scripted baseline.
    let word = |v: Verdict| match v {
        Verdict::Better => "does clearly better than",
        Verdict::Worse => "does clearly worse than",
        Verdict::Unclear => "is not clearly different from",
    };
    let _ = writeln!(
        s,
        "- **In short.** Against the scripted poacher, the {team} {} the scripted team; \
         against the scripted team, the {poacher} {} the scripted poacher (each side judged \
         by its own original return, then by catch and capture rates, with 95% intervals).",
        word(team_verdict(&scripted_vs_team.pooled, &ss.pooled)),
        word(poacher_verdict(&vs_scripted_team.pooled, &ss.pooled)),
    );
    s.push('\n');
}

fn gif_line(s: &mut String, r: &Reproduction, id: ExperimentId) {
    let Some(g) = r.gifs.iter().find(|g| g.id == id) else {
        return;
    };
    let n = g.report.episodes;
    let count = |e: Estimate| (e.mean * n as f64).round() as usize;
    let h = g.half_extent;
    let view = if h > 1.0 {
        let beyond = if g.furthest > h {
            format!(
                "; an agent reaches {:.2} on an axis, so it leaves the picture for a while",
                g.furthest
            )
        } else {
            String::new()
        };
        format!(
            " The agents leave the field, so the camera shows [-{h}, {h}]^2 instead of the \
             original's [-1, 1]^2 (the field's border is drawn): the view that holds 95% of \
             their positions{beyond}."
        )
    } else if g.furthest > 1.0 {
        format!(
            " The camera is the original's [-1, 1]^2; an agent reaches {:.2} on an axis, \
             outside it, for a few steps.",
            g.furthest
        )
    } else {
        String::new()
    };
    let reward = if id == ExperimentId::RpuShaped {
        "shaped"
    } else {
        "original"
    };
    let _ = writeln!(
        s,
        "![{name} evaluation episodes]({file})\n\n[{file}]({file}): the first {n} evaluation \
         episodes of seed {seed}'s policies (trained on the {reward} reward) playing each \
         other, deterministic: {} caught, {} captured, {} time-outs. A blue border marks a \
         catch, a red one a capture.{view}\n",
        count(g.report.caught),
        count(g.report.captured),
        count(g.report.timeout),
        name = id.name(),
        file = g.file,
        seed = g.seed,
    );
}

fn task_2_3(s: &mut String, r: &Reproduction) {
    let _ = writeln!(s, "{}\n", SECTIONS[5]);
    gif_line(s, r, ExperimentId::Rpu);
    let _ = writeln!(
        s,
        "The policies trained on the original reward, measured over the cross-play episodes \
         (behaviour table above):\n"
    );
    describe(s, r, Side::Unshaped);
}

fn task_3_1(s: &mut String) {
    let w = ShapingWeights::default();
    let _ = writeln!(s, "{}\n", SECTIONS[6]);
    let _ = writeln!(
        s,
        "Designed in `crates/world/src/shaping.rs`. Agent `i` is trained on\n\n\
         `r_i + gamma * phi_i(s') - phi_i(s) + bonus_i(s')` (with `phi_i(s') = 0` when `s'` \
         ends the game),\n\n\
         where `r_i` is the original reward and `gamma` the learner's discount. The potential \
         part is potential-based shaping (Ng, Harada and Russell, 1999): it adds guidance \
         without changing which policies are optimal.\n"
    );
    let _ = writeln!(s, "| agent | potential `phi` | meant to teach |");
    let _ = writeln!(s, "|---|---|---|");
    let _ = writeln!(
        s,
        "| poacher | `-{} * d(poacher, nearest animal) + {} * progress` (progress: highest capture counter / 20) | walk to an animal and stay on it: each step held earns about {:.3} |",
        w.poacher_distance,
        w.poacher_progress,
        w.poacher_progress / 20.0
    );
    let _ = writeln!(
        s,
        "| ranger | `-{} * d(ranger, poacher)` while the team sees the poacher, else `-{} * {}` | close in on a seen poacher; spotting it pays the jump from the unseen value |",
        w.ranger_distance, w.ranger_distance, w.unseen_distance
    );
    let _ = writeln!(
        s,
        "| UAV | `-{} * d(uav, poacher)` while the team sees the poacher, else `-{} * {}` | lead the search and stay close enough to keep the poacher seen |",
        w.uav_distance, w.uav_distance, w.unseen_distance
    );
    let _ = writeln!(
        s,
        "\nPer-step bonuses (not potential-based, so kept small against the catch reward of \
         1): the UAV earns `+{}` for each step the poacher is inside its own sight (keeping it \
         in view is what lets the ranger see it); every agent pays `{}` for each step outside \
         the field `[-1, 1]^2` (nothing in the game stops agents wandering off, and exploring \
         there teaches nothing).\n",
        w.uav_in_sight, -w.out_of_field
    );
    let _ = writeln!(
        s,
        "Why it should help: the original reward is sparse. It pays only at a catch (+1 to the \
         team, -1 to the poacher) or a capture (-5 to the team, +1.25 to the poacher), so in \
         early training almost every episode pays nothing to anyone and the critics get no \
         signal to tell good moves from bad. The potentials give every step a signal pointing \
         toward the sparse events: closer to an animal for the poacher, closer to a seen \
         poacher for the ranger and UAV. Training uses the shaped reward only; every curve \
         and rate in this report is measured on the original reward.\n"
    );
}

fn verdict_word(v: Verdict) -> &'static str {
    match v {
        Verdict::Better => "shaped clearly better",
        Verdict::Worse => "shaped clearly worse",
        Verdict::Unclear => "no clear difference",
    }
}

/// How many seeds put `a` above `b` (point estimates).
fn seeds_higher(a: &CrossCell, b: &CrossCell, f: impl Fn(&Measured) -> f64) -> (usize, usize) {
    let n = a.per_seed.len().min(b.per_seed.len());
    let k = a
        .per_seed
        .iter()
        .zip(&b.per_seed)
        .filter(|((_, x), (_, y))| f(x) > f(y))
        .count();
    (k, n)
}

/// A behaviour measure of shaped (`a`) against unshaped (`b`) policies, with the direction
/// a shaping term pays for (`+1` higher, `-1` lower, `0` none).
struct Shift {
    cmp: Cmp,
    wanted: i8,
    line: String,
}

impl Shift {
    fn of(a: &CrossCell, b: &CrossCell, metric: Metric, wanted: i8, term: &str) -> Self {
        let (x, y) = (a.pooled.metric(metric), b.pooled.metric(metric));
        let cmp = if metric.is_fraction() {
            compare(x, y)
        } else {
            compare_distance(x, y)
        };
        let dir = match cmp {
            Cmp::Higher => "clearly higher",
            Cmp::Lower => "clearly lower",
            Cmp::Unclear => "no clear difference",
        };
        let fits = match (cmp, wanted) {
            (Cmp::Unclear, _) | (_, 0) => String::new(),
            (Cmp::Higher, 1) | (Cmp::Lower, -1) => format!(", the direction {term} pays for"),
            _ => format!(", against the direction {term} pays for"),
        };
        Self {
            cmp,
            wanted,
            line: format!(
                "{}: shaped {x}, unshaped {y} ({dir}{fits})",
                metric.describe()
            ),
        }
    }

    /// [`Shift::of`] for each `(metric, wanted, term)` of `table`.
    fn all(a: &CrossCell, b: &CrossCell, table: &[(Metric, i8, &str)]) -> Vec<Self> {
        table
            .iter()
            .map(|&(metric, wanted, term)| Self::of(a, b, metric, wanted, term))
            .collect()
    }

    fn with_shaping(&self) -> bool {
        matches!((self.cmp, self.wanted), (Cmp::Higher, 1) | (Cmp::Lower, -1))
    }

    fn against_shaping(&self) -> bool {
        matches!((self.cmp, self.wanted), (Cmp::Higher, -1) | (Cmp::Lower, 1))
    }
}

/// The answer for one side: which opponents it does clearly better or worse against.
fn side_answer(list: &[(Side, Verdict)], who: &str, opp: &str) -> String {
    let names = |v: Verdict| -> Vec<String> {
        list.iter()
            .filter(|(_, x)| *x == v)
            .map(|(o, _)| match o {
                Side::Scripted => format!("the scripted {opp} (the same fixed opponent for both)"),
                _ => format!("the {}", side_name(*o, opp)),
            })
            .collect()
    };
    let (better, worse, unclear) = (
        names(Verdict::Better),
        names(Verdict::Worse),
        names(Verdict::Unclear),
    );
    let vs_scripted = list
        .iter()
        .find(|(o, _)| *o == Side::Scripted)
        .map(|(_, v)| *v);
    let lead = match (better.is_empty(), worse.is_empty(), vs_scripted) {
        (true, true, _) => {
            return format!(
                "For the {who}: the data show no clear difference between shaped and unshaped \
                 training against any {opp}."
            );
        }
        (false, true, Some(Verdict::Better)) => "yes",
        (false, true, _) => "only partly",
        (true, false, _) => "no",
        (false, false, _) => "mixed",
    };
    let mut parts = Vec::new();
    let subject = format!("the shaped {who} does clearly");
    if !better.is_empty() {
        parts.push(format!(
            "{subject} better than the unshaped one against {}",
            join_and(&better)
        ));
    }
    if !worse.is_empty() {
        let lead = if parts.is_empty() {
            format!("{subject} worse than the unshaped one")
        } else {
            "clearly worse".to_string()
        };
        parts.push(format!("{lead} against {}", join_and(&worse)));
    }
    if !unclear.is_empty() {
        parts.push(format!(
            "no clear difference against {}",
            join_and(&unclear)
        ));
    }
    format!("For the {who}: {lead}. {}.", upper_first(&parts.join("; ")))
}

fn upper_first(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

/// A side of the ranger_poacher_uav game, for the tables that set its shaped policies
/// against its unshaped ones.
#[derive(Clone, Copy)]
enum Role {
    Team,
    Poacher,
}

impl Role {
    /// Its name, and its opponent's.
    fn names(self) -> (&'static str, &'static str) {
        match self {
            Role::Team => ("team", "poacher"),
            Role::Poacher => ("poacher", "team"),
        }
    }

    /// The names of its good and its bad outcome.
    fn outcome_names(self) -> (&'static str, &'static str) {
        match self {
            Role::Team => ("caught", "captured"),
            Role::Poacher => ("captured", "caught"),
        }
    }

    /// Its good outcome's rate, its bad outcome's and its return in `m`.
    fn figures(self, m: &Measured) -> (Estimate, Estimate, Estimate) {
        match self {
            Role::Team => (m.report.caught, m.report.captured, m.report.returns[1]),
            Role::Poacher => (m.report.captured, m.report.caught, m.report.returns[0]),
        }
    }

    /// Whether `a` is clearly better than `b` for this side.
    fn verdict(self, a: &Measured, b: &Measured) -> Verdict {
        match self {
            Role::Team => team_verdict(a, b),
            Role::Poacher => poacher_verdict(a, b),
        }
    }

    /// The cross-play cells of this side's unshaped and its shaped policies against
    /// `opponent`, when both were played.
    fn against(self, r: &Reproduction, opponent: Side) -> Option<(&CrossCell, &CrossCell)> {
        let cell = |own| match self {
            Role::Team => r.cell(opponent, own),
            Role::Poacher => r.cell(own, opponent),
        };
        Some((cell(Side::Unshaped)?, cell(Side::Shaped)?))
    }
}

/// Writes the table of `role`'s shaped against its unshaped policies, a row for each
/// opponent both met: each opponent with its verdict and in how many of how many seeds the
/// shaped side's good outcome is the higher.
fn shaped_against_unshaped(
    s: &mut String,
    r: &Reproduction,
    role: Role,
) -> Vec<(Side, Verdict, usize, usize)> {
    let (who, opp) = role.names();
    let (good, bad) = role.outcome_names();
    let _ = writeln!(
        s,
        "| {opp} | {good}: unshaped {who} | {good}: shaped {who} | {bad}: unshaped {who} | \
         {bad}: shaped {who} | {who} return: unshaped | {who} return: shaped | seeds | verdict |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    for o in [Side::Scripted, Side::Unshaped, Side::Shaped] {
        let Some((u, sh)) = role.against(r, o) else {
            continue;
        };
        let v = role.verdict(&sh.pooled, &u.pooled);
        let (k, n) = seeds_higher(sh, u, |m| role.figures(m).0.mean);
        let ((ug, ub, ur), (sg, sb, sr)) = (role.figures(&u.pooled), role.figures(&sh.pooled));
        let _ = writeln!(
            s,
            "| {} | {ug} | {sg} | {ub} | {sb} | {ur} | {sr} | {k} of {n} | {} |",
            side_name(o, opp),
            verdict_word(v)
        );
        rows.push((o, v, k, n));
    }
    rows
}

fn task_3_4(s: &mut String, r: &Reproduction) {
    let _ = writeln!(s, "{}\n", SECTIONS[7]);
    gif_line(s, r, ExperimentId::RpuShaped);
    let _ = writeln!(
        s,
        "The policies trained on the shaped reward, measured like those of Task 2.3:\n"
    );
    describe(s, r, Side::Shaped);

    let _ = writeln!(
        s,
        "Below, shaped and unshaped policies face the same opponent on the same episodes \
         (pooled over seeds). A side counts as clearly better when its own original return \
         is higher with non-overlapping 95% intervals or, returns not clearly apart, its good \
         outcome (a catch for the team, a capture for the poacher) is clearly more frequent \
         without its bad outcome being clearly more frequent. *Seeds*: in how many training \
         seeds the shaped side's rate of its good outcome is the higher.\n"
    );
    // Each side: shaped against unshaped, against each opponent.
    let _ = writeln!(s, "**The team** against each poacher:\n");
    let team_rows = shaped_against_unshaped(s, r, Role::Team);
    let _ = writeln!(s, "\n**The poacher** against each team:\n");
    let poacher_rows = shaped_against_unshaped(s, r, Role::Poacher);
    let team: Vec<(Side, Verdict)> = team_rows.iter().map(|&(p, v, _, _)| (p, v)).collect();
    let poacher: Vec<(Side, Verdict)> = poacher_rows.iter().map(|&(t, v, _, _)| (t, v)).collect();
    s.push('\n');

    // The learning curves, which mix both sides' learning.
    let finals = (
        r.experiment(ExperimentId::Rpu)
            .and_then(|e| e.final_rewards()),
        r.experiment(ExperimentId::RpuShaped)
            .and_then(|e| e.final_rewards()),
    );
    if let (Some(fu), Some(fs)) = finals {
        let names = GameName::RangerPoacherUav.agent_names();
        let mut parts = Vec::new();
        for i in [0, 1] {
            let (a, b) = (fs[i], fu[i]);
            let how = if a[1] > b[2] {
                "higher than every unshaped seed"
            } else if a[2] < b[1] {
                "lower than every unshaped seed"
            } else {
                "the spreads overlap"
            };
            parts.push(format!(
                "{} {} shaped against {} unshaped ({how})",
                names[i],
                spread(&a),
                spread(&b)
            ));
        }
        let _ = writeln!(
            s,
            "**The learning curves** (final block, original reward, mean [min, max] over \
             seeds): {}. In self-play a side's reward depends on how well the other side \
             learned too, so the cross-play against the fixed scripted opponents above is the \
             cleaner test.\n",
            parts.join("; ")
        );
    }

    // The answer.
    let _ = writeln!(s, "**Answer.**\n");
    let mut team_line = side_answer(&team, "team", "poacher");
    let scripted_clear = team
        .iter()
        .any(|(p, v)| *p == Side::Scripted && *v != Verdict::Unclear);
    if let Some((_, _, k, n)) = team_rows.iter().find(|(p, _, _, _)| *p == Side::Scripted)
        && scripted_clear
    {
        let _ = write!(
            team_line,
            " Against the scripted poacher the shaped team's catch rate is the higher in \
                 {k} of {n} training seeds."
        );
    }
    let _ = writeln!(s, "- {team_line}");
    let _ = writeln!(s, "- {}", side_answer(&poacher, "poacher", "team"));
    s.push('\n');

    // Why: what the shaped policies do differently, against the same scripted opponent.
    let _ = writeln!(s, "**Why, as far as the data show.**\n");
    if let Some((u, sh)) = Role::Team.against(r, Side::Scripted) {
        let shifts = Shift::all(
            sh,
            u,
            &[
                (
                    Metric::TeamSees,
                    1,
                    "the UAV's in-sight bonus and the potentials' jump on spotting the poacher",
                ),
                (Metric::RangerPoacher, -1, "the ranger's potential"),
                (Metric::UavPoacher, -1, "the UAV's potential"),
                (Metric::RangerOutside, -1, "the out-of-field penalty"),
                (Metric::UavOutside, -1, "the out-of-field penalty"),
            ],
        );
        let _ = writeln!(s, "The teams against the scripted poacher:\n");
        for x in &shifts {
            let _ = writeln!(s, "- {}.", x.line);
        }
        let with = shifts.iter().filter(|x| x.with_shaping()).count();
        let against = shifts.iter().filter(|x| x.against_shaping()).count();
        let verdict = team
            .iter()
            .find(|(p, _)| *p == Side::Scripted)
            .map(|(_, v)| *v);
        let (cu, cs) = (u.pooled.report.caught, sh.pooled.report.caught);
        let _ = write!(
            s,
            "\nOf these {} measures, {with} moved clearly in the direction the shaping pays \
             for and {against} clearly against it.",
            shifts.len()
        );
        match verdict {
            Some(Verdict::Better) if with > against => {
                let _ = write!(
                    s,
                    " Together with the catch rate against this same poacher ({cs} shaped, \
                     {cu} unshaped), this is how the shaping seems to help the team: its dense \
                     terms pay at every step for what makes a catch possible (seeing the \
                     poacher, closing in, staying on the field), where the original reward \
                     pays only at the catch itself."
                );
            }
            Some(Verdict::Better) => {
                let _ = write!(
                    s,
                    " The shaped team catches more ({cs} against {cu}), but these measures do \
                     not show it doing clearly more of what the shaping pays for, so the data \
                     do not say why."
                );
            }
            Some(Verdict::Worse) => {
                let _ = write!(
                    s,
                    " The shaped team still does clearly worse against this poacher (catch \
                     rate {cs} against {cu})."
                );
            }
            _ if with > 0 => {
                let _ = write!(
                    s,
                    " The behaviour changed, but the outcome against this poacher did not \
                     change clearly (catch rate {cs} against {cu})."
                );
            }
            _ => {}
        }
        s.push_str("\n\n");
    }
    if let Some((u, sh)) = Role::Poacher.against(r, Side::Scripted) {
        let shifts = Shift::all(
            sh,
            u,
            &[
                (
                    Metric::PoacherAnimal,
                    -1,
                    "the poacher's distance potential",
                ),
                (Metric::PoacherOnAnimal, 1, "the poacher's progress term"),
                (Metric::CaptureProgress, 1, "the poacher's progress term"),
                (Metric::PoacherOutside, -1, "the out-of-field penalty"),
            ],
        );
        let context = Shift::all(
            sh,
            u,
            &[(Metric::TeamSees, 0, ""), (Metric::RangerPoacher, 0, "")],
        );
        let _ = writeln!(s, "The poachers against the scripted team:\n");
        for x in shifts.iter().chain(&context) {
            let _ = writeln!(s, "- {}.", x.line);
        }
        let near = shifts[0].cmp == Cmp::Lower;
        let caught = compare(sh.pooled.report.caught, u.pooled.report.caught);
        let seen = context[0].cmp == Cmp::Higher;
        let closer = context[1].cmp == Cmp::Lower;
        let (cs, cu) = (sh.pooled.report.caught, u.pooled.report.caught);
        let (ps, pu) = (sh.pooled.report.captured, u.pooled.report.captured);
        if near && caught == Cmp::Higher && (seen || closer) {
            let _ = write!(
                s,
                "\nThe shaped poacher stays nearer the animals, as its shaping pays for; the \
                 scripted ranger patrols the animals whenever the team does not see the \
                 poacher, and the shaped poacher is {}caught clearly more often ({cs} against \
                 {cu}). Its shaping terms say nothing about the team. It captures in {ps} of \
                 episodes (unshaped: {pu}, {}).",
                match (seen, closer) {
                    (true, true) => "seen more, has the ranger closer, and is ",
                    (true, false) => "seen more and ",
                    _ => "has the ranger closer and is ",
                },
                versus(ps, pu)
            );
        } else {
            let _ = write!(
                s,
                "\nAgainst the scripted team the shaped poacher is caught in {cs} of episodes \
                 (unshaped: {cu}) and captures in {ps} (unshaped: {pu})."
            );
        }
        s.push_str("\n\n");
    }
    let _ = writeln!(
        s,
        "The shaped reward the learners maximised is summarised under Learning curves; it is \
         measured in self-play, where it also depends on how the opponent learned, so it is \
         not used for these verdicts.\n"
    );
}

fn files(s: &mut String, r: &Reproduction) {
    let _ = writeln!(s, "{}\n", SECTIONS[8]);
    for e in &r.experiments {
        let n = e.experiment.id.name();
        let _ = writeln!(
            s,
            "- [{n}.png]({n}.png), [{n}.csv]({n}.csv): learning curve and its data (columns: {}).",
            super::curve_csv_header(e.experiment.params.scenario).join(", ")
        );
    }
    for g in &r.gifs {
        let _ = writeln!(s, "- [{f}]({f}): evaluation episodes.", f = g.file);
    }
    let _ = writeln!(
        s,
        "- [crossplay.csv](crossplay.csv): every matchup per seed and pooled: outcome rates, \
         returns and behaviour, each with its 95% interval."
    );
    let _ = writeln!(
        s,
        "- [summary.csv](summary.csv): final rewards per agent beside the original's."
    );
    let _ = writeln!(
        s,
        "- [times.csv](times.csv): wall time of each training seed (with its episodes and steps), each experiment, the evaluation and the whole run."
    );
    for e in &r.experiments {
        for run in &e.runs {
            let rel = run
                .dir()
                .strip_prefix(&r.out)
                .map(|p| p.display().to_string())
                .unwrap_or_else(|_| run.dir().display().to_string());
            let _ = writeln!(
                s,
                "- [{rel}/]({rel}/): the {} run of seed {} (params.yaml, curve.csv, pickles, checkpoint, policy.safetensors).",
                e.experiment.id.name(),
                run.seed
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est(mean: f64, half: f64) -> Estimate {
        Estimate {
            mean,
            low: mean - half,
            high: mean + half,
        }
    }

    #[test]
    fn differences_need_separate_intervals() {
        assert_eq!(compare(est(0.5, 0.1), est(0.2, 0.1)), Cmp::Higher);
        assert_eq!(compare(est(0.2, 0.1), est(0.5, 0.1)), Cmp::Lower);
        assert_eq!(compare(est(0.3, 0.1), est(0.2, 0.1)), Cmp::Unclear);
    }

    #[test]
    fn verdicts_follow_return_then_rates() {
        use Cmp::*;
        assert_eq!(side_verdict(Higher, Lower, Higher), Verdict::Better);
        assert_eq!(side_verdict(Unclear, Higher, Unclear), Verdict::Better);
        assert_eq!(side_verdict(Unclear, Higher, Higher), Verdict::Unclear);
        assert_eq!(side_verdict(Unclear, Unclear, Lower), Verdict::Better);
        assert_eq!(side_verdict(Unclear, Lower, Unclear), Verdict::Worse);
        assert_eq!(side_verdict(Unclear, Unclear, Unclear), Verdict::Unclear);
    }
}
