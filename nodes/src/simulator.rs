//! The simulator node: steps the game, publishes what each agent observes, waits for the
//! agents' `cmd_vel` (lock-step) or uses their latest (real time), and publishes the
//! experience for the trainer. The physics is the world crate's; this module only moves
//! messages.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use maddpg_learn::settings::{RewardChoice, TrainParams};
use maddpg_learn::train::game_stream;
use maddpg_msgs::builtin_interfaces::Time;
use maddpg_msgs::geometry_msgs::{Pose, PoseArray, Twist, TwistStamped, Vector3};
use maddpg_msgs::nav_msgs::Odometry;
use maddpg_msgs::rosgraph_msgs::Clock;
use maddpg_msgs::std_msgs::{ColorRGBA, Header};
use maddpg_msgs::tf2_msgs::TFMessage;
use maddpg_msgs::visualization_msgs::{Marker, MarkerArray};
use maddpg_msgs::{
    AgentObservation, AgentObservationBatch, CommandBatch, Episode, NodeState, RosMessage,
    SimulatorStatus, StepMeta, TrainingStatus, TransitionBatch,
};
use maddpg_params::Params;
use maddpg_world::{AgentId, Control, Env, GameName, Vec2};
use ros2_client::Publisher;

use crate::dds::{NodeError, RosNode, Subscription, Waiter, Writer, publish, qos};
use crate::diagnostics::{Diagnostics, Health, Since};
use crate::frames::{Frames, Heading};
use crate::record::{RecordError, RecordQos, RecordedTopic, Recorder};
use crate::sim_control::{ControlReply, ControlRequest, Pending, SimControl};
use crate::worlds::{Worlds, stamp_of};
use crate::{NodeStartup, ParamTable, ParameterValue};

/// How often a running simulator looks for world-control requests.
const CONTROL_POLL: Duration = Duration::from_millis(10);

/// How long lock-step waits for an agent's command before sending its observation again.
const RESEND_AFTER: Duration = Duration::from_millis(50);

maddpg_params::params! {
    /// The simulator node's parameters.
    #[derive(Clone, Debug, PartialEq)]
    pub struct SimulatorParams {
        /// The game
        #[param(read_only)]
        scenario: GameName = GameName::DEFAULT,
        /// Seed of the episode stream (the trainer's seed: world 0 plays the in-process run's episodes)
        #[param(range(0, i64::MAX), read_only)]
        seed: u64 = 0,
        /// Which episode stream of the seed: stream s plays seed + s * 2^32, so simulators never repeat each other
        #[param(range(0, 65535), read_only)]
        stream_index: u64 = 0,
        /// Name of this stream in transitions and episodes; empty: the node's full name
        #[param(read_only)]
        stream_id: String = String::new(),
        /// Time limit in steps; 0: the game's (25 simple, 50 ranger_poacher_uav)
        #[param(range(0, 1_000_000), read_only)]
        max_episode_len: u32 = 0,
        /// Stop after this many episodes; 0: run until stopped
        #[param(range(0, i64::MAX))]
        episodes: u64 = 0,
        /// Reward in transitions: the game's, or the potential-shaped one
        #[param(read_only)]
        reward: RewardChoice = RewardChoice::Original,
        /// Discount of the shaping potentials (the learner's gamma)
        #[param(range(0.0, 1.0), read_only)]
        gamma: f64 = 0.95,
        /// lockstep: step when every agent answered; realtime: step at `rate` with the latest commands
        #[param(choices("lockstep", "realtime"))]
        mode: String = "lockstep".into(),
        /// Steps per second in realtime mode (10 = the world's own time)
        #[param(range(0.1, 10000.0))]
        rate: f64 = 10.0,
        /// Seconds to wait for a command (lockstep) or to keep using one (realtime); then zero
        #[param(range(0.001, 3600.0))]
        command_timeout: f64 = 1.0,
        /// Seconds to wait at start for every policy (and the trainer) to appear and answer
        #[param(range(0.1, 3600.0), read_only)]
        startup_timeout: f64 = 60.0,
        /// Do not start before a trainer subscribes to /maddpg/transitions
        #[param(read_only)]
        wait_for_trainer: bool = false,
        /// Publish odometry and markers every this many steps; 0: never
        #[param(range(0, 1_000_000))]
        visualization_every: u64 = 1,
        /// Steps per /maddpg/transitions message (a batch also ends with its episode)
        #[param(range(1, 50))]
        transitions_per_message: usize = 25,
        /// Worlds stepped at once (training): world w plays its own episode stream (stream_index's seed + w * 2^48; its transitions and episodes name the stream <stream_id>/w, world 0 <stream_id>) and the worlds share `episodes`; each agent gets one maddpg_msgs/AgentObservationBatch per step on <agent>/observation_batch and answers with one CommandBatch on <agent>/command_batch (policy inputs:=observation_batch); lockstep only; odometry, /tf and markers show world 0. 1: the per-robot topics (observation, cmd_vel)
        #[param(range(1, 1024), read_only)]
        worlds: usize = 1,
        /// rosbag2 folder (MCAP) to record into: observations, commands, odometry, markers, clock, transitions, episodes; empty: none
        #[param(read_only)]
        record: String = String::new(),
        /// Hold the game before its next step until set false (by `ros2 param set`, rclpy...): a tool that must see a run from its first step starts the graph paused, joins it, then lets it go
        paused: bool = false,
        /// Log a line per finished episode: how it ended, its returns and the outcomes so far (`maddpg launch deploy` sets it)
        progress: bool = false,
        /// Seconds between /maddpg/simulator_status messages (counts of steps and of commands not taken as sent)
        #[param(range(0.05, 3600.0))]
        status_period: f64 = 1.0,
        /// Most /clock messages per wall-clock second (every step when stepping slower); 0: every step
        #[param(range(0.0, 1.0e6))]
        clock_rate_limit: f64 = 200.0,
        /// Hold the game while this many transitions are published but not yet taken by the trainer (its /maddpg/training_status): keeps a slow link to the trainer from flooding; 0: never hold
        #[param(range(0, 1_000_000_000))]
        max_steps_ahead: u64 = 0,
        /// The fixed frame of /tf, odometry's parent and the markers (REP 105's `map`/`world`)
        #[param(read_only)]
        world_frame: String = "world".into(),
        /// Each agent's odometry frame, under its namespace: `<ns>/<agent>/odom`
        #[param(read_only)]
        odom_frame: String = "odom".into(),
        /// Each agent's body frame, under its namespace: `<ns>/<agent>/base_link` (x along its velocity)
        #[param(read_only)]
        base_frame: String = "base_link".into(),
        /// The type each agent's cmd_vel is read as: geometry_msgs/msg/TwistStamped (what the policy nodes send; lock-step matches its stamp) or plain geometry_msgs/msg/Twist (teleop tools, many stacks; answers the step waited for)
        #[param(choices("twist_stamped", "twist"), read_only)]
        command_type: String = "twist_stamped".into(),
        /// The frame of a command's velocity when it names none (every Twist, a TwistStamped with an empty frame_id): world, or the agent's base_link (x along its velocity, angular z turns it)
        #[param(choices("world", "base_link"))]
        command_frame: String = "world".into(),
    }
}

/// The simulator's parameters.
pub fn params() -> ParamTable {
    // The simulator is the /clock source: it runs on the time it publishes unless told not to.
    let mut t = ParamTable::with_use_sim_time(
        true,
        "Stamp what it publishes (odometry, /tf, markers, /diagnostics, /rosout) with the simulated time it publishes on /clock; false: with the system clock (observations and the commands answering them keep the simulated stamp, lock-step's key)",
    );
    // A fixed declaration with distinct names: always declarable.
    t.declare_specs(&SimulatorParams::specs(()))
        .expect("simulator parameters are well-formed");
    t
}

/// The episode stream world `world` of this simulator plays.
fn build_env(p: &SimulatorParams, world: usize) -> Result<Env, NodeError> {
    let bad = |name: &str, message: String| NodeError::Param {
        name: name.into(),
        message,
    };
    let mut settings = TrainParams::for_game(p.scenario);
    settings.seed = p
        .seed
        .wrapping_add(p.stream_index << 32)
        .wrapping_add((world as u64) << 48);
    if p.max_episode_len > 0 {
        settings.max_episode_len = p.max_episode_len;
    }
    settings.gamma = p.gamma as f32;
    settings.reward = p.reward;
    settings
        .validate()
        .map_err(|e| bad("reward", e.to_string()))?;
    game_stream(&settings, 0).map_err(|e| bad("reward", e.to_string()))
}

/// Everything the node would refuse at start, without opening DDS: the game and its
/// settings, and the bag folder (the launcher checks every node this way before it
/// starts any).
pub fn check(startup: &NodeStartup) -> Result<(), NodeError> {
    let p = startup.params.read::<SimulatorParams>()?;
    build_env(&p, 0)?;
    check_worlds(&p)?;
    if !p.record.is_empty() {
        Recorder::check_folder(Path::new(&p.record)).map_err(|e| NodeError::Param {
            name: "record".into(),
            message: e.to_string(),
        })?;
    }
    Ok(())
}

/// What several worlds rule out: real time (each step waits for every world's answer)
/// and recording (a bag holds one world's per-robot topics).
fn check_worlds(p: &SimulatorParams) -> Result<(), NodeError> {
    if p.worlds > 1 {
        let bad = |name: &str, message: &str| NodeError::Param {
            name: name.into(),
            message: message.into(),
        };
        if p.mode != "lockstep" {
            return Err(bad(
                "mode",
                "several worlds (worlds > 1, the vectorized training mode) step in lockstep only: set mode:=lockstep, or worlds:=1 for realtime",
            ));
        }
        if !p.record.is_empty() {
            return Err(bad(
                "record",
                "a bag records one world's per-robot topics: set worlds:=1 to record",
            ));
        }
    }
    Ok(())
}

struct AgentLink {
    name: String,
    /// Its ROS name: the namespace of its topics and its frames.
    namespace: String,
    /// Resolved names of its observation, cmd_vel and odom topics.
    topics: [String; 3],
    link: AgentTopics,
    odom: Writer<Odometry>,
    commands: AgentCommands,
    /// Where its base_link points.
    heading: Heading,
}

/// How an agent's observations go out and its commands come in.
enum AgentTopics {
    /// One world: its structured observation and its cmd_vel, per robot.
    Robot {
        observation: Writer<AgentObservation>,
        cmd_vel: CommandReader,
    },
    /// Several worlds: one message each way per step, for every world.
    Batch {
        observations: Writer<AgentObservationBatch>,
        commands: Subscription<CommandBatch>,
        /// Its answer to the step waited for, by world.
        controls: Vec<Control>,
    },
}

impl AgentTopics {
    /// Whether its policy node is matched both ways.
    fn matched(&self, node: &RosNode) -> bool {
        match self {
            Self::Robot {
                observation,
                cmd_vel,
            } => observation.get_subscription_count(node) > 0 && cmd_vel.publisher_count(node) > 0,
            Self::Batch {
                observations,
                commands,
                ..
            } => {
                observations.get_subscription_count(node) > 0
                    && commands.get_publisher_count(&node.node()) > 0
            }
        }
    }
}

/// An agent's cmd_vel subscription, of the type `command_type` names.
enum CommandReader {
    Stamped(Subscription<TwistStamped>),
    Plain(Subscription<Twist>),
}

