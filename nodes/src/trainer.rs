//! The trainer node: transitions from every simulator stream into the learner, weights
//! out to the policy nodes, a status now and then, and the same run folder as
//! `maddpg train`. The learning is `maddpg_learn::train::Learning`; this module only moves
//! messages and files.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use maddpg_learn::run::{RunFolder, resume_checkpoint, write_final, write_params, write_progress};
use maddpg_learn::settings::TrainParams;
use maddpg_learn::train::Learning;
use maddpg_learn::{Action, CriticAction};
use maddpg_msgs::{NodeState, PolicyWeights, TrainingStatus, Transition, TransitionBatch};
use maddpg_params::Params;
use maddpg_world::GameName;
use maddpg_world::shaping::ShapingWeights;
use ros2_client::Publisher;
use serde_json::Value;

use crate::dds::{NodeError, RosNode, Subscription, Waiter, publish, qos};
use crate::diagnostics::{Diagnostics, Health, Since};
use crate::intake::{Admitted, StreamGate};
use crate::{NodeStartup, ParamTable};

/// The most agents a game of the graph has (`ranger_poacher_uav`: 3).
const MAX_AGENTS: usize = 8;

maddpg_params::params! {
    /// The trainer node's own parameters, beside every training parameter. All are read
    /// when the run starts: read-only, so a set while it runs is refused, not ignored.
    #[derive(Clone, Debug, PartialEq)]
    pub struct TrainerParams {
        /// Run folder to write; empty: a new runs/<scenario>-NNN
        #[param(read_only)]
        run_dir: String = String::new(),
        /// Seconds between training status messages
        #[param(range(0.01, 3600.0), read_only)]
        status_period: f64 = 1.0,
        /// Publish the actors' weights after every this many update rounds
        #[param(range(1, 1_000_000), read_only)]
        weights_every: u64 = 1,
        /// Print a progress line per curve block to stderr
        #[param(read_only)]
        progress: bool = false,
        /// Seconds a stream's publisher must have sent nothing before another publisher of the same stream_id is taken (a restarted simulator); until then the other's transitions are refused. Keep it above the time between two of a stream's batches (a paused or slow real-time simulator)
        #[param(range(0.1, 3600.0), read_only)]
        stream_handover: f64 = 5.0,
        /// Continue the run in run_dir from its checkpoint.json (after a crash, say); its curve goes on where the checkpoint ends
        #[param(read_only)]
        resume: bool = false,
    }
}

/// The trainer's parameters for `game`: every training parameter of `maddpg train` (its
/// defaults are the game's) and the node's own ([`TrainerParams`]).
pub fn params(game: GameName) -> ParamTable {
    let mut t = ParamTable::new();
    // Both tables are fixed declarations with distinct names: always declarable.
    t.declare_specs(&TrainParams::specs(game))
        .and_then(|()| t.declare_specs(&TrainerParams::specs(())))
        .expect("trainer parameters are well-formed");
    t
}

