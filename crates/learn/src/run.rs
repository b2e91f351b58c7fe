//! A training run's folder: parameters, learning curves (CSV, pickle, PNG), checkpoints and
//! the final policies, each file written atomically.
//!
//! ```text
//! params.yaml              every parameter, in ROS 2 format (`--config` reads it back)
//! curve.csv                mean episode reward per block, in total and per agent
//! curve.png                the same, one line per agent
//! <exp>_rewards.pkl        the original's `final_ep_rewards` list
//! <exp>_agrewards.pkl      the original's `final_ep_ag_rewards` list
//! shaped_curve.csv         with reward 'shaped': the curve of the reward trained on
//! checkpoint.json          learner (weights, Adam, RNG), curve and counters; `--resume` reads it
//! policy.safetensors       the actors, for other stacks (see `policy_file`)
//! policy/<agent>.onnx      each actor as an ONNX model (see `onnx`)
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use maddpg_params::Params;
use maddpg_world::GameName;

use serde::{Deserialize, Serialize};

#[cfg(feature = "figures")]
use crate::curve::write_pickle_list;
use crate::curve::{RewardLog, write_curve_csv};
use crate::files::write_atomic;
use crate::maddpg::Maddpg;
#[cfg(feature = "figures")]
use crate::plot::{AGENT_COLORS, PlotSpec, Series, plot_png};
use crate::settings::TrainParams;
use crate::train::{Learning, Trainer};

/// Version of `checkpoint.json`.
pub const CHECKPOINT_FORMAT: u32 = 1;
/// The ROS 2 node name whose parameters `params.yaml` holds.
pub const TRAINER_NODE: &str = "trainer";

/// A file of a run that could not be written or read, with its cause.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Writing failed: the disk, a permission, a missing folder.
    #[error("{path}: {doing}{source}{hint}")]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// What was being done, as the message's start (`cannot create: `), or empty.
        doing: &'static str,
        /// The system's error.
        #[source]
        source: std::io::Error,
        /// What to do, as the message's end (`; give a run folder ...`), or empty.
        hint: &'static str,
    },
    /// A file to continue from could not be read.
    #[error("{path}: cannot read checkpoint: {source}{hint}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The system's error.
        #[source]
        source: std::io::Error,
        /// What to do, as the message's end.
        hint: &'static str,
    },
    /// No run folder name was free under the base folder.
    #[error("{path}: no free run folder name; clean up old runs")]
    NoFreeName {
        /// The base folder.
        path: PathBuf,
    },
    /// A file's content could not be made (a value that cannot be written, a plot).
    #[error("{path}: {message}")]
    Content {
        /// The file.
        path: PathBuf,
        /// What could not be made.
        message: String,
    },
    /// The policy file could not be written.
    #[error(transparent)]
    PolicyFile(#[from] crate::policy_file::PolicyFileError),
    /// A checkpoint that does not fit.
    #[error("{path}: {message}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// The run's parameters were refused.
    #[error("{path}: {source}")]
    Params {
        /// The parameter file the run writes (or reads).
        path: PathBuf,
        /// What was refused.
        #[source]
        source: crate::settings::ParamError,
    },
    /// The learner refused what the run gave it (a resumed state that does not fit).
    #[error("{path}: {source}")]
    Learner {
        /// The run folder.
        path: PathBuf,
        /// What was refused.
        #[source]
        source: crate::LearnError,
    },
}

impl RunError {
    /// Whether writing failed (the disk, or a file's content that could not be made),
    /// rather than what the run was given.
    pub fn is_write_failure(&self) -> bool {
        match self {
            RunError::Write { .. } | RunError::Content { .. } | RunError::NoFreeName { .. } => true,
            RunError::PolicyFile(e) => e.is_write_failure(),
            _ => false,
        }
    }
}

fn write_err(path: &Path, source: std::io::Error) -> RunError {
    write_err_doing(path, "", source, "")
}

fn write_err_doing(
    path: &Path,
    doing: &'static str,
    source: std::io::Error,
    hint: &'static str,
) -> RunError {
    RunError::Write {
        path: path.to_path_buf(),
        doing,
        source,
        hint,
    }
}

