//! The assignment reproduced in one call: its three experiments over several seeds, the
//! learning-curve plots with the original code's curves overlaid, the two GIFs, a cross-play
//! table of every trained team against every other and the scripted baselines, and a report
//! whose every number and claim comes from those measurements.
//!
//! ```text
//! <out>/simple.png, ranger_poacher_uav.png, ranger_poacher_uav_shaped.png   the curves
//! <out>/simple.csv, ranger_poacher_uav.csv, ranger_poacher_uav_shaped.csv   their data
//! <out>/ranger_poacher_uav.gif, ranger_poacher_uav_shaped.gif               evaluation episodes
//! <out>/crossplay.csv     outcome rates and behaviour, per seed and pooled
//! <out>/summary.csv       final rewards per agent beside the original's
//! <out>/times.csv         wall time of each seed and stage
//! <out>/report.md         the write-up
//! <out>/runs/<experiment>-seed<k>/   each training run's folder
//! ```

pub mod measure;
pub mod reference;
pub mod report;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use maddpg_world::play::{play_episode, record_gif};
use maddpg_world::policy::BuiltinPolicy;
use maddpg_world::render::{Camera, DEFAULT_FRAME_DELAY_CS};
use maddpg_world::{AgentId, Env, GameName};

use crate::eval::{EvalError, EvalReport, PolicySource, build_policy};
use crate::study::{SeedRun, across_seeds, train_seeds};
use maddpg_learn::files::write_atomic;
use maddpg_learn::plot::{AGENT_COLORS, PlotError, PlotSpec, Series, plot_png};
use maddpg_learn::run::RunError;
use maddpg_learn::settings::{RewardChoice, TrainParams};
use maddpg_learn::train::TrainObserver;

use measure::{EpisodeRecord, Measured, Metric, play_measured};
use reference::{RefBlock, original_curve};

/// Size of the learning-curve PNGs in pixels.
pub const PLOT_SIZE: (u32, u32) = (1000, 600);

/// Per block: episode and, per agent, `[mean, min, max]` over seeds.
pub type SeedCurve = Vec<(u64, Vec<[f64; 3]>)>;

/// The assignment's three experiments.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ExperimentId {
    /// Task 2.1: `simple`.
    Simple,
    /// Task 2.2: `ranger_poacher_uav` on the original reward.
    Rpu,
    /// Task 3.3: `ranger_poacher_uav` trained on the shaped reward.
    RpuShaped,
}

impl ExperimentId {
    /// All three, in the assignment's order.
    pub const ALL: [ExperimentId; 3] = [
        ExperimentId::Simple,
        ExperimentId::Rpu,
        ExperimentId::RpuShaped,
    ];

    /// File stem of its plot, CSV and run folders.
    pub fn name(self) -> &'static str {
        match self {
            ExperimentId::Simple => "simple",
            ExperimentId::Rpu => "ranger_poacher_uav",
            ExperimentId::RpuShaped => "ranger_poacher_uav_shaped",
        }
    }

    /// The assignment task it answers.
    pub fn task(self) -> &'static str {
        match self {
            ExperimentId::Simple => "Task 2.1",
            ExperimentId::Rpu => "Task 2.2",
            ExperimentId::RpuShaped => "Task 3.3",
        }
    }

    /// The game.
    pub fn game(self) -> GameName {
        match self {
            ExperimentId::Simple => GameName::Simple,
            _ => GameName::RangerPoacherUav,
        }
    }

    /// The experiment that trains `game` on its original reward, if there is one.
    pub fn of_game(game: GameName) -> Option<ExperimentId> {
        Self::ALL
            .into_iter()
            .find(|id| id.game() == game && id.reward() == RewardChoice::Original)
    }

    /// The reward trained on.
    pub fn reward(self) -> RewardChoice {
        match self {
            ExperimentId::RpuShaped => RewardChoice::Shaped,
            _ => RewardChoice::Original,
        }
    }
}

/// One experiment: what it is and its training parameters (the seed is set per run).
#[derive(Clone, Debug)]
pub struct Experiment {
    /// Which experiment.
    pub id: ExperimentId,
    /// Training parameters.
    pub params: TrainParams,
}

/// What to run.
#[derive(Clone, Debug)]
pub struct Plan {
    /// `full` or `quick`, for the report.
    pub variant: &'static str,
    /// Training seeds of every experiment.
    pub seeds: Vec<u64>,
    /// The three experiments.
    pub experiments: Vec<Experiment>,
    /// Evaluation episodes per matchup and seed.
    pub eval_episodes: usize,
    /// The evaluation episodes of training seed `s` are stream `eval_seed + s`.
    pub eval_seed: u64,
    /// Episodes in each GIF.
    pub gif_episodes: usize,
    /// Threads for the evaluation.
    pub threads: usize,
}

fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

impl Plan {
    /// The assignment as it asks: 5000 episodes of `simple`, 3000 of `ranger_poacher_uav` with
    /// and without shaping, the original's parameters otherwise, seeds 0, 1, 2.
    pub fn full() -> Self {
        let rpu = TrainParams::for_game(GameName::RangerPoacherUav);
        Self {
            variant: "full",
            seeds: vec![0, 1, 2],
            experiments: vec![
                Experiment {
                    id: ExperimentId::Simple,
                    params: TrainParams::for_game(GameName::Simple),
                },
                Experiment {
                    id: ExperimentId::Rpu,
                    params: rpu.clone(),
                },
                Experiment {
                    id: ExperimentId::RpuShaped,
                    params: TrainParams {
                        reward: RewardChoice::Shaped,
                        ..rpu
                    },
                },
            ],
            eval_episodes: 1000,
            eval_seed: 777,
            gif_episodes: 5,
            threads: default_threads(),
        }
    }

    /// A few-second smoke version: 2 seeds, short runs with small blocks and batches, few
    /// evaluation episodes. Its numbers mean nothing; its files have the full run's shape.
    pub fn quick() -> Self {
        let mut plan = Self::full();
        plan.variant = "quick";
        plan.seeds = vec![0, 1];
        for e in &mut plan.experiments {
            let p = &mut e.params;
            p.episodes = match e.id {
                ExperimentId::Simple => 300,
                _ => 200,
            };
            p.save_rate = 50;
            p.batch_size = 64;
        }
        plan.eval_episodes = 40;
        plan.gif_episodes = 2;
        plan
    }

    /// The experiment `id`.
    pub fn experiment(&self, id: ExperimentId) -> Option<&Experiment> {
        self.experiments.iter().find(|e| e.id == id)
    }

    /// Checks the plan before anything runs.
    pub fn validate(&self) -> Result<(), ReproduceError> {
        let bad = |m: String| Err(ReproduceError::Plan(m));
        if self.seeds.is_empty() {
            return bad("give at least one seed (e.g. --seeds 0,1,2)".into());
        }
        let mut sorted = self.seeds.clone();
        sorted.sort_unstable();
        sorted.dedup();
        if sorted.len() != self.seeds.len() {
            return bad(format!(
                "seeds {:?} repeat a seed; give each once",
                self.seeds
            ));
        }
        if self.eval_episodes == 0 {
            return bad(
                "evaluation needs at least 1 episode per matchup (e.g. --eval-episodes 1000)"
                    .into(),
            );
        }
        if self.gif_episodes == 0 {
            return bad("each GIF needs at least 1 episode (e.g. --gif-episodes 5)".into());
        }
        for id in ExperimentId::ALL {
            let Some(e) = self.experiment(id) else {
                return bad(format!("the plan has no experiment '{}'", id.name()));
            };
            if e.params.scenario != id.game() || e.params.reward != id.reward() {
                return bad(format!(
                    "experiment '{}' must train {} on reward {}",
                    id.name(),
                    id.game(),
                    id.reward()
                ));
            }
            e.params.validate().map_err(|err| {
                ReproduceError::Plan(format!("experiment '{}': {err}", id.name()))
            })?;
        }
        Ok(())
    }
}

/// Who plays a side of a cross-play matchup.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    /// The policies trained on the original reward.
    Unshaped,
    /// The policies trained on the shaped reward.
    Shaped,
    /// The scripted baseline.
    Scripted,
}

impl Side {
    /// All three, in table order.
    pub const ALL: [Side; 3] = [Side::Unshaped, Side::Shaped, Side::Scripted];

    /// Name in tables and CSV.
    pub fn label(self) -> &'static str {
        match self {
            Side::Unshaped => "unshaped",
            Side::Shaped => "shaped",
            Side::Scripted => "scripted",
        }
    }

    fn source(self, unshaped: &Path, shaped: &Path) -> PolicySource {
        match self {
            Side::Unshaped => PolicySource::Run(unshaped.to_path_buf()),
            Side::Shaped => PolicySource::Run(shaped.to_path_buf()),
            Side::Scripted => PolicySource::Builtin(BuiltinPolicy::Scripted),
        }
    }
}

/// A finished experiment.
#[derive(Clone, Debug)]
pub struct ExperimentResult {
    /// What ran.
    pub experiment: Experiment,
    /// Each seed's run.
    pub runs: Vec<SeedRun>,
    /// Wall-clock seconds of all its seeds.
    pub wall_seconds: f64,
    /// Learning curve on the original reward, over seeds.
    pub curve: SeedCurve,
    /// Learning curve of the reward trained on, when it is the shaped one.
    pub trained_curve: Option<SeedCurve>,
    /// The original code's curve.
    pub reference: Vec<RefBlock>,
}