/// The training parameters the table holds, checked as `maddpg train` checks them.
pub fn train_params(t: &ParamTable) -> Result<TrainParams, NodeError> {
    // The game's defaults are the bottom layer: the table's values, typed, say which game.
    let game = t.read::<TrainParams>()?.scenario;
    let Value::Object(map) = t.to_json_of(&TrainParams::names()) else {
        return Err(NodeError::Run("parameters are not a table".into()));
    };
    // Before the combination is checked: the check's advice (a scripted team) is refused
    // here too.
    if map
        .get("opponent_pool")
        .and_then(Value::as_array)
        .is_some_and(|pool| !pool.is_empty())
    {
        return Err(NodeError::Param {
            name: "opponent_pool".into(),
            message: "a pool of opponents trains in process only (maddpg train): in the graph every agent is a policy node playing its own network; leave it empty here".into(),
        });
    }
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
        .map_err(NodeError::from)?;
    if p.critic_action != CriticAction::Control {
        return Err(NodeError::Param {
            name: "critic_action".into(),
            message: "the graph's transitions carry the control u; use critic_action:=control"
                .into(),
        });
    }
    for (name, rate) in [
        ("good_demo_rate", p.good_demo_rate),
        ("adv_demo_rate", p.adv_demo_rate),
    ] {
        if rate > 0.0 {
            return Err(NodeError::Param {
                name: name.into(),
                message: format!(
                    "{rate}: demonstrations train in process only (maddpg train): the policy nodes play their networks; use 0 here"
                ),
            });
        }
    }
    let design = ShapingWeights::default();
    let reshaped = [
        (
            "shaping_poacher_progress",
            p.shaping_poacher_progress != design.poacher_progress,
        ),
        (
            "shaping_poacher_capture",
            p.shaping_poacher_capture != design.poacher_capture,
        ),
        (
            "shaping_poacher_step_cost",
            p.shaping_poacher_step_cost != design.poacher_step_cost,
        ),
        (
            "shaping_chase_unseen",
            p.shaping_chase_unseen != design.chase_unseen,
        ),
    ];
    if let Some((name, _)) = reshaped.iter().find(|(_, changed)| *changed) {
        return Err(NodeError::Param {
            name: (*name).into(),
            message: "changes the shaped reward, which trains in process only (maddpg train): the simulator node shapes its rewards with the documented weights; leave it at its default here".into(),
        });
    }
    if p.select_every != 0 {
        return Err(NodeError::Param {
            name: "select_every".into(),
            message: format!(
                "{}: validations train in process only (maddpg train): they play the game beside the learner; use 0 here",
                p.select_every
            ),
        });
    }
    for (name, algorithm) in [("good_policy", p.good_policy), ("adv_policy", p.adv_policy)] {
        if !algorithm.learns() {
            return Err(NodeError::Param {
                name: name.into(),
                message: "'scripted' trains in process only (maddpg train): the graph's transitions do not carry the script's control at the next state, which the critics need; use maddpg or ddpg here".into(),
            });
        }
    }
    Ok(p)
}