impl CommandReader {
    fn open(node: &RosNode, topic: &str, plain: bool) -> Result<Self, NodeError> {
        let qos = qos::best_effort(10);
        Ok(if plain {
            Self::Plain(node.subscription(topic, qos)?)
        } else {
            Self::Stamped(node.subscription(topic, qos)?)
        })
    }

    fn register(&mut self, waiter: &Waiter, token: usize) -> Result<(), NodeError> {
        match self {
            Self::Stamped(s) => waiter.register(s, token),
            Self::Plain(s) => waiter.register(s, token),
        }
    }

    fn publisher_count(&self, node: &RosNode) -> usize {
        match self {
            Self::Stamped(s) => s.get_publisher_count(&node.node()),
            Self::Plain(s) => s.get_publisher_count(&node.node()),
        }
    }

    /// The next command waiting, as a `TwistStamped`, with the `Twist` itself when it was
    /// one: a plain `Twist` carries no stamp or frame, so it is given the stamp of the step
    /// waited for (`answering`: it answers whatever step is open) and an empty frame
    /// (`command_frame` decides).
    fn take(&mut self, answering: Option<Time>) -> Option<(TwistStamped, Option<Twist>)> {
        match self {
            Self::Stamped(s) => s.take().ok().flatten().map(|(cmd, _)| (cmd, None)),
            Self::Plain(s) => s.take().ok().flatten().map(|(twist, _)| {
                let stamped = TwistStamped {
                    header: Header {
                        stamp: answering.unwrap_or_default(),
                        frame_id: String::new(),
                    },
                    twist,
                };
                (stamped, Some(twist))
            }),
        }
    }
}

/// The frame a command's velocity is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandFrame {
    /// The world frame (`world_frame`), as the policy nodes send.
    World,
    /// The agent's `base_link`: x along its heading, angular z turns it.
    BaseLink,
}

impl CommandFrame {
    /// The frame of a command whose header names `frame_id`, for an agent with these
    /// frames: the world or its odom (the same, REP 105's static identity here), or its
    /// base_link; `default` when empty; `None` (refused) for any other frame.
    pub fn of(frame_id: &str, default: CommandFrame, frames: &Frames, agent: &str) -> Option<Self> {
        match frame_id {
            "" => Some(default),
            f if f == frames.world || f == frames.odom(agent) => Some(Self::World),
            f if f == frames.base_link(agent) => Some(Self::BaseLink),
            _ => None,
        }
    }
}

/// What an agent's commands have been, without DDS: the latest good one, whether it
/// answered the step waited for (lock-step), and whether it fell silent (real time).
#[derive(Clone, Debug, PartialEq)]
pub struct AgentCommands {
    command_speed: f64,
    latest: Option<(Control, Instant)>,
    answered: bool,
    /// Real time: its last command has gone past `command_timeout` (warned once).
    silent: bool,
    /// Real time: a command of its has come since the simulator started (said once).
    heard: bool,
}

/// A change in an agent's commanding that the simulator tells about (real time).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandNotice {
    /// Its first command: from here on, a silence is a policy node gone (a tool, or a
    /// test, waits for this line before it takes one away).
    First,
    /// Its last command is older than `command_timeout`: driven with zero until back.
    Silent,
    /// Commanding again after a silence.
    Back,
}

impl AgentCommands {
    /// An agent driven at most at `command_speed`, with no command yet.
    pub fn new(command_speed: f64) -> Self {
        Self {
            command_speed,
            latest: None,
            answered: false,
            silent: false,
            heard: false,
        }
    }

    /// Takes a received command heard at `now` in `frame` (`None`: a frame it cannot be
    /// in), with the agent's `heading` now, counting what is wrong with it; with `stamp`
    /// (lock-step) only one answering that step counts, and marks it answered.
    pub fn receive(
        &mut self,
        cmd: &TwistStamped,
        stamp: Option<Time>,
        frame: Option<CommandFrame>,
        heading: &Heading,
        now: Instant,
        stats: &mut SimulatorStats,
    ) {
        let control = match judge_command(cmd, stamp, frame, heading, self.command_speed) {
            Command::Refused => {
                stats.refused_commands += 1;
                return;
            }
            Command::Stale => {
                stats.stale_commands += 1;
                return;
            }
            Command::Clamped(c) => {
                stats.clamped_commands += 1;
                c
            }
            Command::Taken(c) => c,
        };
        self.latest = Some((control, now));
        if stamp.is_some() {
            self.answered = true;
        }
    }

    /// Lock-step: waits for an answer to the next step.
    pub fn await_answer(&mut self) {
        self.answered = false;
    }

    /// Lock-step: it answered the step waited for, in every world at once (a batch).
    pub fn answer_all(&mut self) {
        self.answered = true;
    }

    /// Lock-step: whether it answered the step waited for.
    pub fn answered(&self) -> bool {
        self.answered
    }

    /// Lock-step: its answer to the step, or zero when it did not answer in time.
    pub fn lockstep_control(&self) -> Control {
        match self.latest {
            Some((u, _)) if self.answered => u,
            _ => Control::ZERO,
        }
    }

    /// Real time at `now`: its latest command if not older than `timeout`, else zero,
    /// and what changed in its commanding, to be told once.
    pub fn realtime_control(
        &mut self,
        now: Instant,
        timeout: Duration,
    ) -> (Control, Option<CommandNotice>) {
        let fresh = self
            .latest
            .filter(|(_, at)| now.saturating_duration_since(*at) <= timeout);
        let control = fresh.map_or(Control::ZERO, |(u, _)| u);
        if self.latest.is_some() && !self.heard {
            self.heard = true;
            return (control, Some(CommandNotice::First));
        }
        let notice = match (fresh.is_some(), self.silent) {
            (false, false) if self.latest.is_some() => {
                self.silent = true;
                Some(CommandNotice::Silent)
            }
            (true, true) => {
                self.silent = false;
                Some(CommandNotice::Back)
            }
            _ => None,
        };
        (control, notice)
    }

    /// Whether it has fallen silent (real time).
    pub fn silent(&self) -> bool {
        self.silent
    }

    /// The game paused: its commands start afresh when it goes on.
    pub fn forget(&mut self) {
        self.latest = None;
        self.silent = false;
    }
}

/// The parameters that may change while the simulator runs, read from the table once
/// per change rather than looked up by name in every step.
struct Live {
    episodes: u64,
    realtime: bool,
    command_timeout: Duration,
    period: Duration,
    transitions_per_message: usize,
    visualization_every: u64,
    clock_rate_limit: f64,
    status_period: Duration,
    paused: bool,
    progress: bool,
    max_steps_ahead: u64,
    command_frame: CommandFrame,
    use_sim_time: bool,
}

impl Live {
    fn new(p: &SimulatorParams, use_sim_time: bool) -> Self {
        Self {
            command_frame: if p.command_frame == "base_link" {
                CommandFrame::BaseLink
            } else {
                CommandFrame::World
            },
            use_sim_time,
            episodes: p.episodes,
            realtime: p.mode == "realtime",
            command_timeout: Duration::from_secs_f64(p.command_timeout),
            // The declared range keeps the rate at 0.1 or more.
            period: Duration::from_secs_f64(1.0 / p.rate),
            transitions_per_message: p.transitions_per_message,
            visualization_every: p.visualization_every,
            clock_rate_limit: p.clock_rate_limit,
            status_period: Duration::from_secs_f64(p.status_period),
            paused: p.paused,
            progress: p.progress,
            max_steps_ahead: p.max_steps_ahead,
        }
    }

    /// The stamp of what is published at `sim_step` on the clock the simulator runs on:
    /// the step's simulated time, or the system clock without `use_sim_time`.
    fn stamp(&self, node: &RosNode, sim_step: u64) -> Time {
        if self.use_sim_time {
            stamp_of(sim_step)
        } else {
            node.now()
        }
    }
}

/// A `~/step` under way: its caller waits for the last of its steps.
struct Stepping {
    pending: Pending,
    asked: u32,
    left: u32,
}

/// Where a simulator stands when it reports: what its status would say now.
struct Moment<'a> {
    stamp: Time,
    state: NodeState,
    stats: &'a SimulatorStats,
    /// Transitions sent (the status's count of them).
    published: u64,
    agents: &'a [AgentLink],
    intake: &'a TrainerIntake,
    /// Agents whose first command it still waits for.
    late: &'a [&'a str],
}

/// What a simulator's health report tells of its commands and steps.
struct Counts<'a> {
    stats: &'a SimulatorStats,
    /// Transitions sent (the open batch is not).
    published: u64,
    /// Agents driven with zero for want of a fresh command.
    silent: &'a [&'a str],
    /// Steps per second over the last report period.
    rate: f64,
    /// Commands missed in the last report period.
    missed: u64,
    /// Commands refused or clamped in the last report period.
    bad: u64,
}

/// A simulator's health from its counts and the trainer's intake (`training`: it feeds
/// a trainer, so a trainer it does not hear is an error).
fn simulator_health(
    state: NodeState,
    counts: &Counts,
    intake: &TrainerIntake,
    training: bool,
) -> Health {
    let Counts {
        stats,
        published,
        silent,
        rate,
        missed,
        bad,
    } = *counts;
    let mut h = Health::new();
    h.value("state", state)
        .value("steps", stats.steps)
        .value("episodes", stats.episodes)
        .value("steps per second", format!("{rate:.1}"))
        .value("missed commands", stats.missed_commands)
        .value("stale commands", stats.stale_commands)
        .value("refused commands", stats.refused_commands)
        .value("clamped commands", stats.clamped_commands)
        .value("silent agents", silent.join(", "))
        .value("transitions unconfirmed", intake.unconfirmed(published));
    if !silent.is_empty() {
        h.warn(format!("{} silent: driven with zero", silent.join(", ")));
    }
    if missed > 0 {
        h.warn(format!(
            "{missed} commands missed in the last report period"
        ));
    }
    if bad > 0 {
        h.warn(format!(
            "{bad} commands refused (NaN/inf, unknown frame) or clamped (too fast) in the last report period"
        ));
    }
    if training {
        if !intake.heard_any() && stats.steps > 0 {
            h.error("no training status heard: the trainer may not be taking transitions");
        } else if intake.is_quiet() {
            h.error(format!(
                "the trainer has taken none of this stream's transitions for over {:.0} s",
                TRAINER_QUIET.as_secs_f64()
            ));
        }
    }
    h
}

/// Answers every world-control request with `why` (the simulator no longer plays), and
/// sends the replies still held.
fn refuse_controls(control: &mut SimControl, why: &str, at: u64) {
    for (pending, _) in control.take() {
        control.reply(pending, ControlReply::refused(why, at));
    }
    control.send_ready();
}

/// The simulator's `/diagnostics`: its counts (those of its status), the rates over the
/// last second, and what is wrong.
struct SimulatorHealth {
    out: Diagnostics,
    wait_for_trainer: bool,
    steps: Since,
    missed: Since,
    bad: Since,
}

impl SimulatorHealth {
    fn new(out: Diagnostics, wait_for_trainer: bool) -> Self {
        Self {
            out,
            wait_for_trainer,
            steps: Since::default(),
            missed: Since::default(),
            bad: Since::default(),
        }
    }