impl ExperimentResult {
    /// The last block of the curve: per agent `[mean, min, max]` over seeds.
    pub fn final_rewards(&self) -> Option<&[[f64; 3]]> {
        self.curve.last().map(|(_, a)| a.as_slice())
    }
}

/// One poacher against one ranger/UAV team.
#[derive(Clone, Debug)]
pub struct CrossCell {
    /// The poacher.
    pub poacher: Side,
    /// The ranger and UAV.
    pub team: Side,
    /// Per training seed (whose runs play the learned sides).
    pub per_seed: Vec<(u64, Measured)>,
    /// The episodes of every seed together.
    pub pooled: Measured,
}

/// A GIF of evaluation episodes.
#[derive(Clone, Debug)]
pub struct GifResult {
    /// The experiment whose policies play.
    pub id: ExperimentId,
    /// The file, relative to the output folder.
    pub file: String,
    /// The training seed of the policies.
    pub seed: u64,
    /// Its episodes' outcomes.
    pub report: EvalReport,
    /// The camera shows `[-half_extent, half_extent]^2`.
    pub half_extent: f64,
    /// The largest `|x|` or `|y|` any agent reached in these episodes.
    pub furthest: f64,
}

/// Everything measured.
#[derive(Clone, Debug)]
pub struct Reproduction {
    /// What was run.
    pub plan: Plan,
    /// The output folder.
    pub out: PathBuf,
    /// The experiments, in the plan's order.
    pub experiments: Vec<ExperimentResult>,
    /// Every poacher against every team.
    pub crossplay: Vec<CrossCell>,
    /// The two GIFs.
    pub gifs: Vec<GifResult>,
    /// Seconds of evaluation (cross-play and GIFs).
    pub eval_seconds: f64,
    /// Seconds from start to the report.
    pub total_seconds: f64,
}

impl Reproduction {
    /// The result of experiment `id`.
    pub fn experiment(&self, id: ExperimentId) -> Option<&ExperimentResult> {
        self.experiments.iter().find(|e| e.experiment.id == id)
    }

    /// The cross-play cell of `poacher` against `team`.
    pub fn cell(&self, poacher: Side, team: Side) -> Option<&CrossCell> {
        self.crossplay
            .iter()
            .find(|c| c.poacher == poacher && c.team == team)
    }
}

/// What went wrong; each names the file or setting and what to do.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    /// The plan is inconsistent.
    #[error("{0}")]
    Plan(String),
    /// Training or a run folder failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// Evaluation failed.
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// A plot could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// A file could not be written.
    #[error("{path}: {doing}{source}; check that the folder is writable and the disk is not full")]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// What was being done, as the message's start (`cannot create folder: `), or empty.
        doing: &'static str,
        /// The system's error.
        #[source]
        source: std::io::Error,
    },
    /// The built-in reference curves are unreadable (a broken build).
    #[error("{source_file}: {message}")]
    Reference {
        /// The reference file it was built from.
        source_file: &'static str,
        /// What is wrong with it.
        message: String,
    },
}

fn write_err(path: &Path, source: std::io::Error) -> ReproduceError {
    write_err_doing(path, "", source)
}

fn write_err_doing(path: &Path, doing: &'static str, source: std::io::Error) -> ReproduceError {
    ReproduceError::Write {
        path: path.to_path_buf(),
        doing,
        source,
    }
}

/// What the reproduction reports while it runs.
pub trait Progress {
    /// Training of `experiment` with `seed` starts; the returned observer sees it.
    fn training(&mut self, _experiment: &Experiment, _seed: u64) -> Box<dyn TrainObserver> {
        Box::new(())
    }
    /// A seed of `experiment` finished.
    fn trained(&mut self, _experiment: &Experiment, _run: &SeedRun) {}
    /// An experiment finished (all seeds) after `seconds`.
    fn experiment_done(&mut self, _experiment: &Experiment, _seconds: f64) {}
    /// A new stage starts.
    fn stage(&mut self, _message: &str) {}
    /// `done` of `total` evaluation jobs have finished.
    fn evaluated(&mut self, _done: usize, _total: usize) {}
}

impl Progress for () {}