/// One simulator stream as the trainer sees it: transitions so far, and the rewards of
/// its open episode (streams interleave, so each sums its own).
struct Stream {
    transitions: u64,
    /// Transitions from its current publisher (what `TrainingStatus` reports, so that a
    /// restarted simulator counts against its own).
    from_publisher: u64,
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

/// Where the run goes: `run_dir` (empty: a new `runs/<scenario>-NNN`), continued from
/// its checkpoint when `resume` is set, which needs `run_dir`.
fn run_folder(own: &TrainerParams) -> Result<RunFolder, NodeError> {
    match (own.resume, own.run_dir.as_str()) {
        (true, "") => Err(NodeError::Param {
            name: "resume".into(),
            message: "resume needs run_dir: the run folder whose checkpoint.json to continue"
                .into(),
        }),
        (true, d) => Ok(RunFolder::Resume(PathBuf::from(d))),
        (false, "") => Ok(RunFolder::New(None)),
        (false, d) => Ok(RunFolder::New(Some(PathBuf::from(d)))),
    }
}

/// Everything the node would refuse at start, without opening DDS: the training
/// parameters, and the checkpoint to resume (the launcher checks every node this way
/// before it starts any).
pub fn check(startup: &NodeStartup) -> Result<(), NodeError> {
    let params = train_params(&startup.params)?;
    if let RunFolder::Resume(dir) = run_folder(&startup.params.read::<TrainerParams>()?)?
        && let Some(ck) = resume_checkpoint(&dir)?
    {
        resume_learning(&dir, ck, &params)?;
    }
    Ok(())
}

/// Runs the trainer until its `episodes` are learned from or `stop` is set.
pub fn run(node: RosNode, stop: &AtomicBool) -> Result<TrainerSummary, NodeError> {
    let t = node.params();
    let params = train_params(&t)?;
    let own = t.read::<TrainerParams>()?;
    let run = run_folder(&own)?.open(params.scenario)?;
    let dir = run.dir.clone();
    let learning = match run.checkpoint {
        Some(ck) => resumed(&node, &dir, ck, &params)?,
        None => {
            if own.resume {
                node.log(&run.restart_note());
            }
            Learning::new(params.clone())?
        }
    };
    write_params(&dir, &params)?;
    let names = params.scenario.agent_names();
    let mut core = TrainerCore::new(params, dir, learning, &own)?;

    let mut transitions: Subscription<TransitionBatch> =
        node.subscription("/maddpg/transitions", qos::keep_all())?;
    let status_pub: Publisher<TrainingStatus> =
        node.publisher("/maddpg/training_status", qos::reliable(10))?;
    let mut weight_pubs: Vec<(Publisher<PolicyWeights>, String)> = Vec::with_capacity(names.len());
    for name in names {
        let topic = format!("/{name}/policy_weights");
        weight_pubs.push((node.publisher(&topic, qos::latched())?, topic));
    }
    let mut waiter = Waiter::new()?;
    waiter.register(&mut transitions, 0)?;
    let publish_weights = |core: &TrainerCore<_>, version: u64| -> Result<(), NodeError> {
        for (msg, (p, topic)) in core.weights(version)?.into_iter().zip(&weight_pubs) {
            publish(p, msg, topic)?;
        }
        Ok(())
    };
    publish_weights(&core, 0)?;
    node.log(&format!(
        "training {} for {} episodes into {}; initial weights published",
        core.params.scenario,
        core.params.episodes,
        core.dir.display()
    ));

    let status_period = Duration::from_secs_f64(own.status_period);
    let mut last_status = Instant::now();
    let mut health = TrainerHealth {
        out: Diagnostics::new(&node)?,
        refused: Since::default(),
        heard_any: false,
    };
    while !stop.load(Ordering::Relaxed) && !core.done() {
        let mut took = false;
        while !core.done() {
            health.report_if_due(&node, &core);
            let Ok(Some((batch, info))) = transitions.take() else {
                break;
            };
            let (writer, heard) = (info.publisher_gid(), Instant::now());
            took = true;
            health.heard_any = true;
            for tr in &batch.transitions {
                if core.done() {
                    break;
                }
                // What stops the trainer (a run folder it cannot write) is told on
                // /diagnostics before it goes.
                let taken = match core.take(tr, &writer, heard) {
                    Ok(t) => t,
                    Err(e) => {
                        health.failed(&node, &core.status(None), &e);
                        return Err(e);
                    }
                };
                if let Some(w) = &taken.warning {
                    node.warn(w);
                }
                if let Some(version) = taken.weights {
                    publish_weights(&core, version)?;
                }
                if let Some(line) = &taken.block_line {
                    crate::dds::log_line(line);
                }
            }
            // Draining a backlog can take long: the simulators wait on these counts.
            if last_status.elapsed() >= status_period {
                last_status = Instant::now();
                publish(&status_pub, core.status(None), "/maddpg/training_status")?;
            }
        }
        if last_status.elapsed() >= status_period {
            last_status = Instant::now();
            publish(&status_pub, core.status(None), "/maddpg/training_status")?;
        }
        if !took {
            waiter.wait(Duration::from_millis(50).min(status_period));
        }
    }
    let status = core.status(Some(NodeState::last(core.done())));
    let (summary, last_status, last_version) = match core.finish() {
        Ok(done) => done,
        Err(e) => {
            health.failed(&node, &status, &e);
            return Err(e);
        }
    };
    // The last report beside the last status, with the same counts.
    health.out.send(
        node.now(),
        &trainer_health(&last_status, 0, true),
        "finished",
    );
    publish(&status_pub, last_status, "/maddpg/training_status")?;
    let finished = last_version.1;
    // The final weights under their own version, after the last round's.
    for (msg, (p, topic)) in last_version.0.into_iter().zip(&weight_pubs) {
        publish(p, msg, topic)?;
    }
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

/// What taking one transition asks of the node.
#[derive(Debug, Default, PartialEq)]
pub struct Taken {
    /// A warning for /rosout: a refusal at its kind's 1st, 2nd, 4th, ... case, or a
    /// stream handed over to a new publisher.
    pub warning: Option<String>,
    /// New weights are due, under this version.
    pub weights: Option<u64>,
    /// A curve block ended (its files are written): the progress line, if asked for.
    pub block_line: Option<String>,
}

/// The trainer's work on what it receives, without DDS: each transition's admission
/// (`intake`), the learning, each stream's open-episode rewards, the counts and the
/// state, and the run folder's files. `run` only moves its messages; unit tests drive it
/// with transitions they make. `W` names a transition's publisher.
pub struct TrainerCore<W> {
    params: TrainParams,
    dir: PathBuf,
    learning: Learning,
    gate: StreamGate<W>,
    streams: BTreeMap<String, Stream>,
    agents: usize,
    weights_every: u64,
    progress: bool,
    version: u64,
    updates: u64,
    // Refused transitions, by kind: each warned about at its own 1st, 2nd, 4th, ... so
    // that one kind's flood does not hide the other's first cases.
    malformed: u64,
    off_stream: u64,
    last_loss: Option<(Vec<f32>, Vec<f32>)>,
    state: NodeState,
    started: Option<Instant>,
    actions: Vec<Action>,
}

/// Counts one more refusal of a kind and gives its warning at the kind's 1st, 2nd, 4th,
/// ... case, so that a flood stays a few lines.
fn refusal(count: &mut u64, what: String) -> Option<String> {
    *count += 1;
    count
        .is_power_of_two()
        .then(|| format!("{what} ({count} such so far)"))
}

impl<W: PartialEq + Clone> TrainerCore<W> {
    /// A trainer of `params` writing into `dir`, continuing `learning`.
    pub fn new(
        params: TrainParams,
        dir: PathBuf,
        learning: Learning,
        own: &TrainerParams,
    ) -> Result<Self, NodeError> {
        let agents = params.scenario.obs_dims().len();
        if agents > MAX_AGENTS {
            return Err(NodeError::Run(format!(
                "{} has {agents} agents; the trainer node handles at most {MAX_AGENTS}",
                params.scenario
            )));
        }
        Ok(Self {
            params,
            dir,
            learning,
            gate: StreamGate::new(Duration::from_secs_f64(own.stream_handover)),
            streams: BTreeMap::new(),
            agents,
            weights_every: own.weights_every.max(1),
            progress: own.progress,
            version: 0,
            updates: 0,
            malformed: 0,
            off_stream: 0,
            last_loss: None,
            state: NodeState::Waiting,
            started: None,
            actions: Vec::with_capacity(agents),
        })
    }

    /// Whether every episode of the run has been learned from.
    pub fn done(&self) -> bool {
        self.learning.episodes_done() >= self.params.episodes
    }

    /// Takes one transition sent by `writer`, heard at `heard`: refused (a warning, maybe),
    /// or learned from (weights due after every `weights_every` rounds, files at a block).
    pub fn take(
        &mut self,
        tr: &Transition,
        writer: &W,
        heard: Instant,
    ) -> Result<Taken, NodeError> {
        let mut taken = Taken::default();
        self.started.get_or_insert(heard);
        let n = self.agents;
        if let Err(e) = tr.validate(self.params.scenario.obs_dims()) {
            let what = format!("refused a transition from '{}': {e}", tr.stream_id);
            taken.warning = refusal(&mut self.malformed, what);
            return Ok(taken);
        }
        let admitted = match self
            .gate
            .admit(&tr.stream_id, writer, tr.episode, tr.step, heard)
        {
            Ok(a) => a,
            Err(e) => {
                let what = format!("refused a transition of stream '{}': {e}", tr.stream_id);
                taken.warning = refusal(&mut self.off_stream, what);
                return Ok(taken);
            }
        };
        // The id is copied once per stream, not once per transition.
        if !self.streams.contains_key(&tr.stream_id) {
            let fresh = Stream {
                transitions: 0,
                from_publisher: 0,
                original: vec![0.0; n],
                shaped: vec![0.0; n],
            };
            self.streams.insert(tr.stream_id.clone(), fresh);
        }
        let Some(stream) = self.streams.get_mut(&tr.stream_id) else {
            unreachable!("the stream was inserted above")
        };
        if admitted == Admitted::HandedOver {
            taken.warning = Some(format!(
                "stream '{}' has a new publisher (a restarted simulator?): its open episode is dropped and the stream starts afresh",
                tr.stream_id
            ));
            stream.original.fill(0.0);
            stream.shaped.fill(0.0);
            stream.from_publisher = 0;
        }
        self.actions.clear();
        self.actions.extend(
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
        let stats = self.learning.record_step(
            &obs_rows[..n],
            &self.actions,
            &tr.rewards,
            &next_rows[..n],
            tr.done,
            &[],
            &mut (),
        )?;
        stream.transitions += 1;
        stream.from_publisher += 1;
        for i in 0..n {
            stream.original[i] += f64::from(tr.original_rewards[i]);
            stream.shaped[i] += f64::from(tr.rewards[i]);
        }
        if let Some(s) = stats {
            self.updates += 1;
            self.state = NodeState::Training;
            self.last_loss = Some((
                s.agents.iter().map(|a| a.q_loss).collect(),
                s.agents.iter().map(|a| a.p_loss).collect(),
            ));
            if self.updates.is_multiple_of(self.weights_every) {
                self.version += 1;
                taken.weights = Some(self.version);
            }
        } else if self.state == NodeState::Waiting {
            self.state = NodeState::WarmingUp;
        }
        if tr.episode_over {
            self.learning.add_rewards(&stream.original, &stream.shaped);
            stream.original.fill(0.0);
            stream.shaped.fill(0.0);
            if self.learning.end_episode(None, &mut ()) {
                write_progress(&self.dir, &self.params, &self.learning)?;
                taken.block_line = self.block_line();
            }
        }
        Ok(taken)
    }

    fn block_line(&self) -> Option<String> {
        let b = self
            .learning
            .log()
            .blocks()
            .last()
            .filter(|_| self.progress)?;
        Some(format!(
            "episodes {:>6}  steps {:>8}  mean reward {:>9.3}  agents {:?}  {:.1} s",
            b.episode,
            self.learning.train_step(),
            b.total,
            b.agents
                .iter()
                .map(|r| (r * 1000.0).round() / 1000.0)
                .collect::<Vec<_>>(),
            self.started.map_or(0.0, |s| s.elapsed().as_secs_f64())
        ))
    }

    /// Transitions refused so far.
    pub fn rejected(&self) -> u64 {
        self.malformed + self.off_stream
    }

    /// The status message now, in `state` (default: the trainer's own).
    pub fn status(&self, state: Option<NodeState>) -> TrainingStatus {
        let mut status = status_message(
            &self.learning,
            self.updates,
            self.rejected(),
            &self.last_loss,
            state.unwrap_or(self.state),
        );
        for (id, s) in &self.streams {
            status.stream_ids.push(id.clone());
            status.stream_transitions.push(s.from_publisher);
        }
        status
    }

    /// Every actor's weights as messages of `version`.
    pub fn weights(&self, version: u64) -> Result<Vec<PolicyWeights>, NodeError> {
        let names = self.params.scenario.agent_names();
        (0..self.agents)
            .map(|i| {
                let policy = self.learning.learner().policy(i)?;
                Ok(crate::weights::weights_message(
                    i,
                    names[i],
                    version,
                    self.learning.train_step(),
                    policy,
                ))
            })
            .collect()
    }

    /// Ends the run: the final files, the summary, the last status, and the final
    /// weights (the next version) with whether every episode was learned from.
    #[allow(clippy::type_complexity)]
    pub fn finish(
        self,
    ) -> Result<(TrainerSummary, TrainingStatus, (Vec<PolicyWeights>, bool)), NodeError> {
        write_final(&self.dir, &self.params, &self.learning)?;
        let finished = self.done();
        let status = self.status(Some(NodeState::last(finished)));
        let weights = self.weights(self.version + 1)?;
        let summary = TrainerSummary {
            episodes: self.learning.episodes_done(),
            train_step: self.learning.train_step(),
            updates: self.updates,
            rejected: self.rejected(),
            seconds: self.started.map_or(0.0, |s| s.elapsed().as_secs_f64()),
            streams: self
                .streams
                .into_iter()
                .map(|(id, s)| (id, s.transitions))
                .collect(),
            dir: self.dir,
        };
        Ok((summary, status, (weights, finished)))
    }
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
    .map_err(NodeError::from)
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

/// The trainer's `/diagnostics`: the figures of its status message, what it refused
/// since the last report, and whether a simulator has been heard.
struct TrainerHealth {
    out: Diagnostics,
    refused: Since,
    heard_any: bool,
}

impl TrainerHealth {
    fn report_if_due<W: PartialEq + Clone>(&mut self, node: &RosNode, core: &TrainerCore<W>) {
        if !self.out.due() {
            return;
        }
        let status = core.status(None);
        let (refused, _) = self.refused.grew(status.rejected_messages, Instant::now());
        let health = trainer_health(&status, refused, self.heard_any);
        self.out.send(node.now(), &health, "training");
    }

    /// Tells, with its last `status`, that the trainer stops on `error`.
    fn failed(&mut self, node: &RosNode, status: &TrainingStatus, error: &NodeError) {
        let mut health = trainer_health(status, 0, self.heard_any);
        health.error(format!("stopped: {error}"));
        self.out.send(node.now(), &health, "");
        // Long enough for a reader that lost the report to ask for it again.
        std::thread::sleep(crate::dds::FINAL_LINGER);
    }
}

/// A trainer's health from its status message (so the two agree); `refused` since the
/// last report; `heard_any`: a transition has come.
fn trainer_health(status: &TrainingStatus, refused: u64, heard_any: bool) -> Health {
    let mut h = Health::new();
    h.value("state", &status.state)
        .value("episodes", status.episodes)
        .value("train steps", status.train_step)
        .value("updates", status.updates)
        .value("replay size", status.buffer_len)
        .value("rejected messages", status.rejected_messages)
        .value("streams", status.stream_ids.join(", "));
    if !heard_any {
        h.warn("no transitions yet: waiting for a simulator on /maddpg/transitions");
    }
    if refused > 0 {
        h.warn(format!(
            "{refused} transitions refused (malformed, or replayed from another stream) in the last report period"
        ));
    }
    h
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
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trainer_health_has_its_status_counts_and_warns_until_it_hears_a_simulator() {
        let status = TrainingStatus {
            episodes: 40,
            train_step: 391,
            updates: 24,
            buffer_len: 391,
            rejected_messages: 2,
            state: "running".into(),
            ..TrainingStatus::default()
        };
        let h = trainer_health(&status, 0, true);
        assert_eq!(h.level(), crate::diagnostics::Level::Ok);
        let s = h.status("/trainer", "training");
        let value = |k: &str| {
            s.values
                .iter()
                .find(|v| v.key == k)
                .map(|v| v.value.clone())
        };
        assert_eq!(value("updates").as_deref(), Some("24"));
        assert_eq!(value("replay size").as_deref(), Some("391"));
        assert_eq!(value("rejected messages").as_deref(), Some("2"));
        assert_eq!(s.message, "training");
        let h = trainer_health(&status, 0, false);
        assert!(
            h.status("/trainer", "")
                .message
                .contains("no transitions yet")
        );
        let h = trainer_health(&status, 2, true);
        assert_eq!(h.level(), crate::diagnostics::Level::Warn);
    }
    use crate::ParameterValue;
    use crate::names::NodeIdentity;

    /// Step `step` (1-based, of 25) of episode `episode` of stream `s` in `simple`.
    fn simple_step(episode: u64, step: u32) -> Transition {
        let x = step as f32 / 25.0;
        Transition {
            stream_id: "s".into(),
            episode,
            step,
            obs_dims: vec![4],
            obs: vec![0.0, 0.0, x, -x],
            next_obs: vec![0.1, 0.0, x + 0.01, -x],
            actions: vec![0.5, -0.5],
            rewards: vec![-x],
            original_rewards: vec![-x],
            done: false,
            episode_over: step == 25,
        }
    }

    fn core_for(episodes: u64, dir: &std::path::Path) -> TrainerCore<u32> {
        let params = TrainParams {
            episodes,
            save_rate: 5,
            batch_size: 4,
            hidden: vec![8, 8],
            ..TrainParams::for_game(GameName::Simple)
        };
        let own = TrainerParams {
            progress: true,
            ..TrainerParams::defaults(())
        };
        let learning = Learning::new(params.clone()).unwrap();
        TrainerCore::new(params, dir.to_path_buf(), learning, &own).unwrap()
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("trainer-core-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn the_core_learns_every_step_publishes_weights_after_rounds_and_writes_blocks() {
        let dir = scratch("learns");
        let mut core = core_for(10, &dir);
        let now = Instant::now();
        let (mut versions, mut blocks) = (Vec::new(), 0);
        'run: for episode in 0..20 {
            for step in 1..=25 {
                if core.done() {
                    break 'run;
                }
                let taken = core.take(&simple_step(episode, step), &1, now).unwrap();
                assert_eq!(taken.warning, None);
                versions.extend(taken.weights);
                blocks += usize::from(taken.block_line.is_some());
            }
        }
        // Warm-up is batch_size * max_episode_len = 100 steps, a round every 100 after.
        assert_eq!(versions, [1, 2]);
        assert_eq!(blocks, 2, "a progress line per 5-episode block");
        assert_eq!(core.status(None).state, NodeState::Training.to_string());
        assert!(dir.join("curve.csv").is_file() && dir.join("checkpoint.json").is_file());
        let (summary, status, (weights, finished)) = core.finish().unwrap();
        assert!(finished);
        assert_eq!(
            (summary.episodes, summary.train_step, summary.updates),
            (10, 250, 2)
        );
        assert_eq!(summary.streams.get("s"), Some(&250));
        assert_eq!(status.state, NodeState::last(true).to_string());
        assert_eq!(weights.len(), 1);
        assert_eq!(
            weights[0].version, 3,
            "the final weights come after the last round's"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_core_refuses_repeats_and_malformed_steps_and_warns_at_powers_of_two() {
        let dir = scratch("refuses");
        let mut core = core_for(10, &dir);
        let now = Instant::now();
        assert_eq!(
            core.take(&simple_step(0, 1), &1, now).unwrap(),
            Taken::default()
        );
        let mut warnings = Vec::new();
        for _ in 0..4 {
            warnings.push(core.take(&simple_step(0, 1), &1, now).unwrap().warning);
        }
        let said: Vec<bool> = warnings.iter().map(Option::is_some).collect();
        assert_eq!(
            said,
            [true, true, false, true],
            "at the 1st, 2nd and 4th repeat"
        );
        assert!(warnings[3].as_deref().unwrap().ends_with("(4 such so far)"));
        let mut bad = simple_step(0, 2);
        bad.obs[0] = f32::NAN;
        let w = core.take(&bad, &1, now).unwrap().warning.unwrap();
        assert!(w.starts_with("refused a transition from 's'"), "{w}");
        assert!(w.ends_with("(1 such so far)"), "its own count: {w}");
        // Another publisher of the live stream is refused too (its kind's 5th case: no
        // line), and nothing was learned from any of them.
        assert_eq!(
            core.take(&simple_step(0, 2), &2, now).unwrap(),
            Taken::default()
        );
        assert_eq!(core.rejected(), 6);
        assert_eq!(core.status(None).train_step, 1);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn training_parameters_are_described_and_refused_while_running() {
        let mut t = params(GameName::Simple);
        let e = t.set("lr", ParameterValue::Double(0.5)).unwrap_err();
        assert!(e.contains("read-only"), "{e}");
        // Read when the run starts, like every trainer parameter: refused, not ignored.
        let e = t
            .set("status_period", ParameterValue::Double(2.0))
            .unwrap_err();
        assert!(e.contains("read-only"), "{e}");
        let listing = t.reference_yaml("trainer");
        assert!(
            listing.contains("# Adam learning rate; read-only"),
            "{listing}"
        );
        // rcl cannot type an empty array: at its default it is a comment.
        assert!(
            listing.contains("    # opponent_pool: [] (the default;")
                && !listing.contains("opponent_pool: []\n"),
            "{listing}"
        );
    }

    #[test]
    fn an_invalid_combination_names_the_file_or_command_line_that_made_it() {
        let id = NodeIdentity::new("trainer", "/").unwrap();
        let file = b"trainer:\n  ros__parameters:\n    gamma: 2.0\n";
        let mut t = params(GameName::RangerPoacherUav);
        // A value outside its declared range is refused as the file loads, as rcl does.
        let e = t
            .load_file_bytes(file, "hand.yaml", &id)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("hand.yaml: parameter 'gamma' = 2 is out of range"),
            "{e}"
        );
        // Values each in range but not together: the layer that made it so is named.
        let file = b"trainer:\n  ros__parameters:\n    gamma: 0.9\n    buffer_capacity: 1000\n";
        t.load_file_bytes(file, "hand.yaml", &id).unwrap();
        let e = train_params(&t).unwrap_err().to_string();
        assert!(e.starts_with("hand.yaml: ") && e.contains("warm-up"), "{e}");
        // The command line mends it; then breaks another value and is named.
        t.apply_json("buffer_capacity", &Value::from(1_000_000), "command line")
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

    #[test]
    fn what_trains_in_process_only_is_refused_by_name() {
        let refused = |name: &str, value: Value| {
            let mut t = params(GameName::RangerPoacherUav);
            t.apply_json("batch_size", &Value::from(1024), "command line")
                .unwrap();
            t.apply_json(name, &value, "command line").unwrap();
            let e = train_params(&t).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains("in process only"), "{e}");
        };
        refused("adv_policy", Value::from("scripted"));
        refused("good_policy", Value::from("scripted"));
        refused("adv_demo_rate", Value::from(0.5));
        refused("good_demo_rate", Value::from(0.25));
        let save_rate = TrainParams::for_game(GameName::RangerPoacherUav).save_rate as u64;
        refused("select_every", Value::from(4 * save_rate));
        refused("opponent_pool", Value::from(vec!["runs/poacher"]));
        let reshaped = |name: &str, value: Value| {
            let mut t = params(GameName::RangerPoacherUav);
            t.apply_json("reward", &Value::from("shaped"), "command line")
                .unwrap();
            t.apply_json(name, &value, "command line").unwrap();
            let e = train_params(&t).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains("in process only"), "{e}");
        };
        reshaped("shaping_poacher_capture", Value::from(5.0));
        reshaped("shaping_poacher_progress", Value::from(2.0));
        reshaped("shaping_chase_unseen", Value::from(true));
        reshaped("shaping_poacher_step_cost", Value::from(0.01));
    }
}
