//! The trainer node: transitions from every simulator stream into the learner, weights
//! out to the policy nodes, a status now and then, and the same run folder as
//! `maddpg train`. The learning is `maddpg_learn::train::Learning`; this module only moves
//! messages and files.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use maddpg_learn::run::{
    ensure_run_dir, new_run_dir, resume_checkpoint, write_final, write_params, write_progress,
};
use maddpg_learn::settings::TrainParams;
use maddpg_learn::train::Learning;
use maddpg_learn::{Action, CriticAction};
use maddpg_msgs::{NodeState, PolicyWeights, TrainingStatus, TransitionBatch, agent_names};
use maddpg_world::GameName;
use ros2_client::{Publisher, Subscription};
use serde_json::Value;

use crate::dds::{NodeError, RosNode, Waiter, publish, qos};
use crate::intake::{Admitted, StreamGate};
use crate::simulator::agent_namespace;
use crate::{NodeStartup, ParamDecl, ParamTable, ParameterValue};

/// The most agents a game of the graph has (`ranger_poacher_uav`: 3).
const MAX_AGENTS: usize = 8;

/// The trainer's parameters for `game`: every training parameter of `maddpg train` (its
/// defaults are the game's) and the node's own.
pub fn params(game: GameName) -> ParamTable {
    let mut t = ParamTable::new();
    let defaults = serde_json::to_value(TrainParams::for_game(game)).unwrap_or(Value::Null);
    // TrainParams is a flat table of numbers, strings and number lists: always declarable.
    t.declare_json_defaults(&defaults)
        .expect("training parameters are declarable");
    // Read once, when the run starts: a set while it runs could not take effect, so it is
    // refused rather than silently ignored.
    for name in TrainParams::names() {
        let what = TrainParams::description(&name).unwrap_or("Training parameter");
        t.describe_as(&name, what)
            .and_then(|()| t.fix_at_start(&name))
            .expect("every training parameter is declared");
    }
    t.constrain(
        "scenario",
        crate::Constraint::OneOf(GameName::ALL.map(|g| g.as_str().to_string()).to_vec()),
    )
    .and_then(|()| t.name_choices("scenario", "game"))
    .expect("scenario is a declared string parameter");
    let own = [
        ParamDecl::new("run_dir", ParameterValue::String(String::new()))
            .read_only(true)
            .description("Run folder to write; empty: a new runs/<scenario>-NNN"),
        ParamDecl::new("status_period", ParameterValue::Double(1.0))
            .double_range(0.01, 3600.0, 0.0)
            .description("Seconds between training status messages"),
        ParamDecl::new("weights_every", ParameterValue::Integer(1))
            .integer_range(1, 1_000_000, 1)
            .description("Publish the actors' weights after every this many update rounds"),
        ParamDecl::new("progress", ParameterValue::Bool(false))
            .description("Print a progress line per curve block to stderr"),
        ParamDecl::new("stream_handover", ParameterValue::Double(5.0))
            .double_range(0.1, 3600.0, 0.0)
            .description("Seconds a stream's publisher must have sent nothing before another publisher of the same stream_id is taken (a restarted simulator); until then the other's transitions are refused. Keep it above the time between two of a stream's batches (a paused or slow real-time simulator)"),
        ParamDecl::new("resume", ParameterValue::Bool(false))
            .read_only(true)
            .description("Continue the run in run_dir from its checkpoint.json (after a crash, say); its curve goes on where the checkpoint ends"),
    ];
    for d in own {
        t.declare(d).expect("trainer parameters are well-formed");
    }
    t
}