fn content_err(path: &Path, e: impl std::fmt::Display) -> RunError {
    RunError::Content {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// A new, empty run folder `base/<scenario>-<n>` with the first free `n`.
pub fn new_run_dir(base: &Path, scenario: &str) -> Result<PathBuf, RunError> {
    std::fs::create_dir_all(base).map_err(|e| write_err_doing(base, "cannot create: ", e, ""))?;
    for n in 1..100_000 {
        let dir = base.join(format!("{scenario}-{n:03}"));
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(write_err_doing(&dir, "cannot create: ", e, "")),
        }
    }
    Err(RunError::NoFreeName {
        path: base.to_path_buf(),
    })
}

/// Where a run goes, as `maddpg train` (`--out`, `--resume`) and the trainer node
/// (`run_dir`, `resume`) are told.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunFolder {
    /// A new run: in this folder, or in a new `runs/<scenario>-NNN` when `None`.
    New(Option<PathBuf>),
    /// The run in this folder, continued from its checkpoint.
    Resume(PathBuf),
}

/// A run folder ready to be written: where, and the checkpoint to continue from.
pub struct OpenedRun {
    /// The folder.
    pub dir: PathBuf,
    /// The checkpoint to continue from; `None` for a new run, or for a run stopped
    /// before its first checkpoint, which starts again from its first episode.
    pub checkpoint: Option<Checkpoint>,
}

impl OpenedRun {
    /// What to tell the user when a run to resume has no checkpoint yet.
    pub fn restart_note(&self) -> String {
        format!(
            "{} has no checkpoint yet (stopped before its first block): starting it again",
            self.dir.display()
        )
    }
}

impl RunFolder {
    /// Makes or finds the folder (`scenario` names a new one) and reads the checkpoint
    /// to continue from: the one way both entry points open a run.
    pub fn open(&self, scenario: GameName) -> Result<OpenedRun, RunError> {
        match self {
            RunFolder::Resume(dir) => Ok(OpenedRun {
                dir: dir.clone(),
                checkpoint: resume_checkpoint(dir)?,
            }),
            RunFolder::New(Some(dir)) => {
                ensure_run_dir(dir)?;
                Ok(OpenedRun {
                    dir: dir.clone(),
                    checkpoint: None,
                })
            }
            RunFolder::New(None) => Ok(OpenedRun {
                dir: new_run_dir(Path::new("runs"), scenario.as_str())?,
                checkpoint: None,
            }),
        }
    }

    /// Whether this continues a run.
    pub fn is_resume(&self) -> bool {
        matches!(self, RunFolder::Resume(_))
    }
}

/// Creates `dir` (and parents) for a run chosen by the user.
pub fn ensure_run_dir(dir: &Path) -> Result<(), RunError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| write_err_doing(dir, "cannot create run folder: ", e, ""))
}

/// What `checkpoint.json` holds.
#[derive(Serialize, Deserialize)]
pub struct Checkpoint {
    /// [`CHECKPOINT_FORMAT`].
    pub format: u32,
    /// Every parameter of the run.
    #[serde(deserialize_with = "params_with_later_defaults")]
    pub params: TrainParams,
    /// Observation size of each agent (checked against the game on load).
    pub obs_dims: Vec<usize>,
    /// Environment steps taken.
    pub train_step: u64,
    /// The learning curve so far (original reward).
    pub log: RewardLog,
    /// The curve of the reward trained on, when it differs.
    pub shaped_log: Option<RewardLog>,
    /// The learner.
    pub learner: Maddpg,
    /// The validations and kept actors of a run with `select_every` (absent before it existed).
    #[serde(default)]
    pub selection: Option<crate::select::Selection>,
}

/// The parameters as a ROS 2 parameter file for the trainer node.
pub fn params_yaml(params: &TrainParams) -> Result<String, RunError> {
    let mut node = BTreeMap::new();
    let mut inner = BTreeMap::new();
    inner.insert("ros__parameters", params);
    node.insert(TRAINER_NODE, inner);
    let text =
        serde_norway::to_string(&node).map_err(|e| content_err(Path::new("params.yaml"), e))?;
    let empty_by_default: Vec<&str> = TrainParams::specs(params.scenario)
        .into_iter()
        .filter(|s| s.default.as_array().is_some_and(Vec::is_empty))
        .map(|s| s.name)
        .collect();
    Ok(ros2_yaml(&text, &empty_by_default))
}