    /// Before the first step: which of its agents (and the trainer) it still waits for.
    fn waiting(&mut self, node: &RosNode, live: &Live, missing: &[String]) {
        if !self.out.due() {
            return;
        }
        let mut h = Health::new();
        h.value("waiting for", missing.join(", "));
        h.error(format!(
            "waiting for {} before the first step",
            missing.join(", ")
        ));
        self.out.send(live.stamp(node, 0), &h, "");
    }

    fn report_if_due(&mut self, now: &Moment) {
        if self.out.due() {
            self.report(now);
        }
    }

    fn report(&mut self, now: &Moment) {
        let at = Instant::now();
        let stats = now.stats;
        let (_, rate) = self.steps.grew(stats.steps, at);
        let (missed, _) = self.missed.grew(stats.missed_commands, at);
        let (bad, _) = self
            .bad
            .grew(stats.refused_commands + stats.clamped_commands, at);
        let silent: Vec<&str> = now
            .agents
            .iter()
            .filter(|a| a.commands.silent())
            .map(|a| a.name.as_str())
            .collect();
        let counts = Counts {
            stats,
            published: now.published,
            silent: &silent,
            rate,
            missed,
            bad,
        };
        let mut h = simulator_health(now.state, &counts, now.intake, self.wait_for_trainer);
        if !now.late.is_empty() {
            h.error(format!(
                "waiting for the first command from {} (a policy answers once it has weights)",
                now.late.join(", ")
            ));
        }
        self.out.send(now.stamp, &h, &now.state.to_string());
    }
}

/// The recording of a run, if one was asked for (`-p record:=DIR`).
struct Tape {
    bag: Option<(Recorder, TapeTopics)>,
    fqn: String,
}

struct TapeTopics {
    observations: Vec<RecordedTopic>,
    commands: Vec<RecordedTopic>,
    odometry: Vec<RecordedTopic>,
    clock: RecordedTopic,
    markers: RecordedTopic,
    tf: RecordedTopic,
    tf_static: RecordedTopic,
    transitions: RecordedTopic,
    episodes: RecordedTopic,
}

impl Tape {
    /// `plain`: the commands are plain `Twist`s (`command_type`).
    fn open(
        node: &RosNode,
        dir: &str,
        agents: &[AgentLink],
        plain: bool,
    ) -> Result<Self, NodeError> {
        let fqn = node.fqn();
        if dir.is_empty() {
            return Ok(Self { bag: None, fqn });
        }
        let bad = |e: RecordError| NodeError::Param {
            name: "record".into(),
            message: e.to_string(),
        };
        let mut r = Recorder::create(Path::new(dir)).map_err(bad)?;
        let q = |reliable, depth| RecordQos {
            reliable,
            transient_local: false,
            depth,
        };
        let mut topics = TapeTopics {
            observations: Vec::new(),
            commands: Vec::new(),
            odometry: Vec::new(),
            clock: r
                .topic::<Clock>(&node.resolve("clock"), q(false, 1))
                .map_err(bad)?,
            markers: r
                .topic::<MarkerArray>(&node.resolve("world/markers"), q(true, 1))
                .map_err(bad)?,
            tf: r.topic::<TFMessage>("/tf", q(true, 100)).map_err(bad)?,
            tf_static: r
                .topic::<TFMessage>(
                    "/tf_static",
                    RecordQos {
                        reliable: true,
                        transient_local: true,
                        depth: 1,
                    },
                )
                .map_err(bad)?,
            transitions: r
                .topic::<TransitionBatch>("/maddpg/transitions", q(true, qos::TRANSITION_DEPTH))
                .map_err(bad)?,
            episodes: r
                .topic::<Episode>("/maddpg/episodes", q(true, 100))
                .map_err(bad)?,
        };
        for a in agents {
            let [obs, cmd, odom] = &a.topics;
            topics
                .observations
                .push(r.topic::<AgentObservation>(obs, q(true, 10)).map_err(bad)?);
            let commands = if plain {
                r.topic::<Twist>(cmd, q(true, 10))
            } else {
                r.topic::<TwistStamped>(cmd, q(true, 10))
            };
            topics.commands.push(commands.map_err(bad)?);
            topics
                .odometry
                .push(r.topic::<Odometry>(odom, q(true, 10)).map_err(bad)?);
        }
        Ok(Self {
            bag: Some((r, topics)),
            fqn,
        })
    }

    /// Records `msg` on the topic `pick` chooses. A write that fails (a full disk, say)
    /// ends the recording with a warning, keeping what was written; the run goes on.
    fn put<M: RosMessage>(&mut self, pick: impl FnOnce(&TapeTopics) -> RecordedTopic, msg: &M) {
        let Some((r, topics)) = self.bag.as_mut() else {
            return;
        };
        let topic = pick(topics);
        if let Err(e) = r.write(topic, msg) {
            crate::dds::log_line(&format!("[{}] recording stopped: {e}", self.fqn));
            if let Some((r, _)) = self.bag.take() {
                let _ = r.finish();
            }
        }
    }

    fn finish(&mut self, node: &RosNode) {
        if let Some((r, _)) = self.bag.take() {
            match r.finish() {
                Ok(s) => node.log(&format!(
                    "recorded {} messages into {} (rosbag2, MCAP)",
                    s.counts.values().sum::<u64>(),
                    s.dir.display()
                )),
                Err(e) => node.warn(&format!("recording: {e}")),
            }
        }
    }
}

impl Drop for Tape {
    /// An error path that leaves the run still closes the bag, so it stays readable.
    fn drop(&mut self) {
        if let Some((r, _)) = self.bag.take() {
            let _ = r.finish();
        }
    }
}

/// Counters of one simulator run.
#[derive(Debug, Default, Clone, Copy)]
pub struct SimulatorStats {
    /// Steps taken, over all worlds (a step of 4 worlds is 4).
    pub steps: u64,
    /// Episodes finished, over all worlds.
    pub episodes: u64,
    /// Commands that did not come in time (replaced by zero).
    pub missed_commands: u64,
    /// Commands answering another step's stamp (late, or repeated), ignored.
    pub stale_commands: u64,
    /// Commands with a NaN or infinite velocity, or in a frame other than the world and
    /// the agent's base_link, dropped.
    pub refused_commands: u64,
    /// Commands faster than the agent's command speed, applied as a full control.
    pub clamped_commands: u64,
    /// Lock-step observations sent again to an agent that had not answered within 50 ms
    /// (one per agent and time).
    pub resent_observations: u64,
    /// Wall-clock seconds from the first step.
    pub seconds: f64,
}