/// Runs `plan` into `out` and writes every file; returns what was measured.
pub fn reproduce(
    plan: &Plan,
    out: &Path,
    progress: &mut dyn Progress,
) -> Result<Reproduction, ReproduceError> {
    let start = Instant::now();
    plan.validate()?;
    std::fs::create_dir_all(out).map_err(|e| write_err_doing(out, "cannot create folder: ", e))?;
    let runs_dir = out.join("runs");

    let mut experiments = Vec::new();
    for id in ExperimentId::ALL {
        let Some(exp) = plan.experiment(id) else {
            continue;
        };
        experiments.push(train_experiment(exp, &plan.seeds, &runs_dir, progress)?);
    }

    progress.stage("writing learning curves");
    for r in &experiments {
        write_curve_files(r, out)?;
    }

    let eval_start = Instant::now();
    let dirs = |id: ExperimentId| -> Vec<PathBuf> {
        experiments
            .iter()
            .find(|e| e.experiment.id == id)
            .map(|e| e.runs.iter().map(|r| r.dir().to_path_buf()).collect())
            .unwrap_or_default()
    };
    let (unshaped, shaped) = (dirs(ExperimentId::Rpu), dirs(ExperimentId::RpuShaped));
    let max_len = plan
        .experiment(ExperimentId::Rpu)
        .map_or(50, |e| e.params.max_episode_len);

    progress.stage("recording GIFs");
    let mut gifs = Vec::new();
    for (id, runs) in [
        (ExperimentId::Rpu, &unshaped),
        (ExperimentId::RpuShaped, &shaped),
    ] {
        let Some(dir) = runs.first() else { continue };
        gifs.push(record_gif_of(plan, id, dir, max_len, out)?);
    }

    progress.stage("cross-play: every poacher against every team");
    let crossplay = crossplay_table(plan, &unshaped, &shaped, max_len, progress)?;
    let eval_seconds = eval_start.elapsed().as_secs_f64();

    write_crossplay_csv(&crossplay, &out.join("crossplay.csv"))?;
    write_summary_csv(&experiments, &out.join("summary.csv"))?;
    let mut result = Reproduction {
        plan: plan.clone(),
        out: out.to_path_buf(),
        experiments,
        crossplay,
        gifs,
        eval_seconds,
        total_seconds: 0.0,
    };
    result.total_seconds = start.elapsed().as_secs_f64();
    write_times_csv(&result, &out.join("times.csv"))?;
    let md = report::render(&result);
    let path = out.join("report.md");
    write_atomic(&path, md.as_bytes()).map_err(|e| write_err(&path, e))?;
    Ok(result)
}

/// The widest view a GIF gets; agents beyond it leave the picture.
pub const GIF_MAX_HALF_EXTENT: f64 = 3.0;

/// Plays the first `plan.gif_episodes` evaluation episodes of seed `plan.seeds[0]` with the
/// policies in `dir` for every agent and writes them as a GIF. The episodes are played once
/// to size the camera: the original's view is [-1, 1]^2, and learned agents may leave it.
fn record_gif_of(
    plan: &Plan,
    id: ExperimentId,
    dir: &Path,
    max_len: u32,
    out: &Path,
) -> Result<GifResult, ReproduceError> {
    let game = GameName::RangerPoacherUav;
    let seed = plan.eval_seed.wrapping_add(plan.seeds[0]);
    let policies = || {
        (0..3)
            .map(|i| {
                build_policy(
                    &PolicySource::Run(dir.to_path_buf()),
                    game,
                    AgentId(i),
                    false,
                    seed.wrapping_add(1 + i as u64),
                )
            })
            .collect::<Result<Vec<_>, _>>()
    };
    // How far from the centre each agent is at each state, on the worse axis.
    let mut reach: Vec<f64> = Vec::new();
    {
        let mut pols = policies()?;
        let mut env = Env::new(game, seed, max_len);
        for _ in 0..plan.gif_episodes {
            play_episode(&mut env, &mut pols, |g, _| {
                for b in g.world().agents() {
                    reach.push(b.pos.x.abs().max(b.pos.y.abs()));
                }
            });
        }
    }
    reach.retain(|v| v.is_finite());
    reach.sort_by(f64::total_cmp);
    let furthest = reach.last().copied().unwrap_or(1.0);
    // Fit 95% of the agents' positions: one agent far away for a moment would otherwise
    // shrink everything else to a few pixels.
    let p95 = reach
        .get((reach.len() as f64 * 0.95) as usize)
        .copied()
        .unwrap_or(furthest);
    let half_extent = if p95 <= 1.0 {
        1.0
    } else {
        (((p95 + 0.1) * 4.0).ceil() / 4.0).clamp(1.0, GIF_MAX_HALF_EXTENT)
    };
    // Keep the field near its usual size in pixels as the view widens.
    let side = ((500.0 * half_extent) as u32).clamp(700, 1000);
    let camera = Camera {
        width: side,
        height: side,
        half_extent,
    };
    let file = format!("{}.gif", id.name());
    let mut pols = policies()?;
    let mut env = Env::new(game, seed, max_len);
    let outcomes = record_gif(
        &mut env,
        &mut pols,
        plan.gif_episodes,
        &out.join(&file),
        camera,
        DEFAULT_FRAME_DELAY_CS,
    )
    .map_err(EvalError::from)?;
    Ok(GifResult {
        id,
        file,
        seed: plan.seeds[0],
        report: EvalReport::from_outcomes(game, &outcomes),
        half_extent,
        furthest,
    })
}