/// Makes the YAML readable by ROS 2's own readers:
/// - exponent floats as `1.0e-8`: YAML 1.1 readers (PyYAML, so rclpy and ROS 2 launch)
///   take `1e-8` for a string;
/// - an empty array that is its parameter's default (`empty_by_default`) as a comment
///   ([`maddpg_params::empty_array_default_line`]).
fn ros2_yaml(text: &str, empty_by_default: &[&str]) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        match line.rsplit_once(": ") {
            Some((key, value)) if is_bare_exponent(value) => {
                let (mantissa, exp) = value.split_once(['e', 'E']).unwrap_or((value, "0"));
                out.push_str(&format!("{key}: {mantissa}.0e{exp}"));
            }
            Some((key, "[]")) if empty_by_default.contains(&key.trim_start()) => {
                let name = key.trim_start();
                let indent = &key[..key.len() - name.len()];
                out.push_str(&maddpg_params::empty_array_default_line(indent, name));
            }
            _ => out.push_str(line),
        }
        out.push('\n');
    }
    out
}

fn is_bare_exponent(v: &str) -> bool {
    match v.split_once(['e', 'E']) {
        Some((m, e)) => {
            let m = m.strip_prefix('-').unwrap_or(m);
            let e = e.strip_prefix(['-', '+']).unwrap_or(e);
            !m.is_empty()
                && m.bytes().all(|b| b.is_ascii_digit())
                && !e.is_empty()
                && e.bytes().all(|b| b.is_ascii_digit())
        }
        None => false,
    }
}

/// Writes `params.yaml`.
pub fn write_params(dir: &Path, params: &TrainParams) -> Result<(), RunError> {
    let path = dir.join("params.yaml");
    let text = params_yaml(params)?;
    write_atomic(&path, text.as_bytes()).map_err(|e| write_err(&path, e))
}

/// The name the original gives its pickle files' prefix.
pub fn exp_name(params: &TrainParams) -> String {
    params.scenario.as_str().to_string()
}

/// Writes the curve files (CSV; with the `figures` feature also the pickles and PNG) of
/// what the trainer has done so far.
pub fn write_curves(dir: &Path, params: &TrainParams, trainer: &Learning) -> Result<(), RunError> {
    let scenario = params.scenario.as_str();
    let log = trainer.log();
    let csv = dir.join("curve.csv");
    write_curve_csv(&csv, scenario, log).map_err(|e| write_err(&csv, e))?;
    if let Some(shaped) = trainer.shaped_log() {
        let p = dir.join("shaped_curve.csv");
        write_curve_csv(&p, scenario, shaped).map_err(|e| write_err(&p, e))?;
    }
    #[cfg(feature = "figures")]
    write_figures(dir, params, log)?;
    Ok(())
}

/// The original's pickles and `curve.png`.
#[cfg(feature = "figures")]
fn write_figures(dir: &Path, params: &TrainParams, log: &RewardLog) -> Result<(), RunError> {
    let scenario = params.scenario.as_str();
    let exp = exp_name(params);
    let p = dir.join(format!("{exp}_rewards.pkl"));
    write_pickle_list(&p, &log.pickle_rewards()).map_err(|e| write_err(&p, e))?;
    let p = dir.join(format!("{exp}_agrewards.pkl"));
    write_pickle_list(&p, &log.pickle_agent_rewards()).map_err(|e| write_err(&p, e))?;
    if !log.blocks().is_empty() {
        let p = dir.join("curve.png");
        let title = format!(
            "{scenario}: mean episode reward over the last {} episodes",
            log.save_rate()
        );
        plot_png(
            &p,
            &PlotSpec {
                title: &title,
                x_label: "episodes",
                y_label: "mean episode reward",
                size: (900, 560),
            },
            &agent_series(params, log),
        )
        .map_err(|e| content_err(&p, e))?;
    }
    Ok(())
}

/// One line per agent of a learning curve.
#[cfg(feature = "figures")]
pub fn agent_series(params: &TrainParams, log: &RewardLog) -> Vec<Series> {
    let spec = params.scenario.spec();
    let names = spec.agent_names;
    (0..names.len())
        .map(|i| Series {
            label: names[i].to_string(),
            color: AGENT_COLORS[i.min(AGENT_COLORS.len() - 1)],
            points: log
                .blocks()
                .iter()
                .map(|b| [b.episode as f64, b.agents[i]])
                .collect(),
            // An agent with another's reward (the UAV, the ranger's) is dashed, so the
            // line under it stays visible.
            dashed: spec.same_reward_as[i].is_some(),
            ..Default::default()
        })
        .collect()
}