/// Runs the simulator until `episodes` are done or `stop` is set.
pub fn run(node: RosNode, stop: &AtomicBool) -> Result<SimulatorStats, NodeError> {
    let p = node.params().read::<SimulatorParams>()?;
    let envs = (0..p.worlds)
        .map(|w| build_env(&p, w))
        .collect::<Result<Vec<_>, _>>()?;
    let env = &envs[0];
    let game = env.game().name();
    let spec = game.spec();
    let stream_id = match &p.stream_id {
        s if s.is_empty() => node.fqn(),
        s => s.clone(),
    };
    let frames = Frames::new(
        &node.startup().identity.namespace,
        &p.world_frame,
        &p.odom_frame,
        &p.base_frame,
    );
    check_worlds(&p)?;
    let plain_commands = p.command_type == "twist";
    let mut agents = Vec::with_capacity(spec.agent_names.len());
    let mut waiter = Waiter::new()?;
    // Topics and frames by the agent's ROS name (`agent_0`); messages carry the
    // original's (`agent 0`).
    for (i, (ns, name)) in spec.agent_names.iter().zip(spec.original_names).enumerate() {
        let obs_topic = format!("{ns}/observation");
        let cmd_topic = format!("{ns}/cmd_vel");
        let link = if p.worlds == 1 {
            let mut cmd_vel = CommandReader::open(&node, &cmd_topic, plain_commands)?;
            cmd_vel.register(&waiter, i)?;
            AgentTopics::Robot {
                observation: node.writer(&obs_topic, qos::reliable(10))?,
                cmd_vel,
            }
        } else {
            // The same QoS as the per-robot topics, for the same reasons.
            let mut commands =
                node.subscription(&format!("{ns}/command_batch"), qos::best_effort(10))?;
            waiter.register(&mut commands, i)?;
            AgentTopics::Batch {
                observations: node.writer(&format!("{ns}/observation_batch"), qos::reliable(10))?,
                commands,
                controls: vec![Control::ZERO; p.worlds],
            }
        };
        let odom = node.writer(&format!("{ns}/odom"), qos::reliable(10))?;
        agents.push(AgentLink {
            name: name.to_string(),
            namespace: ns.to_string(),
            topics: [
                node.resolve(&obs_topic),
                node.resolve(&cmd_topic),
                node.resolve(&format!("{ns}/odom")),
            ],
            link,
            odom,
            commands: AgentCommands::new(env.game().world().command_speed(i)),
            heading: Heading::new(env.game().world().params.dt),
        });
    }
    let clock: Publisher<Clock> = node.publisher("clock", qos::best_effort(1))?;
    let mut markers: Writer<MarkerArray> = node.writer("world/markers", qos::reliable(1))?;
    let mut animals: Writer<PoseArray> = node.writer("world/animals", qos::reliable(1))?;
    // tf2's QoS: the dynamic broadcaster's reliable depth 100, the static one's latched.
    let mut tf: Writer<TFMessage> = node.writer("/tf", qos::reliable(100))?;
    let tf_static: Publisher<TFMessage> = node.publisher("/tf_static", qos::latched())?;
    let transitions: Publisher<TransitionBatch> =
        node.publisher("/maddpg/transitions", qos::keep_all())?;
    let episodes_pub: Publisher<Episode> =
        node.publisher("/maddpg/episodes", qos::reliable(100))?;
    let status: Subscription<TrainingStatus> =
        node.subscription("/maddpg/training_status", qos::reliable(10))?;
    let mut reports = StatusReports {
        publisher: node.publisher("/maddpg/simulator_status", qos::reliable(10))?,
        last: Instant::now(),
    };
    let mut health = SimulatorHealth::new(Diagnostics::new(&node)?, p.wait_for_trainer);
    let mut control = SimControl::create(&node)?;

    let mut tape = Tape::open(&node, &p.record, &agents, plain_commands)?;
    let mut live = Live::new(&p, node.uses_sim_time());
    node.set_own_sim_time(stamp_of(0));
    // Once, latched: a tool that joins at any time gets the tree's fixed part.
    let statics = TFMessage {
        transforms: agents
            .iter()
            .map(|a| frames.world_to_odom(&a.namespace, live.stamp(&node, 0)))
            .collect(),
    };
    tape.put(|t| t.tf_static, &statics);
    publish(&tf_static, statics, "/tf_static")?;
    let startup_timeout = Duration::from_secs_f64(p.startup_timeout);
    let connected = wait_for_graph(
        &node,
        &agents,
        &transitions,
        p.wait_for_trainer,
        startup_timeout,
        stop,
        &mut |missing| health.waiting(&node, &live, missing),
    )?;
    if !connected {
        return Ok(SimulatorStats::default());
    }
    let worlds_said = match p.worlds {
        1 => String::new(),
        n => format!(" of {n} worlds"),
    };
    node.log(&format!(
        "{} stream '{stream_id}'{worlds_said}: {} agents connected, {} mode",
        game,
        agents.len(),
        p.mode
    ));

    let n_agents = agents.len();
    let mut controls = vec![Control::ZERO; agents.len() * p.worlds];
    let mut worlds = Worlds::new(envs, &stream_id);
    let stream_ids: Vec<String> = worlds.stream_ids().map(String::from).collect();
    let mut stats = SimulatorStats::default();
    let start = Instant::now();
    let mut first = true;
    let mut last_clock: Option<Instant> = None;
    let mut warned = SimulatorStats::default();
    let mut params_seen = node.params_generation();
    let mut next_due: Option<Instant> = None;
    let mut intake = TrainerIntake::default();
    let mut holds = 0u64;
    let mut stepping: Option<Stepping> = None;
    let mut episode_shown = None;
    let mut last_control = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        // A parameter set from outside (rclpy, say) takes effect from the next step on.
        if node.params_generation() != params_seen {
            params_seen = node.params_generation();
            live = Live::new(
                &node.params().read::<SimulatorParams>()?,
                node.uses_sim_time(),
            );
            if live.realtime && worlds.len() > 1 {
                live.realtime = false;
                node.warn("mode set to realtime: several worlds (worlds > 1) step in lockstep only, so they go on in lockstep");
            }
            // `paused` set false from outside ends a ~/step as ~/pause false does.
            if !live.paused
                && let Some(s) = stepping.take()
            {
                let why = format!(
                    "resumed (paused set false) after {} of {} steps",
                    s.asked - s.left,
                    s.asked
                );
                control.reply(s.pending, ControlReply::refused(why, worlds.sim_step()));
            }
        }
        let max_episodes = live.episodes;
        if max_episodes > 0 && stats.episodes >= max_episodes {
            break;
        }
        // Transitions sent: the open batch's steps are not out yet.
        let published = stats.steps - worlds.unsent();
        // Looked at every CONTROL_POLL, not every step: a few thousand lock-step steps a
        // second need not each read three service queues.
        let requests = if last_control.elapsed() >= CONTROL_POLL || live.paused {
            last_control = Instant::now();
            control.take()
        } else {
            Vec::new()
        };
        for (pending, request) in requests {
            let at = worlds.sim_step();
            let reply = match request {
                ControlRequest::Pause(hold) => {
                    if !hold && let Some(s) = stepping.take() {
                        let taken = s.asked - s.left;
                        let why = format!("resumed by ~/pause after {taken} of {} steps", s.asked);
                        control.reply(s.pending, ControlReply::refused(why, at));
                    }
                    match node.set_param("paused", ParameterValue::Bool(hold)) {
                        Ok(()) => {
                            live.paused = hold;
                            let what = if hold { "paused at" } else { "running from" };
                            ControlReply::done(format!("{what} step {at}"), at)
                        }
                        Err(e) => ControlReply::refused(e, at),
                    }
                }
                ControlRequest::Reset if p.wait_for_trainer => ControlReply::refused(
                    "refused: a trainer takes this simulator's transitions (wait_for_trainer), and a reset would cut an episode short, so the run would no longer play the episodes `maddpg train` plays; reset a simulator that is not training",
                    at,
                ),
                ControlRequest::Reset if worlds.len() > 1 => ControlReply::refused(
                    "refused: this simulator steps several worlds (worlds > 1), each in its own episode; reset a simulator of one world",
                    at,
                ),
                ControlRequest::Reset => {
                    let (ended, batch) = worlds.world_mut(0).reset_episode();
                    if let Some(batch) = batch {
                        tape.put(|t| t.transitions, &batch);
                        publish(&transitions, batch, "/maddpg/transitions")?;
                    }
                    for a in agents.iter_mut() {
                        a.commands.forget();
                    }
                    let what = format!(
                        "episode {} reset at step {at}: episode {} begins",
                        ended + 1,
                        ended + 2
                    );
                    node.log(&what);
                    ControlReply::done(what, at)
                }
                ControlRequest::Step(_) if live.realtime => ControlReply::refused(
                    "refused: ~/step is for lockstep mode, where each step waits for every agent's command; this simulator runs in realtime mode (set mode:=lockstep)",
                    at,
                ),
                ControlRequest::Step(_) if !live.paused => ControlReply::refused(
                    "refused: the simulation is running; pause it first (~/pause with data: true), then step",
                    at,
                ),
                ControlRequest::Step(0) => {
                    ControlReply::refused("refused: steps must be at least 1", at)
                }
                ControlRequest::Step(_) if stepping.is_some() => {
                    let s = stepping.as_ref().map_or((0, 0), |s| (s.asked, s.left));
                    ControlReply::refused(
                        format!(
                            "refused: a step of {} is under way ({} left); wait for its answer",
                            s.0, s.1
                        ),
                        at,
                    )
                }
                ControlRequest::Step(n) => {
                    stepping = Some(Stepping {
                        pending,
                        asked: n,
                        left: n,
                    });
                    continue;
                }
            };
            control.reply(pending, reply);
        }
        control.send_ready();
        health.report_if_due(&Moment {
            stamp: live.stamp(&node, worlds.sim_step()),
            state: if live.paused && stepping.is_none() {
                NodeState::Paused
            } else {
                NodeState::Running
            },
            stats: &stats,
            published,
            agents: &agents,
            intake: &intake,
            late: &[],
        });
        if live.paused && stepping.is_none() {
            // The real-time schedule and the agents' commands start afresh when the game
            // goes on, as at the first step.
            next_due = None;
            for a in agents.iter_mut() {
                a.commands.forget();
            }
            reports.send_if_due(
                live.status_period,
                &stream_id,
                NodeState::Paused,
                &stats,
                &agents,
                intake.unconfirmed(published),
            )?;
            std::thread::sleep(Duration::from_millis(10));
            continue;
        }
        hear_trainer(&status, &mut intake, &stream_ids, published);
        tell_intake(&node, &mut intake, published);
        let holding = intake.hold(
            published,
            live.max_steps_ahead,
            startup_timeout,
            Instant::now(),
        );
        if holding {
            if holds == 0 || holds.is_power_of_two() {
                node.warn(&format!(
                    "{} transitions published and not yet taken by the trainer (max_steps_ahead): holding the game until it catches up",
                    intake.unconfirmed(published)
                ));
            }
            holds += 1;
            reports.send_if_due(
                live.status_period,
                &stream_id,
                NodeState::Running,
                &stats,
                &agents,
                intake.unconfirmed(published),
            )?;
            std::thread::sleep(Duration::from_millis(10));
            continue;
        }
        if worlds.plan(live.episodes).is_empty() {
            // Every world has played its share; the count above ends the run.
            std::thread::sleep(Duration::from_millis(10));
            continue;
        }
        // World 0 is the one shown (odometry, /tf, markers) and the one of the per-robot
        // topics.
        let meta = worlds.meta();
        // Each episode starts with every base_link along the world's x.
        if episode_shown != Some(meta.episode) {
            episode_shown = Some(meta.episode);
            for a in agents.iter_mut() {
                a.heading.reset();
            }
        }
        let (realtime, timeout) = (live.realtime, live.command_timeout);
        let rules = CommandRules {
            frames: &frames,
            default_frame: live.command_frame,
        };
        if realtime {
            let period = live.period;
            publish_observations(&node, &worlds, &mut agents, &meta, &frames.world, &mut tape)?;
            // From the previous step's time, so a new rate applies at once; a simulator
            // far behind (stopped in a debugger, say) starts afresh instead of racing.
            let now = Instant::now();
            let due = match next_due {
                Some(d) if d + period > now => d + period,
                _ => now + period,
            };
            next_due = Some(due);
            while Instant::now() < due && !stop.load(Ordering::Relaxed) {
                take_commands(&mut agents, None, &[0], &rules, &mut stats, &mut tape);
                waiter.wait(due.saturating_duration_since(Instant::now()));
            }
            take_commands(&mut agents, None, &[0], &rules, &mut stats, &mut tape);
            let now = Instant::now();
            for (c, a) in controls.iter_mut().zip(agents.iter_mut()) {
                let (control, notice) = a.commands.realtime_control(now, timeout);
                *c = control;
                // Said once each; in a silence the agent drifts under zero control.
                match notice {
                    Some(CommandNotice::First) => {
                        node.log(&format!("first cmd_vel from {}", a.name));
                    }
                    Some(CommandNotice::Silent) => node.warn(&format!(
                        "no cmd_vel from {} for {:.2} s (command_timeout): driving it with zero until it is back",
                        a.name,
                        timeout.as_secs_f64()
                    )),
                    Some(CommandNotice::Back) => {
                        node.log(&format!("{} is commanding again", a.name));
                    }
                    None => {}
                }
            }
        } else {
            let patience = if first { startup_timeout } else { timeout };
            // A wait of up to `startup_timeout` still reports and answers held replies.
            let sim_step = worlds.sim_step();
            let mut upkeep = |stats: &SimulatorStats, agents: &[AgentLink]| {
                control.send_ready();
                if !health.out.due() {
                    return;
                }
                let late: Vec<&str> = agents
                    .iter()
                    .filter(|a| first && !a.commands.answered())
                    .map(|a| a.name.as_str())
                    .collect();
                health.report(&Moment {
                    stamp: live.stamp(&node, sim_step),
                    state: NodeState::Running,
                    stats,
                    published,
                    agents,
                    intake: &intake,
                    late: &late,
                });
            };
            let waited = lockstep_commands(
                &node,
                &worlds,
                &mut agents,
                &mut waiter,
                &meta,
                &rules,
                patience,
                first,
                stop,
                &mut stats,
                &mut tape,
                &mut upkeep,
            );
            if let Err(e) = waited {
                if let Some(s) = stepping.take() {
                    let why = format!("the simulator stopped: {e}");
                    control.reply(s.pending, ControlReply::refused(why, sim_step));
                }
                return Err(e);
            }
            for &w in worlds.active() {
                for (i, a) in agents.iter().enumerate() {
                    controls[w * n_agents + i] = match &a.link {
                        AgentTopics::Robot { .. } => a.commands.lockstep_control(),
                        AgentTopics::Batch { controls, .. } if a.commands.answered() => controls[w],
                        AgentTopics::Batch { .. } => Control::ZERO,
                    };
                }
            }
        }
        if stop.load(Ordering::Relaxed) {
            break;
        }
        first = false;
        warn_about_commands(&node, &stats, &mut warned);
        stats.steps += worlds.active().len() as u64;
        worlds.step(&controls, live.transitions_per_message);
        for (_, stepped) in worlds.take_stepped() {
            if let Some(batch) = stepped.batch {
                tape.put(|t| t.transitions, &batch);
                publish(&transitions, batch, "/maddpg/transitions")?;
            }
            if let Some((episode, line)) = stepped.episode {
                if live.progress {
                    node.log(&line);
                }
                tape.put(|t| t.episodes, &episode);
                publish(&episodes_pub, episode, "/maddpg/episodes")?;
                stats.episodes += 1;
            }
        }
        let (env, sim_step) = (worlds.world(0).env(), worlds.sim_step());
        node.set_own_sim_time(stamp_of(sim_step));
        for (i, a) in agents.iter_mut().enumerate() {
            a.heading.follow(env.game().world().bodies[i].vel);
        }
        let every = live.visualization_every;
        if every > 0 && sim_step.is_multiple_of(every) {
            publish_visualization(
                &node,
                env,
                &frames,
                &mut agents,
                &mut markers,
                &mut tf,
                &mut animals,
                live.stamp(&node, sim_step),
                &mut tape,
            )?;
        }
        // Every ros2-client node's spinner subscribes to /clock, so a tick per lock-step
        // step costs each node a message: past a few hundred steps per second, tools get a
        // tick at the limited rate (it is there for `use_sim_time` nodes, not for learning).
        let limit = live.clock_rate_limit;
        let clock_due =
            last_clock.is_none_or(|at| limit <= 0.0 || at.elapsed().as_secs_f64() * limit >= 1.0);
        // A step of ~/step is always ticked: the caller's sim-time nodes see where it ended.
        if clock_due || stepping.is_some() {
            last_clock = Some(Instant::now());
            let tick = Clock {
                clock: stamp_of(sim_step),
            };
            tape.put(|t| t.clock, &tick);
            // Best effort: a lost tick is replaced by the next one.
            let _ = clock.publish(tick);
        }
        reports.send_if_due(
            live.status_period,
            &stream_id,
            NodeState::Running,
            &stats,
            &agents,
            intake.unconfirmed(stats.steps - worlds.unsent()),
        )?;
        if let Some(s) = stepping.as_mut() {
            s.left -= 1;
            if s.left == 0 {
                let asked = s.asked;
                if let Some(s) = stepping.take() {
                    let what = format!("took {asked} steps; now at step {sim_step}");
                    control.reply(s.pending, ControlReply::done(what, sim_step));
                }
            }
        }
    }
    stats.seconds = start.elapsed().as_secs_f64();
    let at = worlds.sim_step();
    if let Some(s) = stepping.take() {
        let why = format!(
            "the simulator stopped after {} of {} steps",
            s.asked - s.left,
            s.asked
        );
        control.reply(s.pending, ControlReply::refused(why, at));
    }
    for batch in worlds.flush() {
        tape.put(|t| t.transitions, &batch);
        publish(&transitions, batch, "/maddpg/transitions")?;
    }
    tape.finish(&node);
    // ros2-client does not expose RustDDS's wait for acknowledgements, and a trainer busy
    // with an update round, or behind a slow link, may be far behind: when training, stay
    // until the trainer says it took every transition of this stream (or has finished, or
    // is gone, or has taken nothing more for startup_timeout), so none dies with this
    // participant.
    if p.wait_for_trainer && !stop.load(Ordering::Relaxed) {
        let lingering = Instant::now();
        while !stop.load(Ordering::Relaxed) {
            hear_trainer(&status, &mut intake, &stream_ids, stats.steps);
            tell_intake(&node, &mut intake, stats.steps);
            refuse_controls(
                &mut control,
                "refused: the run is over; the simulator waits for the trainer to take its last transitions",
                at,
            );
            health.report_if_due(&Moment {
                stamp: live.stamp(&node, at),
                state: NodeState::Running,
                stats: &stats,
                published: stats.steps,
                agents: &agents,
                intake: &intake,
                late: &[],
            });
            if intake.over || intake.all_taken(stats.steps) {
                break;
            }
            if transitions.get_subscription_count(&node.node()) == 0 {
                break;
            }
            let moved = intake.moved().map_or(lingering, |m| m.max(lingering));
            if moved.elapsed() >= startup_timeout {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let left = intake.unconfirmed(stats.steps);
        if !intake.heard_any() && !stop.load(Ordering::Relaxed) {
            node.warn(&format!(
                "stopping without a training status heard in {:.0} s: the trainer may not have all of this stream's {} transitions",
                startup_timeout.as_secs_f64(),
                stats.steps
            ));
        } else if !intake.over && left > 0 {
            node.warn(&format!(
                "stopping with {left} of this stream's {} transitions not confirmed taken by the trainer (nothing more taken for startup_timeout = {:.0} s, or the trainer is gone): they may be lost",
                stats.steps,
                startup_timeout.as_secs_f64()
            ));
        }
    }
    let finished = live.episodes > 0 && stats.episodes >= live.episodes;
    let state = NodeState::last(finished);
    reports.send(
        &stream_id,
        state,
        &stats,
        &agents,
        intake.unconfirmed(stats.steps),
    )?;
    // The last report beside the last status, with the same counts.
    health.report(&Moment {
        stamp: live.stamp(&node, at),
        state,
        stats: &stats,
        published: stats.steps,
        agents: &agents,
        intake: &intake,
        late: &[],
    });
    let linger = Instant::now();
    while linger.elapsed() < crate::dds::FINAL_LINGER {
        refuse_controls(&mut control, "refused: the simulator is stopping", at);
        std::thread::sleep(Duration::from_millis(20));
    }
    node.log(&format!(
        "stopped after {} steps, {} episodes in {:.1} s ({:.0} steps/s); {} commands missed, {} stale, {} refused (NaN/inf), {} clamped, {} observations sent again",
        stats.steps,
        stats.episodes,
        stats.seconds,
        stats.steps as f64 / stats.seconds.max(1e-9),
        stats.missed_commands,
        stats.stale_commands,
        stats.refused_commands,
        stats.clamped_commands,
        stats.resent_observations
    ));
    Ok(stats)
}

/// What the simulator knows of the trainer's intake of its stream, from
/// `/maddpg/training_status`: how many of its published transitions the trainer has
/// taken, so that it neither stops before they are all taken (they would die with its
/// participant) nor runs far ahead of a slow link. Without DDS, unit-tested.
#[derive(Debug, Clone, Default)]
pub struct TrainerIntake {
    /// The status publisher heard last (a new one is a restarted trainer).
    trainer: Option<[u8; 16]>,
    /// The trainer's count for this stream in its last status.
    taken: Option<u64>,
    /// Transitions published before a restarted trainer began counting: gone for good.
    written_off: u64,
    /// Transitions the hold no longer waits for: the count stood still for the stall
    /// time while they were out (the end of a run still waits for them).
    given_up: u64,
    /// When the count last changed.
    moved: Option<Instant>,
    /// The trainer said it has finished or stopped.
    pub over: bool,
    /// Since when the trainer has been quiet (told once by [`Self::notice`]).
    quiet_since: Option<Instant>,
    /// When its last status came.
    heard: Option<Instant>,
    /// When the hold last gave up (its stall is counted from the later of this and the
    /// count's last move).
    gave_up: Option<Instant>,
}

/// How long the trainer's count of a stream may stand still, with transitions out,
/// before the simulator says so: its status period is a second.
pub const TRAINER_QUIET: Duration = Duration::from_secs(3);

/// A change in the trainer's intake worth a line on `/rosout`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IntakeNotice {
    /// It has taken nothing for [`TRAINER_QUIET`] with this many transitions out.
    Quiet(u64),
    /// It takes transitions again, after being quiet this long.
    Back(Duration),
}