/// The training parameters the table holds, checked as `maddpg train` checks them.
pub fn train_params(t: &ParamTable) -> Result<TrainParams, NodeError> {
    let game: GameName = t
        .get_string("scenario")
        .unwrap_or_default()
        .parse()
        .map_err(|e| NodeError::Param {
            name: "scenario".into(),
            message: format!("{e}"),
        })?;
    let names = TrainParams::names();
    let Value::Object(map) = t.to_json_of(&names) else {
        return Err(NodeError::Run("parameters are not a table".into()));
    };
    // One layer per place the values came from (defaults, each file, the command line),
    // so that an invalid combination names the one that made it so.
    const DEFAULTS: &str = "trainer parameters";
    let mut layers: BTreeMap<&str, BTreeMap<String, Value>> = BTreeMap::new();
    for (name, value) in map {
        let origin = t.origin(&name).unwrap_or(DEFAULTS);
        layers.entry(origin).or_default().insert(name, value);
    }
    let mut order: Vec<&str> = layers.keys().copied().collect();
    order.sort_by_key(|o| match *o {
        DEFAULTS => 0,
        "command line" => 2,
        _ => 1,
    });
    let layers: Vec<(&str, &BTreeMap<String, Value>)> =
        order.iter().map(|o| (*o, &layers[o])).collect();
    let p = maddpg_learn::settings::layered(TrainParams::for_game(game), &layers)
        .map_err(|e| NodeError::Run(e.to_string()))?;
    if p.critic_action != CriticAction::Control {
        return Err(NodeError::Param {
            name: "critic_action".into(),
            message: "the graph's transitions carry the control u; use critic_action:=control"
                .into(),
        });
    }
    Ok(p)
}

/// One simulator stream as the trainer sees it: transitions so far, and the rewards of
/// its open episode (streams interleave, so each sums its own).
struct Stream {
    transitions: u64,
    original: Vec<f64>,
    shaped: Vec<f64>,
}

/// What one trainer run did.
#[derive(Debug, Clone)]
pub struct TrainerSummary {
    /// The run folder.
    pub dir: PathBuf,
    /// Episodes learned from.
    pub episodes: u64,
    /// Transitions learned from.
    pub train_step: u64,
    /// Update rounds.
    pub updates: u64,
    /// Transitions refused.
    pub rejected: u64,
    /// Transitions per stream id.
    pub streams: BTreeMap<String, u64>,
    /// Wall-clock seconds from the first transition.
    pub seconds: f64,
}

/// The run folder to continue, when `resume` is set: `run_dir`, which must be given.
fn resume_dir(t: &ParamTable) -> Result<Option<PathBuf>, NodeError> {
    if t.get_bool("resume") != Some(true) {
        return Ok(None);
    }
    match t.get_string("run_dir").unwrap_or_default() {
        "" => Err(NodeError::Param {
            name: "resume".into(),
            message: "resume needs run_dir: the run folder whose checkpoint.json to continue"
                .into(),
        }),
        d => Ok(Some(PathBuf::from(d))),
    }
}

/// Everything the node would refuse at start, without opening DDS: the training
/// parameters, and the checkpoint to resume (the launcher checks every node this way
/// before it starts any).
pub fn check(startup: &NodeStartup) -> Result<(), NodeError> {
    let params = train_params(&startup.params)?;
    if let Some(dir) = resume_dir(&startup.params)?
        && let Some(ck) = resume_checkpoint(&dir).map_err(|e| NodeError::Run(e.to_string()))?
    {
        resume_learning(&dir, ck, &params)?;
    }
    Ok(())
}