/// Writes `checkpoint.json` atomically.
pub fn write_checkpoint(
    dir: &Path,
    params: &TrainParams,
    trainer: &Learning,
) -> Result<(), RunError> {
    let path = dir.join("checkpoint.json");
    let ck = CheckpointRef {
        format: CHECKPOINT_FORMAT,
        params,
        obs_dims: params.scenario.obs_dims(),
        train_step: trainer.train_step(),
        log: trainer.log(),
        shaped_log: trainer.shaped_log(),
        learner: trainer.learner(),
        selection: trainer.selection(),
    };
    let bytes = serde_json::to_vec(&ck).map_err(|e| content_err(&path, e))?;
    write_atomic(&path, &bytes).map_err(|e| write_err(&path, e))
}

#[derive(Serialize)]
struct CheckpointRef<'a> {
    format: u32,
    params: &'a TrainParams,
    obs_dims: &'a [usize],
    train_step: u64,
    log: &'a RewardLog,
    shaped_log: Option<&'a RewardLog>,
    learner: &'a Maddpg,
    selection: Option<&'a crate::select::Selection>,
}

/// Reads a checkpoint (a file, or a run folder holding `checkpoint.json`) and checks it
/// against its own game.
pub fn read_checkpoint(path: &Path) -> Result<Checkpoint, RunError> {
    let file = if path.is_dir() {
        path.join("checkpoint.json")
    } else {
        path.to_path_buf()
    };
    let bytes = std::fs::read(&file).map_err(|source| RunError::Read {
        path: file.clone(),
        source,
        hint: "; give a run folder or its checkpoint.json",
    })?;
    checkpoint_from_bytes(&bytes, &file)
}

/// [`read_checkpoint`] on a file's bytes; `file` names it in errors.
pub fn checkpoint_from_bytes(bytes: &[u8], file: &Path) -> Result<Checkpoint, RunError> {
    let bad = |m: String| RunError::Checkpoint {
        path: file.to_path_buf(),
        message: m,
    };
    let ck: Checkpoint = serde_json::from_slice(bytes).map_err(|e| {
        bad(format!(
            "not a checkpoint of this program (format {CHECKPOINT_FORMAT}): {e}"
        ))
    })?;
    if ck.format != CHECKPOINT_FORMAT {
        return Err(bad(format!(
            "checkpoint format {} is not the supported format {CHECKPOINT_FORMAT}",
            ck.format
        )));
    }
    let want = ck.params.scenario.obs_dims();
    if ck.obs_dims != want || ck.learner.obs_dims() != want {
        return Err(bad(format!(
            "checkpoint observation sizes {:?} do not match game '{}' (needs {:?})",
            ck.learner.obs_dims(),
            ck.params.scenario,
            want
        )));
    }
    Ok(ck)
}

/// A checkpoint's parameters, where one written before a parameter existed gets that
/// parameter's default for its game: the behaviour the run had (every parameter's
/// default is the original's), so older run folders still resume and warm-start. Only
/// the parameters pass through a JSON tree, not the weights.
fn params_with_later_defaults<'de, D>(de: D) -> Result<TrainParams, D::Error>
where
    D: serde::Deserializer<'de>,
{
    let mut params = serde_json::Map::<String, serde_json::Value>::deserialize(de)?;
    let game = params
        .get("scenario")
        .and_then(|g| serde_json::from_value::<GameName>(g.clone()).ok());
    let defaults = game.and_then(|g| serde_json::to_value(TrainParams::for_game(g)).ok());
    if let Some(serde_json::Value::Object(defaults)) = defaults {
        for (name, value) in defaults {
            params.entry(name).or_insert(value);
        }
    }
    serde_json::from_value(serde_json::Value::Object(params)).map_err(serde::de::Error::custom)
}