impl TrainerIntake {
    /// Takes in one training status, heard when `published` transitions of this
    /// simulator's streams (one per world) were out.
    pub fn heard(
        &mut self,
        status: &TrainingStatus,
        from: [u8; 16],
        streams: &[impl AsRef<str>],
        published: u64,
        now: Instant,
    ) {
        let count = status
            .stream_ids
            .iter()
            .zip(&status.stream_transitions)
            .filter(|(id, _)| streams.iter().any(|s| s.as_ref() == id.as_str()))
            .map(|(_, n)| n)
            .sum();
        if let Some(t) = self.trainer
            && t != from
        {
            // Another publisher of training status: a restarted trainer once the one heard
            // has been quiet for TRAINER_QUIET (it reports every second), else a tool or
            // a replay, which is not listened to.
            if self
                .heard
                .is_some_and(|h| now.duration_since(h) < TRAINER_QUIET)
            {
                return;
            }
            // A restarted trainer counts from zero what it gets; what was on its way to
            // the old one is gone.
            self.written_off = published.saturating_sub(count);
            self.given_up = 0;
        }
        if self.trainer != Some(from) || self.taken != Some(count) {
            self.moved = Some(now);
        }
        self.trainer = Some(from);
        self.heard = Some(now);
        self.taken = Some(count);
        // Given up on and taken after all: no longer to be subtracted.
        self.given_up = self.given_up.min(self.unconfirmed(published));
        self.over = NodeState::parse(&status.state).is_some_and(NodeState::is_over);
    }

    /// Whether any training status has been heard.
    pub fn heard_any(&self) -> bool {
        self.heard.is_some()
    }

    /// Published transitions the hold waits for: [`Self::unconfirmed`] less those given
    /// up on.
    fn ahead(&self, published: u64) -> u64 {
        self.unconfirmed(published).saturating_sub(self.given_up)
    }

    /// Published transitions the trainer has not said it took (0 before it is heard).
    pub fn unconfirmed(&self, published: u64) -> u64 {
        self.taken.map_or(0, |t| {
            published.saturating_sub(self.written_off.saturating_add(t))
        })
    }

    /// Whether to hold the game at `now` with `published` transitions out and at most
    /// `max_ahead` allowed unconfirmed (0: no limit). A count that has not moved for
    /// `stall` while held lets the game go on, so a miscount (a trainer restarted before
    /// it was first heard) cannot hold it forever; the end of the run still waits for
    /// every transition.
    pub fn hold(&mut self, published: u64, max_ahead: u64, stall: Duration, now: Instant) -> bool {
        if max_ahead == 0 || self.over || self.ahead(published) < max_ahead {
            return false;
        }
        let still = self.moved.max(self.gave_up);
        if still.is_some_and(|m| now.duration_since(m) >= stall) {
            self.given_up = self.unconfirmed(published);
            self.gave_up = Some(now);
            return false;
        }
        true
    }

    /// When the count last moved.
    pub fn moved(&self) -> Option<Instant> {
        self.moved
    }

    /// What to tell about the trainer's intake at `now`, once per quiet spell: it went
    /// quiet (a link down, a trainer stuck) or came back.
    pub fn notice(&mut self, published: u64, now: Instant) -> Option<IntakeNotice> {
        let moved = self.moved?;
        match self.quiet_since {
            None if !self.over
                && self.unconfirmed(published) > 0
                && now.duration_since(moved) >= TRAINER_QUIET =>
            {
                self.quiet_since = Some(moved);
                Some(IntakeNotice::Quiet(self.unconfirmed(published)))
            }
            Some(since) if moved > since => {
                self.quiet_since = None;
                Some(IntakeNotice::Back(moved.duration_since(since)))
            }
            _ => None,
        }
    }

    /// Whether the trainer was found quiet by [`Self::notice`] and is not back yet.
    pub fn is_quiet(&self) -> bool {
        self.quiet_since.is_some()
    }

    /// Whether the trainer has said it took every one of `published` transitions.
    pub fn all_taken(&self, published: u64) -> bool {
        self.taken.is_some() && self.unconfirmed(published) == 0
    }
}

/// Says on `/rosout` when the trainer goes quiet on this stream and when it is back.
fn tell_intake(node: &RosNode, intake: &mut TrainerIntake, published: u64) {
    match intake.notice(published, Instant::now()) {
        Some(IntakeNotice::Quiet(out)) => node.warn(&format!(
            "the trainer has taken none of this stream's transitions for {:.0} s, with {out} not yet taken (a slow or broken link, or a busy trainer); its status says transitions_unconfirmed",
            TRAINER_QUIET.as_secs_f64()
        )),
        Some(IntakeNotice::Back(after)) => node.log(&format!(
            "the trainer is taking this stream's transitions again, after {:.1} s",
            after.as_secs_f64()
        )),
        None => {}
    }
}