/// Runs the trainer until its `episodes` are learned from or `stop` is set.
pub fn run(mut node: RosNode, stop: &AtomicBool) -> Result<TrainerSummary, NodeError> {
    let t = node.params();
    let params = train_params(&t)?;
    let run_dir = t.get_string("run_dir").unwrap_or_default().to_string();
    let run_err = |e: &dyn std::fmt::Display| NodeError::Run(e.to_string());
    let (dir, mut learning) = if let Some(dir) = resume_dir(&t)? {
        match resume_checkpoint(&dir).map_err(|e| run_err(&e))? {
            Some(ck) => (dir.clone(), resumed(&node, &dir, ck, &params)?),
            None => {
                node.log(&format!(
                    "{} has no checkpoint yet (stopped before its first block): starting it again",
                    dir.display()
                ));
                let learning = Learning::new(params.clone()).map_err(|e| run_err(&e))?;
                (dir, learning)
            }
        }
    } else {
        let dir = if run_dir.is_empty() {
            new_run_dir(std::path::Path::new("runs"), params.scenario.as_str())
        } else {
            let d = PathBuf::from(&run_dir);
            ensure_run_dir(&d).map(|()| d)
        }
        .map_err(|e| run_err(&e))?;
        let learning = Learning::new(params.clone()).map_err(|e| run_err(&e))?;
        (dir, learning)
    };
    write_params(&dir, &params).map_err(|e| run_err(&e))?;
    let names = agent_names(params.scenario);
    let dims = params.scenario.obs_dims();
    let n = names.len();
    if n > MAX_AGENTS {
        return Err(NodeError::Run(format!(
            "{} has {n} agents; the trainer node handles at most {MAX_AGENTS}",
            params.scenario
        )));
    }

    let mut transitions: Subscription<TransitionBatch> =
        node.subscription("/maddpg/transitions", qos::keep_all())?;
    let status_pub: Publisher<TrainingStatus> =
        node.publisher("/maddpg/training_status", qos::reliable(10))?;
    let mut weight_pubs: Vec<(Publisher<PolicyWeights>, String)> = Vec::with_capacity(n);
    for name in names {
        let topic = format!("/{}/policy_weights", agent_namespace(name));
        weight_pubs.push((node.publisher(&topic, qos::latched())?, topic));
    }
    let mut waiter = Waiter::new()?;
    waiter.register(&mut transitions, 0)?;

    let mut version = 0u64;
    let publish_weights = |learning: &Learning, version: u64| -> Result<(), NodeError> {
        for (i, (p, topic)) in weight_pubs.iter().enumerate() {
            let policy = learning
                .learner()
                .policy(i)
                .map_err(|e| NodeError::Run(e.to_string()))?;
            let msg = crate::weights::weights_message(
                i,
                names[i],
                version,
                learning.train_step(),
                policy,
            );
            publish(p, msg, topic)?;
        }
        Ok(())
    };
    publish_weights(&learning, version)?;
    node.log(&format!(
        "training {} for {} episodes into {}; initial weights published",
        params.scenario,
        params.episodes,
        dir.display()
    ));

    let weights_every = t.get_integer("weights_every").unwrap_or(1).max(1) as u64;
    let status_period = Duration::from_secs_f64(t.get_double("status_period").unwrap_or(1.0));
    let progress = t.get_bool("progress") == Some(true);
    let mut streams: BTreeMap<String, Stream> = BTreeMap::new();
    let mut gate = StreamGate::new(Duration::from_secs_f64(
        t.get_double("stream_handover").unwrap_or(5.0),
    ));
    let mut updates = 0u64;
    // Refused transitions, by kind: each warned about at its own 1st, 2nd, 4th, ... so
    // that one kind's flood does not hide the other's first cases.
    let (mut malformed, mut off_stream) = (0u64, 0u64);
    let mut last_loss: Option<(Vec<f32>, Vec<f32>)> = None;
    let mut last_status = Instant::now();
    let mut started: Option<Instant> = None;
    let mut actions: Vec<Action> = Vec::with_capacity(n);
    let mut state = NodeState::Waiting;
    while !stop.load(Ordering::Relaxed) && learning.episodes_done() < params.episodes {
        let mut took = false;
        while learning.episodes_done() < params.episodes {
            let Ok(Some((batch, info))) = transitions.take() else {
                break;
            };
            let writer = info.publisher_gid();
            let heard = Instant::now();
            took = true;
            started.get_or_insert_with(Instant::now);
            for tr in &batch.transitions {
                if learning.episodes_done() >= params.episodes {
                    break;
                }
                if let Err(e) = tr.validate(dims) {
                    let what = format!("refused a transition from '{}': {e}", tr.stream_id);
                    node.warn_refusal(&mut malformed, &what);
                    continue;
                }
                let admitted = match gate.admit(&tr.stream_id, &writer, tr.episode, tr.step, heard)
                {
                    Ok(a) => a,
                    Err(e) => {
                        let what =
                            format!("refused a transition of stream '{}': {e}", tr.stream_id);
                        node.warn_refusal(&mut off_stream, &what);
                        continue;
                    }
                };
                if admitted == Admitted::HandedOver {
                    node.warn(&format!(
                        "stream '{}' has a new publisher (a restarted simulator?): its open episode is dropped and the stream starts afresh",
                        tr.stream_id
                    ));
                }
                let stream = streams
                    .entry(tr.stream_id.clone())
                    .or_insert_with(|| Stream {
                        transitions: 0,
                        original: vec![0.0; n],
                        shaped: vec![0.0; n],
                    });
                if admitted == Admitted::HandedOver {
                    stream.original.fill(0.0);
                    stream.shaped.fill(0.0);
                }
                actions.clear();
                actions.extend(
                    tr.actions
                        .chunks_exact(2)
                        .map(|u| Action::from_control([u[0], u[1]])),
                );
                // On the stack: the games have at most MAX_AGENTS agents.
                let mut obs_rows: [&[f32]; MAX_AGENTS] = [&[]; MAX_AGENTS];
                let mut next_rows: [&[f32]; MAX_AGENTS] = [&[]; MAX_AGENTS];
                for i in 0..n {
                    // validate() checked every slice.
                    obs_rows[i] = tr.agent_slice(&tr.obs, i).unwrap_or(&[]);
                    next_rows[i] = tr.agent_slice(&tr.next_obs, i).unwrap_or(&[]);
                }
                let stats = learning
                    .record_step(
                        &obs_rows[..n],
                        &actions,
                        &tr.rewards,
                        &next_rows[..n],
                        tr.done,
                        &mut (),
                    )
                    .map_err(|e| NodeError::Run(e.to_string()))?;
                stream.transitions += 1;
                for i in 0..n {
                    stream.original[i] += f64::from(tr.original_rewards[i]);
                    stream.shaped[i] += f64::from(tr.rewards[i]);
                }
                if let Some(s) = stats {
                    updates += 1;
                    state = NodeState::Training;
                    last_loss = Some((
                        s.agents.iter().map(|a| a.q_loss).collect(),
                        s.agents.iter().map(|a| a.p_loss).collect(),
                    ));
                    if updates.is_multiple_of(weights_every) {
                        version += 1;
                        publish_weights(&learning, version)?;
                    }
                } else if state == NodeState::Waiting {
                    state = NodeState::WarmingUp;
                }
                if tr.episode_over {
                    learning.add_rewards(&stream.original, &stream.shaped);
                    stream.original.fill(0.0);
                    stream.shaped.fill(0.0);
                    if learning.end_episode(None, &mut ()) {
                        write_progress(&dir, &params, &learning)
                            .map_err(|e| NodeError::Run(e.to_string()))?;
                        if progress && let Some(b) = learning.log().blocks().last() {
                            crate::dds::log_line(&format!(
                                "episodes {:>6}  steps {:>8}  mean reward {:>9.3}  agents {:?}  {:.1} s",
                                b.episode,
                                learning.train_step(),
                                b.total,
                                b.agents
                                    .iter()
                                    .map(|r| (r * 1000.0).round() / 1000.0)
                                    .collect::<Vec<_>>(),
                                started.map_or(0.0, |s| s.elapsed().as_secs_f64())
                            ));
                        }
                    }
                }
            }
        }
        if last_status.elapsed() >= status_period {
            last_status = Instant::now();
            let rejected = malformed + off_stream;
            let status = status_message(&learning, updates, rejected, &last_loss, state);
            publish(&status_pub, status, "/maddpg/training_status")?;
        }
        if !took {
            waiter.wait(Duration::from_millis(50).min(status_period));
        }
    }
    write_final(&dir, &params, &learning).map_err(|e| NodeError::Run(e.to_string()))?;
    let finished = learning.episodes_done() >= params.episodes;
    let rejected = malformed + off_stream;
    let status = status_message(
        &learning,
        updates,
        rejected,
        &last_loss,
        NodeState::last(finished),
    );
    publish(&status_pub, status, "/maddpg/training_status")?;
    publish_weights(&learning, version + 1)?;
    let summary = TrainerSummary {
        dir,
        episodes: learning.episodes_done(),
        train_step: learning.train_step(),
        updates,
        rejected,
        streams: streams
            .into_iter()
            .map(|(id, s)| (id, s.transitions))
            .collect(),
        seconds: started.map_or(0.0, |s| s.elapsed().as_secs_f64()),
    };
    node.log(&format!(
        "{} after {} episodes, {} steps, {} updates in {:.1} s; transitions per stream {:?}; {} refused; run folder {}",
        NodeState::last(finished),
        summary.episodes,
        summary.train_step,
        summary.updates,
        summary.seconds,
        summary.streams,
        summary.rejected,
        summary.dir.display()
    ));
    std::thread::sleep(crate::dds::FINAL_LINGER);
    Ok(summary)
}