/// The checkpoint to resume a run folder from: `None` when the run was stopped before
/// its first checkpoint (its `params.yaml` is there, its `checkpoint.json` is not), so
/// it starts again from the first episode.
pub fn resume_checkpoint(path: &Path) -> Result<Option<Checkpoint>, RunError> {
    let stopped_early = path.is_dir()
        && !path.join("checkpoint.json").exists()
        && path.join("params.yaml").is_file();
    if stopped_early {
        return Ok(None);
    }
    let ck = read_checkpoint(path)?;
    // A folder with another run's checkpoint copied in would continue that run under
    // this folder's name: refuse it. Only the game is compared, since a resume with a
    // new --episodes, say, rewrites params.yaml before its next checkpoint.
    let listed = path.join("params.yaml");
    if path.is_dir()
        && let Ok(values) = crate::settings::read_ros_params(&listed, TRAINER_NODE)
    {
        let game = values.get("scenario").and_then(|v| v.as_str());
        if let Some(game) = game.filter(|g| *g != ck.params.scenario.as_str()) {
            return Err(RunError::Checkpoint {
                path: path.join("checkpoint.json"),
                message: format!(
                    "checkpoint is of game '{}' but {} says '{game}': the folder mixes two runs; resume a folder holding one run's files",
                    ck.params.scenario,
                    listed.display()
                ),
            });
        }
    }
    Ok(Some(ck))
}

/// Checks that a checkpoint can continue a run of `params` (same game and network sizes).
pub fn check_compatible(
    ck: &Checkpoint,
    params: &TrainParams,
    path: &Path,
) -> Result<(), RunError> {
    let bad = |m: String| RunError::Checkpoint {
        path: path.to_path_buf(),
        message: m,
    };
    if ck.params.scenario != params.scenario {
        return Err(bad(format!(
            "checkpoint is of game '{}' (observation sizes {:?}), the run asks for '{}' ({:?})",
            ck.params.scenario,
            ck.obs_dims,
            params.scenario,
            params.scenario.obs_dims()
        )));
    }
    if ck.params.hidden != params.hidden {
        return Err(bad(format!(
            "checkpoint networks have hidden sizes {:?}, the run asks for {:?}",
            ck.params.hidden, params.hidden
        )));
    }
    Ok(())
}

/// What a finished (or resumed and finished) run reports.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// The run folder.
    pub dir: PathBuf,
    /// Episodes finished.
    pub episodes: u64,
    /// Environment steps taken.
    pub train_step: u64,
    /// Wall-clock seconds of this invocation.
    pub seconds: f64,
    /// The last block of the curve, if any closed.
    pub last_block: Option<crate::curve::Block>,
}

/// Writes what a run has so far: its checkpoint, its validations (`selection.csv`, with
/// `select_every`), then its curves (at every curve block).
/// In that order, a block in `curve.csv` is always in the checkpoint beside it.
pub fn write_progress(
    dir: &Path,
    params: &TrainParams,
    learning: &Learning,
) -> Result<(), RunError> {
    write_checkpoint(dir, params, learning)?;
    if let Some(selection) = learning.selection() {
        write_selection(dir, selection)?;
    }
    write_curves(dir, params, learning)
}

/// Writes a finished run: curves, checkpoint, the policy file and each actor as ONNX.
/// With `select_every`, the policy file and the models hold the actors the validations
/// kept, and `last_policy.safetensors` the last ones.
pub fn write_final(dir: &Path, params: &TrainParams, learning: &Learning) -> Result<(), RunError> {
    write_progress(dir, params, learning)?;
    let last =
        crate::select::actors_of(learning.learner()).map_err(|source| RunError::Learner {
            path: dir.to_path_buf(),
            source,
        })?;
    let actors = match learning.selection() {
        Some(selection) => {
            let path = dir.join(LAST_POLICY_FILE);
            crate::policy_file::write_policy_file(&path, params.scenario, &last)?;
            &selection.actors
        }
        None => {
            // A run resumed without select_every: the files of its earlier validations
            // would say the policy file holds actors it no longer holds.
            for stale in [LAST_POLICY_FILE, SELECTION_FILE] {
                let path = dir.join(stale);
                if path.exists() {
                    std::fs::remove_file(&path).map_err(|e| write_err(&path, e))?;
                }
            }
            &last
        }
    };
    let policy = dir.join("policy.safetensors");
    crate::policy_file::write_policy_file(&policy, params.scenario, actors)?;
    crate::onnx::write_models(dir, params.scenario, actors)?;
    Ok(())
}

/// The policy file of a run's last actors, beside the kept ones, when it selects (`select_every`).
pub const LAST_POLICY_FILE: &str = "last_policy.safetensors";

/// The validations of a run that selects (`select_every`), a row each.
pub const SELECTION_FILE: &str = "selection.csv";