/// Takes in every training status waiting on `status`.
fn hear_trainer(
    status: &Subscription<TrainingStatus>,
    intake: &mut TrainerIntake,
    stream_ids: &[String],
    published: u64,
) {
    while let Ok(Some((s, info))) = status.take() {
        let from = info.publisher_gid().to_bytes16();
        intake.heard(&s, from, stream_ids, published, Instant::now());
    }
}

/// `/maddpg/simulator_status`, every `status_period` and when the simulator stops.
struct StatusReports {
    publisher: Publisher<SimulatorStatus>,
    /// When the last report went out.
    last: Instant,
}

impl StatusReports {
    /// Publishes the report now.
    fn send(
        &mut self,
        stream_id: &str,
        state: NodeState,
        stats: &SimulatorStats,
        agents: &[AgentLink],
        unconfirmed: u64,
    ) -> Result<(), NodeError> {
        self.last = Instant::now();
        let report = status_message(stream_id, state, stats, agents, unconfirmed);
        publish(&self.publisher, report, "/maddpg/simulator_status")
    }

    /// Publishes the report if `period` has passed since the last one.
    fn send_if_due(
        &mut self,
        period: Duration,
        stream_id: &str,
        state: NodeState,
        stats: &SimulatorStats,
        agents: &[AgentLink],
        unconfirmed: u64,
    ) -> Result<(), NodeError> {
        if self.last.elapsed() < period {
            return Ok(());
        }
        self.send(stream_id, state, stats, agents, unconfirmed)
    }
}

/// The status report of a simulator: its counts so far and its silent agents.
fn status_message(
    stream_id: &str,
    state: NodeState,
    stats: &SimulatorStats,
    agents: &[AgentLink],
    unconfirmed: u64,
) -> SimulatorStatus {
    SimulatorStatus {
        stream_id: stream_id.to_string(),
        state: state.to_string(),
        steps: stats.steps,
        episodes: stats.episodes,
        missed_commands: stats.missed_commands,
        stale_commands: stats.stale_commands,
        refused_commands: stats.refused_commands,
        clamped_commands: stats.clamped_commands,
        silent_agents: agents
            .iter()
            .filter(|a| a.commands.silent())
            .map(|a| a.name.clone())
            .collect(),
        transitions_unconfirmed: unconfirmed,
    }
}

/// Waits until every agent's policy node (and the trainer, if asked for) is matched: true,
/// or false when stopped first, so a stopped simulator never says its agents connected.
fn wait_for_graph(
    node: &RosNode,
    agents: &[AgentLink],
    transitions: &Publisher<TransitionBatch>,
    wait_for_trainer: bool,
    timeout: Duration,
    stop: &AtomicBool,
    while_waiting: &mut dyn FnMut(&[String]),
) -> Result<bool, NodeError> {
    let start = Instant::now();
    let mut said = false;
    // A policy for several worlds reads their batches.
    let batch = match agents.first().map(|a| &a.link) {
        Some(AgentTopics::Batch { .. }) => " -p inputs:=observation_batch",
        _ => "",
    };
    loop {
        let missing: Vec<String> = agents
            .iter()
            .filter(|a| !a.link.matched(node))
            .map(|a| a.name.clone())
            .chain(
                (wait_for_trainer && transitions.get_subscription_count(&node.node()) == 0)
                    .then(|| "trainer".to_string()),
            )
            .collect();
        if missing.is_empty() {
            return Ok(true);
        }
        if stop.load(Ordering::Relaxed) {
            return Ok(false);
        }
        while_waiting(&missing);
        if !said {
            said = true;
            node.log(&format!(
                "waiting for {} (policy nodes: `maddpg node policy --ros-args -r __ns:=/<agent>{batch}`)",
                missing.join(", ")
            ));
        }
        if start.elapsed() > timeout {
            return Err(NodeError::Timeout(format!(
                "no policy node answered for {} (and trainer: {wait_for_trainer}) within startup_timeout = {:.0} s; start `maddpg node policy --ros-args -p agent:=<name>{batch}` for each",
                missing.join(", "),
                timeout.as_secs_f64()
            )));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Publishes the observation of every agent that has not answered this step yet: per
/// robot (one world, `meta` is its step) or one batch for every active world. Positions
/// and velocities are in `world` (`world_frame`), which a policy's answer names again.
fn publish_observations(
    node: &RosNode,
    worlds: &Worlds,
    agents: &mut [AgentLink],
    meta: &StepMeta,
    world: &str,
    tape: &mut Tape,
) -> Result<(), NodeError> {
    let env = worlds.world(0).env();
    for (i, a) in agents
        .iter_mut()
        .enumerate()
        .filter(|(_, a)| !a.commands.answered())
    {
        // A subscriber that stopped acknowledging (a killed policy node, until its lease
        // runs out; a hung tool) costs a remade publisher, and the step goes on.
        match &mut a.link {
            AgentTopics::Robot { observation, .. } => {
                let mut msg =
                    AgentObservation::from_observation(&env.game().observation(AgentId(i)), meta);
                msg.header.frame_id.clear();
                msg.header.frame_id.push_str(world);
                tape.put(|t| t.observations[i], &msg);
                node.write(observation, msg)?;
            }
            AgentTopics::Batch { observations, .. } => {
                let msg = observation_batch(worlds, i, &a.name, world, &meta.stream_id);
                node.write(observations, msg)?;
            }
        }
    }
    Ok(())
}

/// Agent `agent`'s observations in every active world of `worlds`, as one message.
fn observation_batch(
    worlds: &Worlds,
    agent: usize,
    name: &str,
    frame: &str,
    stream_id: &str,
) -> AgentObservationBatch {
    let game = worlds.world(0).env().game();
    let active = worlds.active();
    let obs_dim = game.obs_dims()[agent];
    let mut msg = AgentObservationBatch {
        header: Header {
            stamp: worlds.stamp(),
            frame_id: frame.to_string(),
        },
        scenario: game.name().to_string(),
        agent_id: agent as u8,
        agent_name: name.to_string(),
        obs_dim: obs_dim as u32,
        worlds: Vec::with_capacity(active.len()),
        episodes: Vec::with_capacity(active.len()),
        steps: Vec::with_capacity(active.len()),
        inputs: Vec::with_capacity(active.len() * obs_dim),
        stream_id: stream_id.to_string(),
    };
    for &w in active {
        let world = worlds.world(w);
        msg.worlds.push(w as u32);
        msg.episodes.push(world.env().episode());
        msg.steps.push(world.env().step_in_episode());
        msg.inputs.extend_from_slice(world.input(agent));
    }
    msg
}

/// Warns on /rosout when a count of bad commands reaches a power of two (1, 2, 4, ...):
/// a publisher gone wrong is told about without flooding the log.
fn warn_about_commands(node: &RosNode, stats: &SimulatorStats, warned: &mut SimulatorStats) {
    let counts = [
        (
            stats.refused_commands,
            &mut warned.refused_commands,
            "dropped a cmd_vel with a NaN or infinite velocity, or in a frame other than the world and the agent's base_link",
        ),
        (
            stats.clamped_commands,
            &mut warned.clamped_commands,
            "a cmd_vel was faster than the agent can be driven; applied as a full control",
        ),
    ];
    for (count, seen, what) in counts {
        if count > *seen {
            *seen = count;
            if count.is_power_of_two() {
                node.warn(&format!("{what} ({count} so far)"));
            }
        }
    }
}

/// How commands are read: the frames they may name and the one they are in otherwise.
struct CommandRules<'a> {
    frames: &'a Frames,
    default_frame: CommandFrame,
}

/// Reads every waiting command; keeps the latest per agent. With `stamp`, only commands
/// answering that stamp count (and mark the agent as answered); a batch (several worlds,
/// lock-step only) answers for each of the `active` worlds.
fn take_commands(
    agents: &mut [AgentLink],
    stamp: Option<Time>,
    active: &[usize],
    rules: &CommandRules,
    stats: &mut SimulatorStats,
    tape: &mut Tape,
) {
    for (i, a) in agents.iter_mut().enumerate() {
        match &mut a.link {
            AgentTopics::Robot { cmd_vel, .. } => {
                while let Some((cmd, plain)) = cmd_vel.take(stamp) {
                    match &plain {
                        Some(twist) => tape.put(|t| t.commands[i], twist),
                        None => tape.put(|t| t.commands[i], &cmd),
                    }
                    let frame = CommandFrame::of(
                        &cmd.header.frame_id,
                        rules.default_frame,
                        rules.frames,
                        &a.namespace,
                    );
                    a.commands
                        .receive(&cmd, stamp, frame, &a.heading, Instant::now(), stats);
                }
            }
            AgentTopics::Batch {
                commands, controls, ..
            } => {
                while let Ok(Some((batch, _))) = commands.take() {
                    let Some(stamp) = stamp else { continue };
                    let speed = a.commands.command_speed;
                    let world = &rules.frames.world;
                    let to = Answering {
                        agent: i,
                        stamp,
                        active,
                    };
                    if take_batch(&batch, &to, world, speed, controls, stats) {
                        a.commands.answer_all();
                    }
                }
            }
        }
    }
}

/// What a command batch must answer: agent `agent`'s step at `stamp` in the `active`
/// worlds.
struct Answering<'a> {
    agent: usize,
    stamp: Time,
    active: &'a [usize],
}

/// Takes a command batch answering `to` into `controls` (by world), counting what is
/// wrong: true when it answers the step. A batch of another agent, for other worlds, or
/// in a frame other than the world, is refused whole (one refused command); a NaN or
/// infinite velocity is refused for its world, which gets zero.
fn take_batch(
    batch: &CommandBatch,
    to: &Answering,
    world_frame: &str,
    command_speed: f64,
    controls: &mut [Control],
    stats: &mut SimulatorStats,
) -> bool {
    let active = to.active;
    if batch.header.stamp != to.stamp {
        stats.stale_commands += batch.linear.len().max(1) as u64;
        return false;
    }
    let frame = &batch.header.frame_id;
    let fits = usize::from(batch.agent_id) == to.agent
        && batch.linear.len() == active.len()
        && batch.worlds.len() == active.len()
        && batch
            .worlds
            .iter()
            .zip(active)
            .all(|(&w, &a)| w as usize == a);
    if !fits || !(frame.is_empty() || frame == world_frame) {
        stats.refused_commands += 1;
        return false;
    }
    for (&w, v) in active.iter().zip(&batch.linear) {
        controls[w] = match judge_velocity(Vec2::new(v.x, v.y), command_speed) {
            Command::Clamped(c) => {
                stats.clamped_commands += 1;
                c
            }
            Command::Taken(c) => c,
            Command::Refused | Command::Stale => {
                stats.refused_commands += 1;
                Control::ZERO
            }
        };
    }
    true
}

/// What a received command does to its agent.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Command {
    /// NaN or infinite, or in a frame it cannot be in: dropped.
    Refused,
    /// Answers another step than the one waited for (lock-step): ignored.
    Stale,
    /// Faster than the agent can be driven: a full control along each such axis.
    Clamped(Control),
    /// Driven as asked.
    Taken(Control),
}