/// The learning a checkpoint continues, after checking it is of this trainer's game.
/// The learning continued from `dir`'s checkpoint `ck`, refused if it is of another game
/// or shape than `params`.
fn resume_learning(
    dir: &std::path::Path,
    ck: maddpg_learn::run::Checkpoint,
    params: &TrainParams,
) -> Result<Learning, NodeError> {
    if ck.params.scenario != params.scenario {
        return Err(NodeError::Param {
            name: "resume".into(),
            message: format!(
                "{} holds a run of {}, this trainer plays {}",
                dir.display(),
                ck.params.scenario,
                params.scenario
            ),
        });
    }
    Learning::resume(
        params.clone(),
        ck.learner,
        ck.log,
        ck.shaped_log,
        ck.train_step,
    )
    .map_err(|e| NodeError::Run(e.to_string()))
}

fn resumed(
    node: &RosNode,
    dir: &std::path::Path,
    ck: maddpg_learn::run::Checkpoint,
    params: &TrainParams,
) -> Result<Learning, NodeError> {
    let learning = resume_learning(dir, ck, params)?;
    node.log(&format!(
        "resumed {} from its checkpoint: episode {}, step {} (the replay buffer warms up again)",
        dir.display(),
        learning.episodes_done(),
        learning.train_step()
    ));
    Ok(learning)
}