fn train_experiment(
    exp: &Experiment,
    seeds: &[u64],
    runs_dir: &Path,
    progress: &mut dyn Progress,
) -> Result<ExperimentResult, ReproduceError> {
    let start = Instant::now();
    let mut runs = Vec::with_capacity(seeds.len());
    // One seed per call, so progress can report each seed as it finishes.
    for &seed in seeds {
        let mut observer = |s: u64| progress.training(exp, s);
        let mut done = train_seeds(&exp.params, exp.id.name(), &[seed], runs_dir, &mut observer)?;
        if let Some(run) = done.pop() {
            progress.trained(exp, &run);
            runs.push(run);
        }
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    progress.experiment_done(exp, wall_seconds);
    let trained_curve = if exp.params.reward == RewardChoice::Shaped {
        let mut shaped_runs = Vec::with_capacity(runs.len());
        for r in &runs {
            let ck = maddpg_learn::run::read_checkpoint(r.dir())?;
            let blocks = ck
                .shaped_log
                .map(|l| l.blocks().to_vec())
                .unwrap_or_default();
            shaped_runs.push(SeedRun {
                blocks,
                ..r.clone()
            });
        }
        Some(across_seeds(&shaped_runs))
    } else {
        None
    };
    Ok(ExperimentResult {
        curve: across_seeds(&runs),
        trained_curve,
        reference: original_curve(exp.params.scenario).map_err(|message| {
            ReproduceError::Reference {
                source_file: reference::ORIGINAL_CURVES_SOURCE,
                message,
            }
        })?,
        experiment: exp.clone(),
        runs,
        wall_seconds,
    })
}

/// The header of an experiment's curve CSV (agents by [`maddpg_world::GameSpec::csv_key`]).
pub fn curve_csv_header(game: GameName) -> Vec<String> {
    let spec = game.spec();
    let keys: Vec<String> = (0..spec.n_agents()).map(|i| spec.csv_key(i)).collect();
    let mut cols = vec!["episode".to_string()];
    for k in &keys {
        for s in ["mean", "min", "max"] {
            cols.push(format!("{k}_{s}"));
        }
    }
    for k in &keys {
        cols.push(format!("original_{k}"));
    }
    cols
}

/// The curve over seeds and the reference curve, one row per episode count of either
/// (empty cells where one has no block).
pub fn curve_csv(game: GameName, curve: &SeedCurve, reference: &[RefBlock]) -> String {
    let n = game.spec().n_agents();
    let mut episodes: Vec<u64> = curve
        .iter()
        .map(|(e, _)| *e)
        .chain(reference.iter().map(|r| r.episode))
        .collect();
    episodes.sort_unstable();
    episodes.dedup();
    let mut s = curve_csv_header(game).join(",");
    s.push('\n');
    for ep in episodes {
        let _ = write!(s, "{ep}");
        let ours = curve.iter().find(|(e, _)| *e == ep);
        for a in 0..n {
            for k in 0..3 {
                match ours.and_then(|(_, v)| v.get(a)) {
                    Some(v) => {
                        let _ = write!(s, ",{}", v[k]);
                    }
                    None => s.push(','),
                }
            }
        }
        let theirs = reference.iter().find(|r| r.episode == ep);
        for a in 0..n {
            match theirs.and_then(|r| r.agents.get(a)) {
                Some(v) => {
                    let _ = write!(s, ",{v}");
                }
                None => s.push(','),
            }
        }
        s.push('\n');
    }
    s
}

/// Whether agents `a` and `b` have the same curve (the UAV shares the ranger's reward).
fn same_curve(curve: &SeedCurve, a: usize, b: usize) -> bool {
    curve.iter().all(|(_, v)| match (v.get(a), v.get(b)) {
        (Some(x), Some(y)) => x == y,
        _ => false,
    })
}

fn darker(c: [u8; 3]) -> [u8; 3] {
    c.map(|v| v / 2)
}

fn curve_series(r: &ExperimentResult, n_seeds: usize) -> Vec<Series> {
    let spec = r.experiment.params.scenario.spec();
    let names = spec.agent_names;
    // One agent: its lines need no names.
    let single = names.len() == 1;
    // Agent `i` gets agent `k`'s reward and the curves show it: one line for both.
    let shares = |i: usize, same: &dyn Fn(usize, usize) -> bool| {
        spec.same_reward_as[i].filter(|&k| same(k, i))
    };
    let ours_same = |k: usize, i: usize| same_curve(&r.curve, k, i);
    let ref_same = |k: usize, i: usize| {
        r.reference
            .iter()
            .all(|b| b.agents.get(k) == b.agents.get(i))
    };
    let mut series = Vec::new();
    for (i, name) in names.iter().enumerate() {
        let color = if single {
            AGENT_COLORS[1]
        } else {
            AGENT_COLORS[i.min(AGENT_COLORS.len() - 1)]
        };
        // One curve for two agents (the UAV's is the ranger's): the second is drawn dashed
        // and without its band on top of the first, so both stay visible.
        let on_top = shares(i, &ours_same);
        let label = if single {
            format!("this port: mean of {n_seeds} seeds, band min-max")
        } else if let Some(k) = on_top {
            format!("{name}, dashed: same as {} (shared reward)", names[k])
        } else {
            format!("{name}: mean of {n_seeds} seeds, band min-max")
        };
        let points = r.curve.iter().map(|(e, v)| [*e as f64, v[i][0]]).collect();
        let on_top = on_top.is_some();
        let band = if on_top {
            Vec::new()
        } else {
            r.curve
                .iter()
                .map(|(e, v)| [*e as f64, v[i][1], v[i][2]])
                .collect()
        };
        series.push(Series {
            label,
            color,
            points,
            band,
            dashed: on_top,
        });
    }
    for (i, name) in names.iter().enumerate() {
        if shares(i, &ref_same).is_some() {
            continue;
        }
        // The agents whose reference curve this one is.
        let same: Vec<&str> = (0..names.len())
            .filter(|&j| shares(j, &ref_same) == Some(i))
            .map(|j| names[j])
            .collect();
        let label = if single {
            "original code (one run)".to_string()
        } else if same.is_empty() {
            format!("original code: {name}")
        } else {
            format!("original code: {name} = {}", same.join(" = "))
        };
        let color = if single {
            [0, 0, 0]
        } else {
            darker(AGENT_COLORS[i.min(AGENT_COLORS.len() - 1)])
        };
        series.push(Series {
            label,
            color,
            points: r
                .reference
                .iter()
                .filter_map(|b| b.agents.get(i).map(|v| [b.episode as f64, *v]))
                .collect(),
            band: Vec::new(),
            dashed: true,
        });
    }
    series
}

fn write_curve_files(r: &ExperimentResult, out: &Path) -> Result<(), ReproduceError> {
    let id = r.experiment.id;
    let p = &r.experiment.params;
    let csv = out.join(format!("{}.csv", id.name()));
    write_atomic(
        &csv,
        curve_csv(p.scenario, &r.curve, &r.reference).as_bytes(),
    )
    .map_err(|e| write_err(&csv, e))?;
    let title = match id {
        ExperimentId::Simple => "simple".to_string(),
        ExperimentId::Rpu => "ranger_poacher_uav, trained on the original reward".to_string(),
        ExperimentId::RpuShaped => {
            "ranger_poacher_uav, trained on the shaped reward (plotted: original reward)"
                .to_string()
        }
    };
    let y_label = format!("mean episode reward, last {} episodes", p.save_rate);
    let png = out.join(format!("{}.png", id.name()));
    let series = curve_series(r, r.runs.len());
    plot_png(
        &png,
        &PlotSpec {
            title: &title,
            x_label: "episodes trained",
            y_label: &y_label,
            size: PLOT_SIZE,
        },
        &series,
    )?;
    Ok(())
}

fn crossplay_table(
    plan: &Plan,
    unshaped: &[PathBuf],
    shaped: &[PathBuf],
    max_len: u32,
    progress: &mut dyn Progress,
) -> Result<Vec<CrossCell>, ReproduceError> {
    struct Job {
        seed: u64,
        poacher: Side,
        team: Side,
        sources: [PolicySource; 3],
        eval_seed: u64,
    }
    let mut jobs = Vec::new();
    for (k, &seed) in plan.seeds.iter().enumerate() {
        let (Some(u), Some(s)) = (unshaped.get(k), shaped.get(k)) else {
            continue;
        };
        for poacher in Side::ALL {
            for team in Side::ALL {
                let t = team.source(u, s);
                jobs.push(Job {
                    seed,
                    poacher,
                    team,
                    sources: [poacher.source(u, s), t.clone(), t],
                    eval_seed: plan.eval_seed.wrapping_add(seed),
                });
            }
        }
    }
    let total = jobs.len();
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<(usize, Result<Vec<EpisodeRecord>, EvalError>)>();
    let mut results: Vec<Option<Vec<EpisodeRecord>>> = (0..total).map(|_| None).collect();
    let mut first_error = None;
    std::thread::scope(|scope| {
        for _ in 0..plan.threads.clamp(1, total.max(1)) {
            let tx = tx.clone();
            let (jobs, next) = (&jobs, &next);
            scope.spawn(move || {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { break };
                    let r = play_measured(&job.sources, plan.eval_episodes, job.eval_seed, max_len);
                    if tx.send((i, r)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut done = 0;
        for (i, r) in rx {
            done += 1;
            progress.evaluated(done, total);
            match r {
                Ok(recs) => results[i] = Some(recs),
                Err(e) => {
                    // Stop handing out jobs; the running ones finish and are dropped.
                    next.store(total, Ordering::Relaxed);
                    first_error.get_or_insert(e);
                }
            }
        }
    });
    if let Some(e) = first_error {
        return Err(e.into());
    }
    let mut cells = Vec::new();
    for poacher in Side::ALL {
        for team in Side::ALL {
            let mut per_seed = Vec::new();
            let mut pooled = Vec::new();
            for (job, recs) in jobs.iter().zip(&results) {
                if job.poacher != poacher || job.team != team {
                    continue;
                }
                let Some(recs) = recs else { continue };
                per_seed.push((job.seed, Measured::of(recs)));
                pooled.extend(recs.iter().cloned());
            }
            if per_seed.is_empty() {
                continue;
            }
            cells.push(CrossCell {
                poacher,
                team,
                per_seed,
                pooled: Measured::of(&pooled),
            });
        }
    }
    Ok(cells)
}

/// The header of `crossplay.csv`.
pub fn crossplay_csv_header() -> Vec<String> {
    let mut cols: Vec<String> = ["seed", "poacher", "team", "episodes"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for k in ["caught", "captured", "timeout", "steps"] {
        cols.extend([k.to_string(), format!("{k}_low"), format!("{k}_high")]);
    }
    for k in ["poacher_return", "ranger_return", "uav_return"] {
        cols.push(k.to_string());
    }
    for m in Metric::ALL {
        cols.extend([
            m.key().to_string(),
            format!("{}_low", m.key()),
            format!("{}_high", m.key()),
        ]);
    }
    cols
}

fn crossplay_row(s: &mut String, seed: &str, c: &CrossCell, m: &Measured) {
    let r = &m.report;
    let _ = write!(
        s,
        "{seed},{},{},{}",
        c.poacher.label(),
        c.team.label(),
        r.episodes
    );
    for e in [r.caught, r.captured, r.timeout, m.steps] {
        let _ = write!(s, ",{},{},{}", e.mean, e.low, e.high);
    }
    for a in 0..3 {
        let _ = write!(s, ",{}", r.returns.get(a).map_or(f64::NAN, |e| e.mean));
    }
    for e in &m.metrics {
        let _ = write!(s, ",{},{},{}", e.mean, e.low, e.high);
    }
    s.push('\n');
}

fn write_crossplay_csv(cells: &[CrossCell], path: &Path) -> Result<(), ReproduceError> {
    let mut s = crossplay_csv_header().join(",");
    s.push('\n');
    for c in cells {
        for (seed, m) in &c.per_seed {
            crossplay_row(&mut s, &seed.to_string(), c, m);
        }
    }
    for c in cells {
        crossplay_row(&mut s, "pooled", c, &c.pooled);
    }
    write_atomic(path, s.as_bytes()).map_err(|e| write_err(path, e))
}

/// The header of `summary.csv`.
pub const SUMMARY_HEADER: &str = "experiment,agent,final_episode,final_mean,final_min,final_max,original_final,assignment_final,seeds,episodes,wall_seconds";

fn write_summary_csv(results: &[ExperimentResult], path: &Path) -> Result<(), ReproduceError> {
    let mut s = format!("{SUMMARY_HEADER}\n");
    for r in results {
        let game = r.experiment.params.scenario;
        let assignment = reference::assignment_final(game);
        let original = r.reference.last();
        let Some((episode, finals)) = r.curve.last() else {
            continue;
        };
        let spec = game.spec();
        for (a, f) in finals.iter().enumerate().take(spec.n_agents()) {
            let key = spec.csv_key(a);
            let orig = original
                .and_then(|b| b.agents.get(a))
                .map_or(String::new(), |v| v.to_string());
            let assign = match r.experiment.id {
                ExperimentId::RpuShaped => String::new(),
                _ => assignment.get(a).map_or(String::new(), |v| v.to_string()),
            };
            let _ = writeln!(
                s,
                "{},{key},{episode},{},{},{},{orig},{assign},{},{},{:.3}",
                r.experiment.id.name(),
                f[0],
                f[1],
                f[2],
                r.runs.len(),
                r.experiment.params.episodes,
                r.wall_seconds
            );
        }
    }
    write_atomic(path, s.as_bytes()).map_err(|e| write_err(path, e))
}

/// The header of `times.csv`: a row per training seed (`seed` set), then per experiment
/// (`seed` is `all`: its seeds one after another), the evaluation and the total.
pub const TIMES_HEADER: &str = "stage,seed,episodes,steps,seconds";

/// Writes `times.csv`. Seconds are written in full (the shortest text that reads back as
/// the same number), so the report's means and ratios recompute exactly from the file.
fn write_times_csv(r: &Reproduction, path: &Path) -> Result<(), ReproduceError> {
    let mut s = format!("{TIMES_HEADER}\n");
    for e in &r.experiments {
        let stage = format!("train_{}", e.experiment.id.name());
        for run in &e.runs {
            let m = &run.summary;
            let _ = writeln!(
                s,
                "{stage},{},{},{},{}",
                run.seed, m.episodes, m.train_step, m.seconds
            );
        }
        let episodes: u64 = e.runs.iter().map(|r| r.summary.episodes).sum();
        let steps: u64 = e.runs.iter().map(|r| r.summary.train_step).sum();
        let _ = writeln!(s, "{stage},all,{episodes},{steps},{}", e.wall_seconds);
    }
    let _ = writeln!(s, "evaluation,,,,{}", r.eval_seconds);
    let _ = writeln!(s, "total,,,,{}", r.total_seconds);
    write_atomic(path, s.as_bytes()).map_err(|e| write_err(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agents_that_share_a_reward_share_a_line() {
        let result = |id: ExperimentId, curve: SeedCurve, agents: Vec<f64>| ExperimentResult {
            experiment: Experiment {
                id,
                params: TrainParams::for_game(id.game()),
            },
            runs: Vec::new(),
            wall_seconds: 1.0,
            curve,
            trained_curve: None,
            reference: vec![RefBlock {
                episode: 500,
                agents,
                seconds: 1.0,
            }],
        };
        let labels = |r: &ExperimentResult| -> Vec<String> {
            curve_series(r, 3).into_iter().map(|s| s.label).collect()
        };
        let same = vec![(500, vec![[1.0, 0.0, 2.0], [2.0, 1.0, 3.0], [2.0, 1.0, 3.0]])];
        let rpu = result(ExperimentId::Rpu, same, vec![1.0, 2.0, 2.0]);
        assert_eq!(
            labels(&rpu),
            [
                "poacher: mean of 3 seeds, band min-max",
                "ranger: mean of 3 seeds, band min-max",
                "uav, dashed: same as ranger (shared reward)",
                "original code: poacher",
                "original code: ranger = uav",
            ]
        );
        let uav = &curve_series(&rpu, 3)[2];
        assert!(uav.dashed && uav.band.is_empty());
        let simple = result(
            ExperimentId::Simple,
            vec![(500, vec![[1.0, 0.5, 1.5]])],
            vec![-6.0],
        );
        assert_eq!(
            labels(&simple),
            [
                "this port: mean of 3 seeds, band min-max",
                "original code (one run)"
            ]
        );
    }

    #[test]
    fn plans_are_valid_and_quick_is_small() {
        Plan::full().validate().unwrap();
        let q = Plan::quick();
        q.validate().unwrap();
        assert!(q.experiments.iter().all(|e| e.params.episodes <= 300));
        let mut bad = Plan::full();
        bad.seeds = vec![1, 1];
        assert!(bad.validate().unwrap_err().to_string().contains("repeat"));
        bad.seeds.clear();
        assert!(bad.validate().is_err());
    }

    #[test]
    fn curve_csv_joins_measured_and_reference_rows() {
        let curve: SeedCurve = vec![(500, vec![[1.0, 0.5, 1.5]]), (1000, vec![[2.0, 1.0, 3.0]])];
        let reference = vec![RefBlock {
            episode: 1000,
            agents: vec![-6.0],
            seconds: 1.0,
        }];
        let s = curve_csv(GameName::Simple, &curve, &reference);
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(
            lines[0],
            "episode,agent0_mean,agent0_min,agent0_max,original_agent0"
        );
        assert_eq!(lines[1], "500,1,0.5,1.5,");
        assert_eq!(lines[2], "1000,2,1,3,-6");
        assert_eq!(lines.len(), 3);
    }
}