/// Judges one command in `frame` (`None`: refused) with the agent's `heading`; `stamp`
/// is the observation being answered in lock-step (`None` in real time, where the latest
/// command drives the agent whatever its stamp).
fn judge_command(
    cmd: &TwistStamped,
    stamp: Option<Time>,
    frame: Option<CommandFrame>,
    heading: &Heading,
    command_speed: f64,
) -> Command {
    let linear = &cmd.twist.linear;
    let Some(frame) = frame else {
        return Command::Refused;
    };
    if !linear.x.is_finite() || !linear.y.is_finite() {
        return Command::Refused;
    }
    if stamp.is_some_and(|s| cmd.header.stamp != s) {
        return Command::Stale;
    }
    // In real time a held command keeps the world direction it had when it came.
    let v = match frame {
        CommandFrame::World => Vec2::new(linear.x, linear.y),
        CommandFrame::BaseLink => heading.command_to_world(&cmd.twist),
    };
    judge_velocity(v, command_speed)
}

/// Judges a velocity in the world frame: refused if not finite, clamped to a full
/// control along each axis faster than `command_speed`, else taken.
fn judge_velocity(v: Vec2, command_speed: f64) -> Command {
    if !v.x.is_finite() || !v.y.is_finite() {
        return Command::Refused;
    }
    let control = Control::from_velocity(v, command_speed);
    if v.x.abs() > command_speed || v.y.abs() > command_speed {
        Command::Clamped(control)
    } else {
        Command::Taken(control)
    }
}

#[allow(clippy::too_many_arguments)]
fn lockstep_commands(
    node: &RosNode,
    worlds: &Worlds,
    agents: &mut [AgentLink],
    waiter: &mut Waiter,
    meta: &StepMeta,
    rules: &CommandRules,
    patience: Duration,
    first: bool,
    stop: &AtomicBool,
    stats: &mut SimulatorStats,
    tape: &mut Tape,
    upkeep: &mut dyn FnMut(&SimulatorStats, &[AgentLink]),
) -> Result<(), NodeError> {
    for a in agents.iter_mut() {
        a.commands.await_answer();
    }
    publish_observations(node, worlds, agents, meta, &rules.frames.world, tape)?;
    let start = Instant::now();
    let mut last_publish = start;
    loop {
        take_commands(
            agents,
            Some(meta.stamp),
            worlds.active(),
            rules,
            stats,
            tape,
        );
        if agents.iter().all(|a| a.commands.answered()) || stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        upkeep(stats, agents);
        let waited = start.elapsed();
        if waited >= patience {
            let late: Vec<&str> = agents
                .iter()
                .filter(|a| !a.commands.answered())
                .map(|a| a.name.as_str())
                .collect();
            if first {
                return Err(NodeError::Timeout(format!(
                    "no command from {} within startup_timeout = {:.0} s (a policy answers once it has weights: from the trainer, or -p weights_file:=...)",
                    late.join(", "),
                    patience.as_secs_f64()
                )));
            }
            // A batch is an agent's command in each world.
            let per_agent = match agents.first().map(|a| &a.link) {
                Some(AgentTopics::Batch { .. }) => worlds.active().len(),
                _ => 1,
            };
            stats.missed_commands += (late.len() * per_agent) as u64;
            return Ok(());
        }
        // Our policies read observations best effort (no acknowledgement per step), and at
        // start a policy may still be waiting for its weights: ask the silent ones again.
        if last_publish.elapsed() > RESEND_AFTER {
            stats.resent_observations +=
                agents.iter().filter(|a| !a.commands.answered()).count() as u64;
            publish_observations(node, worlds, agents, meta, &rules.frames.world, tape)?;
            last_publish = Instant::now();
        }
        waiter.wait((patience - waited).min(RESEND_AFTER));
    }
}

/// Odometry, `/tf` and the markers of the state after a step, all stamped `stamp`.
#[allow(clippy::too_many_arguments)]
fn publish_visualization(
    node: &RosNode,
    env: &Env,
    frames: &Frames,
    agents: &mut [AgentLink],
    markers: &mut Writer<MarkerArray>,
    tf: &mut Writer<TFMessage>,
    animals: &mut Writer<PoseArray>,
    stamp: Time,
    tape: &mut Tape,
) -> Result<(), NodeError> {
    let header = || Header {
        stamp,
        frame_id: frames.world.clone(),
    };
    let world = env.game().world();
    let mut transforms = Vec::with_capacity(agents.len());
    for (i, a) in agents.iter_mut().enumerate() {
        let body = &world.bodies[i];
        let odom = frames.odometry(&a.namespace, stamp, body.pos, body.vel, &a.heading);
        transforms.push(frames.odom_to_base(&a.namespace, stamp, body.pos, &a.heading));
        tape.put(|t| t.odometry[i], &odom);
        node.write(&mut a.odom, odom)?;
    }
    let tree = TFMessage { transforms };
    tape.put(|t| t.tf, &tree);
    node.write(tf, tree)?;
    // The animals (simple: its landmark) as poses, what a stack's perception would give.
    let landmarks = PoseArray {
        header: header(),
        poses: world
            .landmarks()
            .iter()
            .map(|b| Pose {
                position: maddpg_msgs::geometry_msgs::Point::planar(b.pos.x, b.pos.y),
                ..Default::default()
            })
            .collect(),
    };
    node.write(animals, landmarks)?;
    let scene = env.game().scene();
    let array = MarkerArray {
        markers: scene
            .discs
            .iter()
            .enumerate()
            .map(|(id, d)| Marker {
                header: header(),
                ns: "world".into(),
                id: id as i32,
                r#type: Marker::SPHERE,
                action: Marker::ADD,
                pose: Pose {
                    position: maddpg_msgs::geometry_msgs::Point::planar(d.pos[0], d.pos[1]),
                    ..Default::default()
                },
                scale: Vector3 {
                    x: 2.0 * d.radius,
                    y: 2.0 * d.radius,
                    z: 2.0 * d.radius,
                },
                color: ColorRGBA {
                    r: d.color[0],
                    g: d.color[1],
                    b: d.color[2],
                    a: d.alpha,
                },
                ..Default::default()
            })
            .collect(),
    };
    tape.put(|t| t.markers, &array);
    node.write(markers, array)
}

#[cfg(test)]
mod tests {
    use super::*;

    const WORLD: Option<CommandFrame> = Some(CommandFrame::World);

    fn twist(x: f64, y: f64, stamp: Time) -> TwistStamped {
        let mut cmd = TwistStamped::default();
        cmd.header.stamp = stamp;
        cmd.twist.linear.x = x;
        cmd.twist.linear.y = y;
        cmd
    }

    #[test]
    fn lockstep_commands_count_only_the_answer_to_the_step() {
        let mut a = AgentCommands::new(1.0);
        let mut stats = SimulatorStats::default();
        let (now, step) = (Instant::now(), stamp_of(3));
        a.await_answer();
        a.receive(
            &twist(0.5, 0.0, stamp_of(2)),
            Some(step),
            WORLD,
            &Heading::new(0.1),
            now,
            &mut stats,
        );
        a.receive(
            &twist(f64::NAN, 0.0, step),
            Some(step),
            WORLD,
            &Heading::new(0.1),
            now,
            &mut stats,
        );
        assert!(!a.answered());
        assert_eq!(a.lockstep_control(), Control::ZERO);
        a.receive(
            &twist(2.0, 0.0, step),
            Some(step),
            WORLD,
            &Heading::new(0.1),
            now,
            &mut stats,
        );
        assert!(a.answered());
        assert_eq!(
            a.lockstep_control(),
            Control::from_velocity(Vec2::new(2.0, 0.0), 1.0)
        );
        assert_eq!(
            (
                stats.stale_commands,
                stats.refused_commands,
                stats.clamped_commands
            ),
            (1, 1, 1)
        );
        a.await_answer();
        assert_eq!(a.lockstep_control(), Control::ZERO, "a new step waits anew");
    }

    #[test]
    fn a_realtime_agent_is_told_about_once_when_first_heard_silent_and_back() {
        let mut a = AgentCommands::new(1.0);
        let mut stats = SimulatorStats::default();
        let timeout = Duration::from_millis(100);
        let t0 = Instant::now();
        assert_eq!(a.realtime_control(t0, timeout), (Control::ZERO, None));
        a.receive(
            &twist(0.5, 0.0, stamp_of(0)),
            None,
            WORLD,
            &Heading::new(0.1),
            t0,
            &mut stats,
        );
        let driven = Control::from_velocity(Vec2::new(0.5, 0.0), 1.0);
        let at = |ms| t0 + Duration::from_millis(ms);
        assert_eq!(
            a.realtime_control(at(10), timeout),
            (driven, Some(CommandNotice::First))
        );
        assert_eq!(a.realtime_control(at(50), timeout), (driven, None));
        assert_eq!(
            a.realtime_control(at(200), timeout),
            (Control::ZERO, Some(CommandNotice::Silent))
        );
        assert!(a.silent());
        assert_eq!(
            a.realtime_control(at(300), timeout),
            (Control::ZERO, None),
            "said once"
        );
        a.receive(
            &twist(0.5, 0.0, stamp_of(0)),
            None,
            WORLD,
            &Heading::new(0.1),
            at(310),
            &mut stats,
        );
        assert_eq!(
            a.realtime_control(at(320), timeout),
            (driven, Some(CommandNotice::Back))
        );
        a.forget();
        assert_eq!(a.realtime_control(at(330), timeout), (Control::ZERO, None));
    }

    fn training_status(stream: &str, taken: u64, state: &str) -> TrainingStatus {
        TrainingStatus {
            stream_ids: vec!["other".into(), stream.into()],
            stream_transitions: vec![7, taken],
            state: state.into(),
            ..Default::default()
        }
    }

    #[test]
    fn the_intake_counts_what_the_trainer_has_not_taken_yet() {
        let t0 = Instant::now();
        let mut intake = TrainerIntake::default();
        assert_eq!(
            intake.unconfirmed(100),
            0,
            "no trainer heard: nothing to wait for"
        );
        assert!(!intake.all_taken(100));
        intake.heard(
            &training_status("/s1", 60, "training"),
            [1; 16],
            &["/s1"],
            100,
            t0,
        );
        assert_eq!(intake.unconfirmed(100), 40);
        assert!(!intake.all_taken(100));
        intake.heard(
            &training_status("/s1", 100, "training"),
            [1; 16],
            &["/s1"],
            100,
            t0,
        );
        assert!(intake.all_taken(100));
        // A stream the trainer has not seen yet counts as none taken.
        let mut fresh = TrainerIntake::default();
        fresh.heard(
            &training_status("/s9", 5, "training"),
            [1; 16],
            &["/s2"],
            30,
            t0,
        );
        assert_eq!(fresh.unconfirmed(30), 30);
    }

    #[test]
    fn a_restarted_trainer_counts_from_zero_and_what_was_on_its_way_is_written_off() {
        let t0 = Instant::now();
        let mut intake = TrainerIntake::default();
        let status = |n, state| training_status("/s1", n, state);
        intake.heard(&status(900, "training"), [1; 16], &["/s1"], 1000, t0);
        // Another publisher while the trainer reports: a tool or a replay, not listened to.
        intake.heard(
            &status(0, "finished"),
            [9; 16],
            &["/s1"],
            1000,
            t0 + TRAINER_QUIET / 2,
        );
        assert!(!intake.over);
        assert_eq!(intake.unconfirmed(1000), 100);
        // The trainer quiet, then a new one: a restart.
        let later = t0 + TRAINER_QUIET * 2;
        intake.heard(&status(10, "training"), [2; 16], &["/s1"], 1200, later);
        assert_eq!(intake.unconfirmed(1200), 0);
        assert_eq!(intake.unconfirmed(1300), 100);
    }