/// Writes `selection.csv`: a row per validation (episode, team, score, kept).
fn write_selection(dir: &Path, selection: &crate::select::Selection) -> Result<(), RunError> {
    let path = dir.join(SELECTION_FILE);
    let mut text = String::from("episode,team,score,kept\n");
    for v in &selection.history {
        text.push_str(&format!(
            "{},{},{},{}\n",
            v.episode,
            v.team.as_str(),
            v.score,
            v.kept
        ));
    }
    write_atomic(&path, text.as_bytes()).map_err(|e| write_err(&path, e))
}

/// The folder, inside a run's, where the first stage its `warm_start` parameter file
/// describes is trained.
pub const FIRST_STAGE_DIR: &str = "warm_start";

/// Whether a `warm_start` value names a trainer parameter file (a curriculum's first stage
/// to train) rather than a finished run.
pub fn is_stage_file(warm_start: &str) -> bool {
    let lower = warm_start.to_ascii_lowercase();
    lower.ends_with(".yaml") || lower.ends_with(".yml")
}

/// A curriculum in one command: when `warm_start` names a trainer parameter file (relative
/// to the working folder), the run first trains that file's parameters, with this run's
/// seed, into `dir/warm_start` (or continues or reuses what is there), and starts from
/// it. Other values pass unchanged. `visited` holds the stage files above this one.
fn first_stage(
    mut settings: TrainParams,
    dir: &Path,
    observer: &mut dyn crate::train::TrainObserver,
    visited: &[PathBuf],
) -> Result<TrainParams, RunError> {
    if !is_stage_file(&settings.warm_start) {
        return Ok(settings);
    }
    let file = PathBuf::from(&settings.warm_start);
    let refused = |path: &Path, message: String| RunError::Params {
        path: path.to_path_buf(),
        source: crate::settings::ParamError::Range(message),
    };
    let canonical = file.canonicalize().unwrap_or_else(|_| file.clone());
    if visited.contains(&canonical) {
        return Err(refused(
            &file,
            "warm_start: this stage file is already a stage of this run (a stage file names itself, or one before it); name a finished run or another stage file".into(),
        ));
    }
    let stage = crate::settings::resolve(
        Some(&file),
        TRAINER_NODE,
        &[("seed".to_string(), serde_json::Value::from(settings.seed))].into(),
    )
    .map_err(|source| RunError::Params {
        path: file.clone(),
        source,
    })?;
    stage_fits(&stage, &settings).map_err(|m| refused(&file, m))?;
    let stage_dir = dir.join(FIRST_STAGE_DIR);
    let done = if stage_dir.join("checkpoint.json").exists() {
        let ck = read_checkpoint(&stage_dir)?;
        if ck.params != stage {
            return Err(refused(
                &stage_dir,
                format!(
                    "holds a run of other parameters than the stage {} asks for; move or delete {} to train the stage afresh",
                    file.display(),
                    stage_dir.display()
                ),
            ));
        }
        Some(ck)
    } else {
        None
    };
    let finished = done
        .as_ref()
        .is_some_and(|ck| ck.log.episodes_done() >= stage.episodes);
    if !finished {
        std::fs::create_dir_all(&stage_dir).map_err(|source| RunError::Write {
            path: stage_dir.clone(),
            doing: "cannot create: ",
            source,
            hint: "",
        })?;
        let mut visited = visited.to_vec();
        visited.push(canonical);
        execute_stage(&stage, &stage_dir, done, observer, &visited)?;
    }
    settings.warm_start = stage_dir.display().to_string();
    Ok(settings)
}

/// Whether a run of `stage` can start `run`'s learners, checked before the stage trains:
/// the same game and networks, and every agent `run` trains trained in the stage too.
fn stage_fits(stage: &TrainParams, run: &TrainParams) -> Result<(), String> {
    if stage.scenario != run.scenario {
        return Err(format!(
            "warm_start: the stage plays {}, this run {}; set scenario in the stage file",
            stage.scenario, run.scenario
        ));
    }
    if (stage.actor_head, &stage.hidden, stage.critic_action)
        != (run.actor_head, &run.hidden, run.critic_action)
    {
        return Err(format!(
            "warm_start: the stage's networks (actor_head {:?}, hidden {:?}, critic_action {:?}) are not this run's ({:?}, {:?}, {:?}); make them the same",
            stage.actor_head,
            stage.hidden,
            stage.critic_action,
            run.actor_head,
            run.hidden,
            run.critic_action
        ));
    }
    let (had, wanted) = (stage.algorithms(), run.algorithms());
    if let Some(i) = (0..wanted.len()).find(|&i| wanted[i].learns() && !had[i].learns()) {
        return Err(format!(
            "warm_start: agent {i} learns in this run but plays its script in the stage, so there is nothing to start it from; let it learn in the stage"
        ));
    }
    Ok(())
}