fn status_message(
    learning: &Learning,
    updates: u64,
    rejected: u64,
    loss: &Option<(Vec<f32>, Vec<f32>)>,
    state: NodeState,
) -> TrainingStatus {
    let log = learning.log();
    TrainingStatus {
        episodes: learning.episodes_done(),
        train_step: learning.train_step(),
        updates,
        buffer_len: learning.learner().replay().len() as u64,
        mean_recent_returns: if log.episodes_done() == 0 {
            Vec::new()
        } else {
            log.recent_means(log.save_rate())
        },
        q_loss: loss.as_ref().map(|l| l.0.clone()).unwrap_or_default(),
        p_loss: loss.as_ref().map(|l| l.1.clone()).unwrap_or_default(),
        rejected_messages: rejected,
        state: state.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::names::NodeIdentity;

    #[test]
    fn training_parameters_are_described_and_refused_while_running() {
        let mut t = params(GameName::Simple);
        let e = t.set("lr", ParameterValue::Double(0.5)).unwrap_err();
        assert!(e.contains("read-only"), "{e}");
        assert!(t.set("status_period", ParameterValue::Double(2.0)).is_ok());
        let listing = t.reference_yaml("trainer");
        assert!(
            listing.contains("# Adam learning rate; read-only"),
            "{listing}"
        );
    }

    #[test]
    fn an_invalid_combination_names_the_file_or_command_line_that_made_it() {
        let id = NodeIdentity::new("trainer", "/").unwrap();
        let file = b"trainer:\n  ros__parameters:\n    gamma: 2.0\n";
        let mut t = params(GameName::RangerPoacherUav);
        t.load_file_bytes(file, "hand.yaml", &id).unwrap();
        let e = train_params(&t).unwrap_err().to_string();
        assert!(e.contains("hand.yaml: invalid configuration: gamma"), "{e}");
        // The command line mends it; then breaks another value and is named.
        t.apply_json("gamma", &Value::from(0.9), "command line")
            .unwrap();
        assert!((train_params(&t).unwrap().gamma - 0.9).abs() < 1e-6);
        t.apply_json("batch_size", &Value::from(1_000_000), "command line")
            .unwrap();
        let e = train_params(&t).unwrap_err().to_string();
        assert!(
            e.starts_with("command line: ") && e.contains("warm-up"),
            "{e}"
        );
    }
}