    #[test]
    fn giving_up_on_a_stalled_count_is_not_the_trainer_coming_back() {
        let t0 = Instant::now();
        let stall = Duration::from_secs(10);
        let mut intake = TrainerIntake::default();
        intake.heard(
            &training_status("/s1", 0, "training"),
            [1; 16],
            &["/s1"],
            100,
            t0,
        );
        assert_eq!(
            intake.notice(100, t0 + TRAINER_QUIET),
            Some(IntakeNotice::Quiet(100))
        );
        assert!(intake.hold(100, 50, stall, t0 + TRAINER_QUIET));
        assert!(!intake.hold(100, 50, stall, t0 + stall));
        assert_eq!(intake.notice(100, t0 + stall), None, "still quiet");
        // Held again only after a further stall time, not at once.
        assert!(intake.hold(150, 50, stall, t0 + stall + stall / 2));
        assert!(!intake.hold(150, 50, stall, t0 + stall * 2));
    }

    #[test]
    fn the_game_is_held_only_far_ahead_and_never_for_good() {
        let t0 = Instant::now();
        let stall = Duration::from_secs(60);
        let heard = |intake: &mut TrainerIntake, taken, state, published, at| {
            intake.heard(
                &training_status("/s1", taken, state),
                [1; 16],
                &["/s1"],
                published,
                at,
            )
        };
        let mut intake = TrainerIntake::default();
        heard(&mut intake, 0, "training", 500, t0);
        assert!(!intake.hold(500, 0, stall, t0), "0: never hold");
        assert!(!intake.hold(499, 500, stall, t0));
        assert!(intake.hold(500, 500, stall, t0));
        // The count moves: still held while far ahead.
        let t1 = t0 + stall / 2;
        heard(&mut intake, 10, "training", 600, t1);
        assert!(intake.hold(600, 500, stall, t1));
        // The count stands still for the stall time: the game goes on...
        assert!(!intake.hold(600, 500, stall, t1 + stall));
        assert!(!intake.hold(700, 500, stall, t1 + stall));
        assert!(intake.hold(1100, 500, stall, t1 + stall));
        // ...but the end of the run still waits for every one of them.
        assert_eq!(intake.unconfirmed(600), 590);
        assert!(!intake.all_taken(600));
        // A trainer that has finished holds nothing.
        heard(&mut intake, 10, "finished", 5000, t1);
        assert!(intake.over);
        assert!(!intake.hold(5000, 500, stall, t1));
    }

    #[test]
    fn a_quiet_trainer_is_told_about_once_and_when_it_is_back() {
        let t0 = Instant::now();
        let mut intake = TrainerIntake::default();
        let status = |n| training_status("/s1", n, "training");
        assert_eq!(intake.notice(0, t0), None, "no trainer heard");
        intake.heard(&status(100), [1; 16], &["/s1"], 100, t0);
        assert_eq!(
            intake.notice(100, t0 + TRAINER_QUIET * 2),
            None,
            "all taken"
        );
        assert_eq!(intake.notice(150, t0 + TRAINER_QUIET / 2), None);
        let quiet = t0 + TRAINER_QUIET;
        assert_eq!(intake.notice(150, quiet), Some(IntakeNotice::Quiet(50)));
        assert_eq!(intake.notice(200, quiet + TRAINER_QUIET), None, "said once");
        let back = t0 + TRAINER_QUIET * 3;
        intake.heard(&status(120), [1; 16], &["/s1"], 200, back);
        assert_eq!(
            intake.notice(200, back),
            Some(IntakeNotice::Back(TRAINER_QUIET * 3))
        );
        assert_eq!(intake.notice(200, back), None);
    }

    #[test]
    fn health_warns_of_silent_agents_and_bad_commands_and_errs_without_a_trainer() {
        let stats = SimulatorStats {
            steps: 40,
            refused_commands: 2,
            ..SimulatorStats::default()
        };
        let counts = |silent, missed, bad| Counts {
            stats: &stats,
            published: 40,
            silent,
            rate: 100.0,
            missed,
            bad,
        };
        let intake = TrainerIntake::default();
        let quiet = simulator_health(NodeState::Running, &counts(&[], 0, 0), &intake, false);
        assert_eq!(quiet.level(), crate::diagnostics::Level::Ok);
        let s = quiet.status("/simulator", "stepping");
        let value = |k: &str| {
            s.values
                .iter()
                .find(|v| v.key == k)
                .map(|v| v.value.clone())
        };
        assert_eq!(value("refused commands").as_deref(), Some("2"));
        assert_eq!(value("steps per second").as_deref(), Some("100.0"));
        let h = simulator_health(NodeState::Running, &counts(&["uav"], 0, 2), &intake, false);
        assert_eq!(h.level(), crate::diagnostics::Level::Warn);
        let message = h.status("/simulator", "").message;
        assert!(
            message.contains("uav silent") && message.contains("2 commands refused"),
            "{message}"
        );
        let h = simulator_health(NodeState::Running, &counts(&[], 0, 0), &intake, true);
        assert_eq!(h.level(), crate::diagnostics::Level::Error);
        assert!(
            h.status("/simulator", "")
                .message
                .contains("no training status heard")
        );
    }

    #[test]
    fn a_frame_is_the_world_base_link_or_refused() {
        let s2 = Frames::new("/s2", "world", "odom", "base_link");
        let of = |f| CommandFrame::of(f, CommandFrame::World, &s2, "uav");
        assert_eq!(of(""), Some(CommandFrame::World));
        assert_eq!(of("world"), Some(CommandFrame::World));
        assert_eq!(of("s2/uav/odom"), Some(CommandFrame::World));
        assert_eq!(of("s2/uav/base_link"), Some(CommandFrame::BaseLink));
        assert_eq!(of("uav/base_link"), None, "another simulator's frame");
        assert_eq!(of("s2/ranger/odom"), None, "another agent's frame");
        assert_eq!(of("map"), None);
        let root = Frames::new("/", "world", "odom", "base_link");
        let base = CommandFrame::of("", CommandFrame::BaseLink, &root, "uav");
        assert_eq!(base, Some(CommandFrame::BaseLink));
        // A base_link command turns with the heading: (1, 0) on an agent heading along y.
        let mut heading = Heading::new(0.1);
        heading.follow(Vec2::new(0.0, 0.5));
        let Command::Taken(c) = judge_command(
            &cmd(5, 1.0, 0.0),
            None,
            Some(CommandFrame::BaseLink),
            &heading,
            2.0,
        ) else {
            panic!("an in-range command is taken");
        };
        assert!(c.0.x.abs() < 1e-12 && (c.0.y - 0.5).abs() < 1e-12, "{c:?}");
        assert_eq!(
            judge_command(&cmd(5, 1.0, 0.0), None, None, &heading, 2.0),
            Command::Refused
        );
    }

    fn cmd(sec: i32, x: f64, y: f64) -> TwistStamped {
        let mut c = TwistStamped::default();
        c.header.stamp = Time { sec, nanosec: 0 };
        c.twist.linear.x = x;
        c.twist.linear.y = y;
        c
    }

    #[test]
    fn a_command_batch_answers_its_step_in_each_world_or_is_refused() {
        let stamp = stamp_of(7);
        let speed = 1.0;
        let batch = |worlds: Vec<u32>, linear: Vec<Vector3>| CommandBatch {
            header: Header {
                stamp,
                frame_id: "world".into(),
            },
            agent_id: 1,
            worlds,
            linear,
        };
        let v = Vector3::planar;
        let to = Answering {
            agent: 1,
            stamp,
            active: &[0, 2, 3],
        };
        let mut controls = vec![Control(Vec2::new(9.0, 9.0)); 4];
        let mut stats = SimulatorStats::default();
        let good = batch(
            vec![0, 2, 3],
            vec![v(0.5, 0.0), v(f64::NAN, 0.0), v(3.0, -0.25)],
        );
        assert!(take_batch(
            &good,
            &to,
            "world",
            speed,
            &mut controls,
            &mut stats
        ));
        assert_eq!(
            controls[0],
            Control::from_velocity(Vec2::new(0.5, 0.0), speed)
        );
        assert_eq!(controls[1], Control(Vec2::new(9.0, 9.0)), "world 1 is idle");
        assert_eq!(controls[2], Control::ZERO, "a NaN is zero for its world");
        assert_eq!(
            controls[3],
            Control::from_velocity(Vec2::new(3.0, -0.25), speed)
        );
        assert_eq!((stats.refused_commands, stats.clamped_commands), (1, 1));
        // Another step's answer, other worlds, or another frame: not an answer.
        let mut stats = SimulatorStats::default();
        let late = CommandBatch {
            header: Header {
                stamp: stamp_of(6),
                frame_id: String::new(),
            },
            ..good.clone()
        };
        assert!(!take_batch(
            &late,
            &to,
            "world",
            speed,
            &mut controls,
            &mut stats
        ));
        assert_eq!(stats.stale_commands, 3);
        let other_worlds = batch(vec![0, 1, 3], good.linear.clone());
        let short = batch(vec![0, 2], vec![v(0.0, 0.0); 2]);
        let mut in_base_link = good.clone();
        in_base_link.header.frame_id = "uav/base_link".into();
        let mut another_agents = good.clone();
        another_agents.agent_id = 2;
        for refused in [other_worlds, short, in_base_link, another_agents] {
            assert!(!take_batch(
                &refused,
                &to,
                "world",
                speed,
                &mut controls,
                &mut stats
            ));
        }
        assert_eq!(stats.refused_commands, 4);
        let mut unnamed = good;
        unnamed.header.frame_id.clear();
        assert!(take_batch(
            &unnamed,
            &to,
            "world",
            speed,
            &mut controls,
            &mut stats
        ));
    }

    #[test]
    fn bad_late_and_too_fast_commands_are_judged_so() {
        let now = Some(Time { sec: 5, nanosec: 0 });
        let speed = 2.0;
        assert_eq!(
            judge_command(
                &cmd(5, f64::NAN, 0.0),
                now,
                WORLD,
                &Heading::new(0.1),
                speed
            ),
            Command::Refused
        );
        assert_eq!(
            judge_command(
                &cmd(5, 0.0, f64::INFINITY),
                None,
                WORLD,
                &Heading::new(0.1),
                speed
            ),
            Command::Refused
        );
        // Late, repeated or from the future: only the awaited step's stamp counts.
        for sec in [4, 6, 0, i32::MAX] {
            assert_eq!(
                judge_command(&cmd(sec, 1.0, 0.0), now, WORLD, &Heading::new(0.1), speed),
                Command::Stale
            );
        }
        let Command::Taken(c) =
            judge_command(&cmd(5, 1.0, -2.0), now, WORLD, &Heading::new(0.1), speed)
        else {
            panic!("an in-range command is taken");
        };
        assert_eq!((c.0.x, c.0.y), (0.5, -1.0));
        let Command::Clamped(c) =
            judge_command(&cmd(9, 1e9, -0.5), None, WORLD, &Heading::new(0.1), speed)
        else {
            panic!("a too-fast command is clamped");
        };
        assert_eq!((c.0.x, c.0.y), (1.0, -0.25));
    }
}