/// Trains `params` into `dir` (continuing `resume` when given): writes `params.yaml` first,
/// curves and a checkpoint at every block, and the policy file at the end.
/// A `warm_start` parameter file is trained first (see [`FIRST_STAGE_DIR`]).
pub fn execute(
    params: &TrainParams,
    dir: &Path,
    resume: Option<Checkpoint>,
    observer: &mut dyn crate::train::TrainObserver,
) -> Result<RunSummary, RunError> {
    execute_stage(params, dir, resume, observer, &[])
}

/// [`execute`] of a curriculum's stage; `visited` holds the stage files above it.
fn execute_stage(
    params: &TrainParams,
    dir: &Path,
    resume: Option<Checkpoint>,
    observer: &mut dyn crate::train::TrainObserver,
    visited: &[PathBuf],
) -> Result<RunSummary, RunError> {
    let start = std::time::Instant::now();
    params.validate().map_err(|source| RunError::Params {
        path: dir.join("params.yaml"),
        source,
    })?;
    let settings = params.clone();
    let learn_err = |source: crate::LearnError| RunError::Learner {
        path: dir.to_path_buf(),
        source,
    };
    let mut trainer = match resume {
        Some(ck) => {
            check_compatible(&ck, params, &dir.join("checkpoint.json"))?;
            let mut trainer =
                Trainer::resume(settings, ck.learner, ck.log, ck.shaped_log, ck.train_step)
                    .map_err(learn_err)?;
            if let Some(selection) = ck.selection {
                trainer.restore_selection(selection).map_err(learn_err)?;
            }
            write_params(dir, params)?;
            trainer
        }
        None => {
            // Written before the stage trains, so a run stopped during it can be resumed.
            write_params(dir, params)?;
            let settings = first_stage(settings, dir, observer, visited)?;
            Trainer::new(settings).map_err(learn_err)?
        }
    };
    let mut blocks = trainer.log().blocks().len();
    while trainer.episodes_done() < params.episodes {
        trainer.step(observer).map_err(learn_err)?;
        if trainer.log().blocks().len() != blocks {
            blocks = trainer.log().blocks().len();
            write_progress(dir, params, trainer.learning())?;
        }
    }
    write_final(dir, params, trainer.learning())?;
    Ok(RunSummary {
        dir: dir.to_path_buf(),
        episodes: trainer.episodes_done(),
        train_step: trainer.train_step(),
        seconds: start.elapsed().as_secs_f64(),
        last_block: trainer.log().blocks().last().cloned(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maddpg::Algorithm;
    use crate::settings::{parse_ros_params, resolve_values};

    #[test]
    fn params_yaml_reads_back_and_leaves_out_the_empty_arrays_ros_2_cannot_type() {
        let back = |p: &TrainParams| {
            let text = params_yaml(p).unwrap();
            let values = parse_ros_params(text.as_bytes(), "params.yaml", TRAINER_NODE).unwrap();
            (
                text,
                resolve_values(&values, "params.yaml", &BTreeMap::new()).unwrap(),
            )
        };
        let defaults = TrainParams::for_game(GameName::RangerPoacherUav);
        let (text, read) = back(&defaults);
        assert_eq!(read, defaults);
        assert!(
            text.contains("    # opponent_pool: [] (the default;") && !text.contains(": []\n"),
            "{text}"
        );
        assert!(text.contains("adam_eps: 1.0e-8"), "{text}");
        let pooled = TrainParams {
            adv_policy: Algorithm::Scripted,
            opponent_pool: vec!["runs/a".into(), "runs/b/policy.safetensors".into()],
            ..defaults
        };
        let (text, read) = back(&pooled);
        assert_eq!(read, pooled, "{text}");
        // An empty array that is not the default stays, or it would read back as the default.
        let linear = TrainParams {
            hidden: Vec::new(),
            ..TrainParams::for_game(GameName::Simple)
        };
        let (text, read) = back(&linear);
        assert!(text.contains("    hidden: []\n"), "{text}");
        assert_eq!(read, linear);
    }
}
