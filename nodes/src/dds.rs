//! Opening DDS for a node: the participant from the node's environment, the ros2-client
//! node with every parameter declared (so rclpy can list, get and set them), topics by
//! their ROS names with our remaps applied, and waiting on several subscriptions at once.

use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use maddpg_msgs::RosMessage;
use ros2_client::builtin_interfaces::Time;
use ros2_client::log::LogLevel;
use ros2_client::{
    Context, MessageInfo, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, ReadResult,
    qos::{Durability, History, WhenFull},
};

use crate::intra::{Inbox, Outbox};
use crate::param_services::{ParamEvents, ParamServices};
use crate::ros_args::LogOutput;
use crate::{NodeStartup, ParamTable, ParameterValue, StartupError};

/// Why a node stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The command line, environment or parameters were wrong.
    #[error(transparent)]
    Startup(#[from] StartupError),
    /// DDS could not be opened or a topic not created.
    #[error("DDS: {0}")]
    Dds(String),
    /// A parameter's value cannot be used (checked again where the node uses it).
    #[error("parameter '{name}': {message}")]
    Param {
        /// The parameter.
        name: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// Something the node needs did not appear in time.
    #[error("{0}")]
    Timeout(String),
    /// The training parameters cannot make a run (a value, or values together).
    #[error(transparent)]
    Training(#[from] maddpg_learn::settings::ParamError),
    /// The run folder could not be written, or its checkpoint does not fit.
    #[error(transparent)]
    RunFolder(#[from] maddpg_learn::run::RunError),
    /// The learner refused what it was given.
    #[error(transparent)]
    Learner(#[from] maddpg_learn::LearnError),
    /// The parameter table does not make the node's typed parameters.
    #[error(transparent)]
    Params(#[from] crate::ParamsError),
    /// The node's work failed otherwise (a thread, the poller...).
    #[error("{0}")]
    Run(String),
    /// Security was enforced and the enclave's files are missing or bad.
    #[error(transparent)]
    Security(#[from] crate::security::SecurityEnvError),
}

impl NodeError {
    /// Whether this is a failure while running (DDS, the disk, a node that never came),
    /// rather than input that cannot be used: what decides a command's exit status.
    pub fn is_runtime_failure(&self) -> bool {
        match self {
            NodeError::Dds(_) | NodeError::Timeout(_) | NodeError::Run(_) => true,
            NodeError::RunFolder(e) => e.is_write_failure(),
            NodeError::Startup(_)
            | NodeError::Param { .. }
            | NodeError::Training(_)
            | NodeError::Learner(_)
            | NodeError::Params(_)
            | NodeError::Security(_) => false,
        }
    }
}

impl NodeError {
    /// A DDS error with what was being done.
    pub fn dds(doing: &str, e: impl std::fmt::Display) -> Self {
        NodeError::Dds(format!("{doing}: {e}"))
    }
}

/// QoS of the graph's topics (see the table in the README).
pub mod qos {
    use super::*;

    /// Reliable, volatile, keep the last `depth`: observations, commands, odometry, episodes.
    pub fn reliable(depth: usize) -> QosProfile {
        QosProfile::publisher_default()
            .reliability_reliable(WhenFull::DEFAULT)
            .history(History::KeepLast { depth })
    }

    /// Transition batches a reader holds for a trainer busy with an update round or a
    /// report (4096 batches: at least 4096 steps, 100 000 at 25 per batch).
    pub const TRANSITION_DEPTH: usize = 1 << 12;

    /// Reliable, keep the last [`TRANSITION_DEPTH`], and a publisher that waits rather than
    /// drop: transitions, which the trainer must all see. Not `KeepAll`: without resource
    /// limits (which ros2-client cannot set) RustDDS keeps only 64 samples of a `KeepAll`
    /// topic and silently drops older ones a busy reader has not taken yet.
    pub fn keep_all() -> QosProfile {
        QosProfile::publisher_default()
            .reliability_reliable(WhenFull::Wait(Duration::from_secs(5)))
            .history(History::KeepLast {
                depth: TRANSITION_DEPTH,
            })
    }

    /// Reliable, transient local, depth 1: a late joiner gets the latest (weights).
    pub fn latched() -> QosProfile {
        reliable(1).durability(Durability::TransientLocal)
    }

    /// Best effort, keep the last `depth`: `/clock`, and our own readers of observations
    /// and commands. A reliable writer serves a best-effort reader without acknowledgements
    /// (RustDDS piggybacks a heartbeat on every reliable DATA, so a reliable reader answers
    /// each message with an ACKNACK); the lock-step simulator re-sends an unanswered
    /// observation instead. Writers stay reliable so that other stacks' reliable readers
    /// (rclpy's default) still match.
    pub fn best_effort(depth: usize) -> QosProfile {
        QosProfile::subscription_default().history(History::KeepLast { depth })
    }
}

/// A node on DDS: ros2-client's node, its participant, its live parameters and a thread
/// spinning ros2-client's services (parameters, discovery).
pub struct RosNode {
    /// Behind a lock so that a [`Writer`] can be made again while the node is shared.
    node: Arc<Mutex<Node>>,
    startup: NodeStartup,
    params: Arc<Mutex<ParamTable>>,
    params_changed: Arc<AtomicU64>,
    clock: NodeClock,
    events: Arc<ParamEvents>,
    rosout: Option<Publisher<ros2_client::Log>>,
    /// What `--log-level` and `--enable-/--disable-*-logs` asked for.
    log: LogOutput,
    /// Tells the parameter services' thread to end with the node.
    stop: Arc<AtomicBool>,
    _services: std::thread::JoinHandle<()>,
    _spinner: std::thread::JoinHandle<()>,
    _context: Context,
}

pub(crate) fn to_ros(v: &ParameterValue) -> ros2_client::ParameterValue {
    use ros2_client::ParameterValue as R;
    match v.clone() {
        ParameterValue::NotSet => R::NotSet,
        ParameterValue::Bool(b) => R::Boolean(b),
        ParameterValue::Integer(i) => R::Integer(i),
        ParameterValue::Double(d) => R::Double(d),
        ParameterValue::String(s) => R::String(s),
        ParameterValue::ByteArray(b) => R::ByteArray(b),
        ParameterValue::BoolArray(b) => R::BooleanArray(b),
        ParameterValue::IntegerArray(i) => R::IntegerArray(i),
        ParameterValue::DoubleArray(d) => R::DoubleArray(d),
        ParameterValue::StringArray(s) => R::StringArray(s),
    }
}

pub(crate) fn from_ros(v: &ros2_client::ParameterValue) -> ParameterValue {
    use ros2_client::ParameterValue as R;
    match v.clone() {
        R::NotSet => ParameterValue::NotSet,
        R::Boolean(b) => ParameterValue::Bool(b),
        R::Integer(i) => ParameterValue::Integer(i),
        R::Double(d) => ParameterValue::Double(d),
        R::String(s) => ParameterValue::String(s),
        R::ByteArray(b) => ParameterValue::ByteArray(b),
        R::BooleanArray(b) => ParameterValue::BoolArray(b),
        R::IntegerArray(i) => ParameterValue::IntegerArray(i),
        R::DoubleArray(d) => ParameterValue::DoubleArray(d),
        R::StringArray(s) => ParameterValue::StringArray(s),
    }
}

/// The clock a node runs on (`use_sim_time` picks the simulated one), shared with its
/// parameter services' thread.
#[derive(Clone)]
pub struct NodeClock {
    params: Arc<Mutex<ParamTable>>,
    node: Arc<Mutex<Node>>,
    /// The simulator's own simulated time, ns, once it has stepped (`i64::MIN` before):
    /// it is the clock, so it does not wait for its `/clock` to come back over DDS.
    own: Arc<AtomicI64>,
}

impl NodeClock {
    /// Whether the node runs on the simulated clock (`use_sim_time`).
    pub fn uses_sim_time(&self) -> bool {
        lock(&self.params).get_bool(crate::params::USE_SIM_TIME) == Some(true)
    }

    /// Now: with `use_sim_time`, the node's own simulated time or else the latest `/clock`
    /// (zero before the first tick, as in rclpy); without, the system clock.
    pub fn now(&self) -> maddpg_msgs::builtin_interfaces::Time {
        let nanos = if !self.uses_sim_time() {
            Time::now().to_nanos()
        } else {
            match self.own.load(Ordering::Acquire) {
                i64::MIN => self
                    .node
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .time_now()
                    .to_nanos(),
                own => own,
            }
        };
        maddpg_msgs::builtin_interfaces::Time::from_nanos(nanos)
    }
}

pub(crate) fn lock(t: &Mutex<ParamTable>) -> MutexGuard<'_, ParamTable> {
    // A panic elsewhere cannot leave a table half-set: every set replaces one value.
    t.lock().unwrap_or_else(|p| p.into_inner())
}

impl Drop for RosNode {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
    }
}

/// ros2-client's and RustDDS's own log lines on stderr, at the level `MADDPG_DDS_LOG`
/// names (`error`, `warn`, `info`, `debug`, `trace`); off when it is unset. For diagnosing
/// DDS (discovery, services) beside another stack.
struct DdsLog(log::LevelFilter);

impl log::Log for DdsLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= self.0
    }
    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) {
            log_line(&format!("[dds {} {}] {}", r.level(), r.target(), r.args()));
        }
    }
    fn flush(&self) {}
}

fn start_dds_log() {
    let Some(level) = std::env::var("MADDPG_DDS_LOG")
        .ok()
        .and_then(|v| v.parse::<log::LevelFilter>().ok())
    else {
        return;
    };
    if log::set_boxed_logger(Box::new(DdsLog(level))).is_ok() {
        log::set_max_level(level);
    }
}

/// A /rosout writer with rcl's QoS (reliable, transient local, the last 1000 lines for
/// 10 s), so a tool that joins late still reads the start-up lines and warnings. None if
/// it cannot be made: the node then logs to stderr only.
fn rosout_publisher(node: &mut Node) -> Option<Publisher<ros2_client::Log>> {
    let qos = QosProfile::publisher_default()
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1000 })
        .lifespan(Some(Duration::from_secs(10)));
    let name = Name::new("/", "rosout").ok()?;
    let topic = node
        .create_topic(&name, MessageTypeName::new("rcl_interfaces", "Log"), &qos)
        .ok()?;
    node.create_publisher(&topic, Some(qos)).ok()
}

/// How long a new participant must go without discovering another before the node
/// creates its endpoints, and the most it waits for that.
///
/// Fast DDS (rclpy's) sometimes never matches endpoints announced while it is still
/// taking in a new participant's discovery burst (RustDDS answers each participant it
/// discovers with its announcement again: see `docs/upstream-discovery.md`). Measured by
/// `scripts/tools-first`: 3 of 9 launches whole with the endpoints made at once, 12 of 12
/// after a 2 s wait; settling on a quiet second is that wait, shorter where nothing new
/// appears.
pub const DISCOVERY_QUIET: Duration = Duration::from_secs(1);
/// See [`DISCOVERY_QUIET`]: a participant amid a steady stream of new ones goes on after this.
pub const DISCOVERY_SETTLE_MAX: Duration = Duration::from_secs(5);

/// When a new participant's discovery has settled: [`DISCOVERY_QUIET`] after the later of
/// its start and the last participant it discovered, and at most [`DISCOVERY_SETTLE_MAX`]
/// after its start.
#[derive(Debug, Clone, Copy)]
pub struct DiscoverySettling {
    started: std::time::Instant,
    last_discovery: std::time::Instant,
    /// Participants discovered so far.
    pub discovered: usize,
}

impl DiscoverySettling {
    /// Settling that began at `now`.
    pub fn new(now: std::time::Instant) -> Self {
        Self {
            started: now,
            last_discovery: now,
            discovered: 0,
        }
    }

    /// A participant was discovered at `now`.
    pub fn discovered_at(&mut self, now: std::time::Instant) {
        self.discovered += 1;
        self.last_discovery = self.last_discovery.max(now);
    }

    /// How long from `now` until settled (zero: settled).
    pub fn remaining(&self, now: std::time::Instant) -> Duration {
        let end = (self.last_discovery + DISCOVERY_QUIET).min(self.started + DISCOVERY_SETTLE_MAX);
        end.saturating_duration_since(now)
    }
}

/// Waits until `participant` has gone [`DISCOVERY_QUIET`] without discovering another
/// (see there for why). The events it takes from the participant's status channel are
/// only discoveries of remote participants and endpoints: this runs before any of our
/// endpoints exist, so no match event (what ros2-client's spinner reads) is lost.
fn settle_discovery(participant: &rustdds::DomainParticipant) {
    use rustdds::{DomainParticipantStatusEvent, StatusEvented};
    let listener = participant.status_listener();
    let mut settling = DiscoverySettling::new(std::time::Instant::now());
    loop {
        while let Some(event) = listener.try_recv_status() {
            if let DomainParticipantStatusEvent::ParticipantDiscovered { .. } = event {
                settling.discovered_at(std::time::Instant::now());
            }
        }
        let left = settling.remaining(std::time::Instant::now());
        if left.is_zero() {
            break;
        }
        std::thread::sleep(left.min(Duration::from_millis(20)));
    }
    log::info!(
        "discovery settled: {} participants discovered",
        settling.discovered
    );
}

impl RosNode {
    /// Opens the participant (domain and discovery range from the environment), lets its
    /// discovery settle ([`DISCOVERY_QUIET`]), creates the node under its final name and
    /// namespace, declares its parameters and starts the parameter services.
    pub fn open(startup: NodeStartup) -> Result<Self, NodeError> {
        start_dds_log();
        let dds = startup.dds_settings();
        if startup.env.static_peers_unsupported {
            eprintln!(
                "[{}] ROS_STATIC_PEERS is set, but RustDDS 0.15.1 cannot announce to unicast peers: discovery stays multicast (and same-host loopback) only; see docs/upstream-discovery.md",
                startup.identity.fully_qualified_name()
            );
        }
        if startup.env.localhost_only_deprecated {
            eprintln!(
                "[{}] ROS_LOCALHOST_ONLY is deprecated; use ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST",
                startup.identity.fully_qualified_name()
            );
        }
        let mut builder = rustdds::DomainParticipantBuilder::new(dds.domain_id)
            .same_host_loopback(dds.same_host_loopback);
        if let Some(nets) = dds.only_networks.clone() {
            builder = builder.with_only_networks(nets);
        }
        let security =
            crate::security::SecurityEnv::from_env().resolve(startup.args.enclave.as_deref())?;
        match security {
            crate::security::Security::Off => {}
            crate::security::Security::Unsecured { reason } => eprintln!(
                "[{}] SECURITY WARNING: {reason}",
                startup.identity.fully_qualified_name()
            ),
            crate::security::Security::On { enclave, dir } => {
                log::info!("DDS Security on, enclave {enclave} ({})", dir.display());
                // Unencrypted keys, as SROS2 writes them: no password.
                builder = builder.builtin_security(
                    rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                        dir,
                        String::new(),
                    ),
                );
            }
        }
        let participant = builder
            .build()
            .map_err(|e| NodeError::dds("opening the DDS participant", e))?;
        crate::intra::add_participant(rustdds::RTPSEntity::guid(&participant));
        settle_discovery(&participant);
        let context = Context::from_domain_participant(participant)
            .map_err(|e| NodeError::dds("creating the ROS 2 context", e))?;
        let params = Arc::new(Mutex::new(startup.params.clone()));
        // Our own /rosout writer (below) instead of ros2-client's, which keeps only the last
        // line for late joiners where rcl keeps 1000; our own parameter services
        // (`param_services`), which describe each parameter where ros2-client's cannot.
        // ros2-client's clock always follows /clock (its spinner reads it); whether the
        // node runs on it is our `use_sim_time`, read in `RosNode::now`.
        let options = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false)
            .declare_parameter(
                crate::params::USE_SIM_TIME,
                ros2_client::ParameterValue::Boolean(true),
            );
        let params_changed = Arc::new(AtomicU64::new(0));
        let identity = &startup.identity;
        let name = NodeName::new(&identity.namespace, &identity.name)
            .map_err(|e| NodeError::dds("naming the node", format!("{e:?}")))?;
        let mut node = context
            .new_node(name, options)
            .map_err(|e| NodeError::dds("creating the node", e))?;
        let log = startup
            .args
            .log_output(&logger_name(&identity.fully_qualified_name()));
        let rosout = if log.rosout {
            rosout_publisher(&mut node)
        } else {
            None
        };
        let stop = Arc::new(AtomicBool::new(false));
        let fqn = identity.fully_qualified_name();
        let spinner = node
            .spinner()
            .map_err(|e| NodeError::dds("starting the node's services", e))?;
        let node = Arc::new(Mutex::new(node));
        let clock = NodeClock {
            params: Arc::clone(&params),
            node: Arc::clone(&node),
            own: Arc::new(AtomicI64::new(i64::MIN)),
        };
        let mut guard = node.lock().unwrap_or_else(|p| p.into_inner());
        let events = Arc::new(ParamEvents::create(
            &mut guard,
            &fqn,
            Arc::clone(&params_changed),
            clock.clone(),
        )?);
        let services = ParamServices::create(
            &mut guard,
            context.domain_participant().clone(),
            &fqn,
            Arc::clone(&params),
            Arc::clone(&events),
        )?
        .spawn(Arc::clone(&stop))?;
        drop(guard);
        // The spinner makes its two readers (ros_discovery_info, /clock) when first polled.
        // Polled here, on the thread that makes every other endpoint of this node, they are
        // made one after another: made on the spinner's thread while the node makes its own,
        // RustDDS 0.15.1 with security can deadlock (a reader's creation holds the security
        // plugins' lock while it waits for the participant's, a topic's the other way
        // round: docs/upstream-security.md). The first poll returns at the spinner's first
        // wait, so it costs nothing else.
        let mut spin = Box::pin(spinner.spin());
        let waker = futures::task::noop_waker();
        let finished = match spin
            .as_mut()
            .poll(&mut std::task::Context::from_waker(&waker))
        {
            std::task::Poll::Ready(Err(e)) => {
                return Err(NodeError::dds("starting the node's services", e));
            }
            std::task::Poll::Ready(Ok(())) => true,
            std::task::Poll::Pending => false,
        };
        let spinner = std::thread::Builder::new()
            .name("ros2-spinner".into())
            .spawn(move || {
                if finished {
                    return;
                }
                if let Err(e) = futures::executor::block_on(spin) {
                    log_line(&format!("[{fqn}] parameter services stopped: {e}"));
                }
            })
            .map_err(|e| NodeError::Run(format!("starting the spinner thread: {e}")))?;
        Ok(Self {
            node,
            startup,
            params,
            params_changed,
            clock,
            events,
            rosout,
            log,
            stop,
            _services: services,
            _spinner: spinner,
            _context: context,
        })
    }

    /// What the node was started with.
    pub fn startup(&self) -> &NodeStartup {
        &self.startup
    }

    /// The node's fully qualified name.
    pub fn fqn(&self) -> String {
        self.startup.identity.fully_qualified_name()
    }

    /// The parameters now (rclpy may have set some since start-up).
    pub fn params(&self) -> ParamTable {
        lock(&self.params).clone()
    }

    /// How many parameter sets have taken effect since start-up: cheap to poll per
    /// message, so a node re-reads [`RosNode::params`] only when this moves.
    pub fn params_generation(&self) -> u64 {
        self.params_changed.load(Ordering::Acquire)
    }

    /// Whether the node runs on the simulated clock (`use_sim_time`).
    pub fn uses_sim_time(&self) -> bool {
        self.clock.uses_sim_time()
    }

    /// Now on the clock the node runs on ([`NodeClock::now`]).
    pub fn now(&self) -> maddpg_msgs::builtin_interfaces::Time {
        self.clock.now()
    }

    /// The simulator's simulated time now (it is the clock: see [`NodeClock`]).
    pub fn set_own_sim_time(&self, now: maddpg_msgs::builtin_interfaces::Time) {
        self.clock.own.store(now.as_nanos(), Ordering::Release);
    }

    /// Sets parameter `name` from inside the node (a service did what the parameter says),
    /// as a set from rclpy would: the node re-reads it, and `/parameter_events` tells it.
    pub fn set_param(&self, name: &str, value: ParameterValue) -> Result<(), String> {
        lock(&self.params).set(name, value.clone())?;
        self.events.set_by_node(name, &value);
        Ok(())
    }

    /// The node's DDS participant (what it has discovered).
    pub fn participant(&self) -> rustdds::DomainParticipant {
        self._context.domain_participant().clone()
    }

    /// The ros2-client node.
    pub fn node(&self) -> MutexGuard<'_, Node> {
        // Every use makes or counts endpoints whole; a panic elsewhere leaves it usable.
        self.node.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The absolute name `name` resolves to on this node, remaps applied.
    pub fn resolve(&self, name: &str) -> String {
        self.startup
            .args
            .resolve_topic_name(name, &self.startup.identity)
    }

    fn topic<M: RosMessage>(
        &self,
        name: &str,
        qos: &QosProfile,
    ) -> Result<rustdds::Topic, NodeError> {
        let full = self.resolve(name);
        let (ns, base) = full.rsplit_once('/').unwrap_or(("", full.as_str()));
        let ns = if ns.is_empty() { "/" } else { ns };
        let ros_name = Name::new(ns, base)
            .map_err(|e| NodeError::dds(&format!("topic name {full}"), format!("{e:?}")))?;
        self.node()
            .create_topic(&ros_name, MessageTypeName::new(M::PACKAGE, M::NAME), qos)
            .map_err(|e| NodeError::dds(&format!("creating topic {full}"), e))
    }

    /// A publisher of `M` on `name` (relative names are in the node's namespace).
    pub fn publisher<M: RosMessage>(
        &self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Publisher<M>, NodeError> {
        let topic = self.topic::<M>(name, &qos)?;
        self.node()
            .create_publisher(&topic, Some(qos))
            .map_err(|e| NodeError::dds(&format!("publishing on {}", self.resolve(name)), e))
    }

    /// A subscription to `M` on `name`.
    pub fn subscription<M: RosMessage>(
        &self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>, NodeError> {
        let topic = self.topic::<M>(name, &qos)?;
        // Before the DDS reader: a writer of this process that hands over a sample in
        // between would otherwise reach neither (its DDS copy is dropped).
        let inbox = match (qos.durability, qos.history) {
            (Durability::Volatile, History::KeepLast { depth }) => {
                Inbox::subscribe(&self.resolve(name), depth.max(1))
            }
            _ => None,
        };
        let dds = self
            .node()
            .create_subscription(&topic, Some(qos))
            .map_err(|e| NodeError::dds(&format!("subscribing to {}", self.resolve(name)), e))?;
        Ok(Subscription { dds, inbox })
    }

    /// A [`Writer`] of `M` on `name`: a publisher that is made again when a subscriber
    /// stops acknowledging it.
    pub fn writer<M: RosMessage>(
        &self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Writer<M>, NodeError> {
        let publisher = self.publisher(name, qos.clone())?;
        let local = match (qos.durability, qos.history) {
            (Durability::Volatile, History::KeepLast { .. }) => {
                Outbox::open(&self.resolve(name), publisher.gid())
            }
            _ => None,
        };
        Ok(Writer {
            local,
            publisher,
            name: name.to_string(),
            qos,
            remade: 0,
        })
    }

    /// Publishes `message` on `w`. A write that finds the reliable send window full (a
    /// matched subscriber has not acknowledged the last 8192 samples: a hung tool, or one
    /// whose DDS never matched us, docs/upstream-discovery.md) makes the publisher again,
    /// with a new identity the subscribers match afresh, and sends `message` on it; a
    /// second full window drops `message`. Other DDS errors are errors.
    pub fn write<M: RosMessage>(&self, w: &mut Writer<M>, message: M) -> Result<(), NodeError> {
        let topic = |w: &Writer<M>| self.resolve(&w.name);
        if let Some(local) = w.local.as_mut() {
            let handed = local.deliver(&message);
            let matched = w.publisher.get_subscription_count(&self.node());
            if !local.also_over_dds(handed, matched, || self.participant().discovered_readers()) {
                return Ok(());
            }
        }
        match w.publisher.publish(message) {
            Ok(()) => Ok(()),
            Err(ros2_client::WriteError::WouldBlock { data }) => {
                let what = format!(
                    "publishing on {} was held back by a subscriber that does not acknowledge (a hung tool, or one that never matched this publisher): made the publisher again",
                    topic(w)
                );
                self.warn_refusal(&mut w.remade, &what);
                w.publisher = self.publisher(&w.name, w.qos.clone())?;
                if let Some(local) = w.local.as_mut() {
                    local.set_gid(w.publisher.gid());
                }
                match w.publisher.publish(data) {
                    Ok(()) | Err(ros2_client::WriteError::WouldBlock { .. }) => Ok(()),
                    Err(e) => Err(NodeError::dds(
                        &format!("publishing on {}", topic(w)),
                        format!("{e:?}"),
                    )),
                }
            }
            Err(e) => Err(NodeError::dds(
                &format!("publishing on {}", topic(w)),
                format!("{e:?}"),
            )),
        }
    }

    /// Logs `text` at info level: to stderr under the node's name, and on `/rosout`.
    pub fn log(&self, text: &str) {
        self.log_at(LogLevel::Info, text);
    }

    /// Logs `text` at warning level, as [`RosNode::log`].
    pub fn warn(&self, text: &str) {
        self.log_at(LogLevel::Warn, text);
    }

    /// Counts one more refused message of a kind (`count`) and warns about it at the
    /// kind's 1st, 2nd, 4th, 8th, ... one, so that a flood stays a few lines.
    pub fn warn_refusal(&self, count: &mut u64, what: &str) {
        *count += 1;
        if count.is_power_of_two() {
            self.warn(&format!("{what} ({count} such so far)"));
        }
    }

    fn log_at(&self, level: LogLevel, text: &str) {
        if (level as u8) < self.log.min.severity() {
            return;
        }
        if self.log.console {
            log_line(&format!("[{}] {text}", self.fqn()));
        }
        let logger = logger_name(&self.fqn());
        if let Some(w) = &self.rosout {
            // A log line that cannot be sent must not stop the node.
            let _ = w.publish(ros2_client::Log {
                stamp: Time::from_nanos(self.now().as_nanos()),
                level: level as u8,
                name: logger,
                msg: text.to_string(),
                file: file!().to_string(),
                function: "maddpg".to_string(),
                line: line!(),
            });
        }
    }
}

/// A publisher that [`RosNode::write`] makes again when a subscriber stops acknowledging
/// it: RustDDS holds a reliable writer's samples for every matched reader until it
/// acknowledges them, and refuses new ones once 8192 wait, so one hung reader would
/// otherwise stop the topic for every reader. For topics where a slow reader may miss
/// samples (observations, commands, odometry, markers); not for transitions, which the
/// trainer must all get.
pub struct Writer<M: RosMessage> {
    publisher: Publisher<M>,
    /// The same-process subscriptions it hands samples to (a composed launch).
    local: Option<Outbox<M>>,
    name: String,
    qos: QosProfile,
    /// How many times it was made again.
    pub remade: u64,
}

impl<M: RosMessage> Writer<M> {
    /// Subscribers matched now, as [`Publisher::get_subscription_count`].
    pub fn get_subscription_count(&self, node: &RosNode) -> usize {
        self.publisher.get_subscription_count(&node.node())
    }
}

/// A subscription: ros2-client's DDS reader and, in a composed process
/// ([`crate::intra`]), the inbox that same-process writers hand their samples to.
pub struct Subscription<M: RosMessage> {
    dds: ros2_client::Subscription<M>,
    inbox: Option<Arc<Inbox<M>>>,
}

impl<M: RosMessage> Subscription<M> {
    /// The next sample waiting, from this process or over DDS, with where it came from.
    pub fn take(&self) -> ReadResult<Option<(M, MessageInfo)>> {
        let Some(inbox) = &self.inbox else {
            return self.dds.take();
        };
        if let Some(sample) = inbox.pop() {
            return Ok(Some(sample));
        }
        loop {
            match self.dds.take()? {
                // Handed over in process already; its DDS copy went to a reader elsewhere.
                Some((_, info)) if crate::intra::is_local_writer(&info.publisher_gid()) => {}
                other => return Ok(other),
            }
        }
    }

    /// Publishers matched now, as [`ros2_client::Subscription::get_publisher_count`].
    pub fn get_publisher_count(&self, node: &Node) -> usize {
        self.dds.get_publisher_count(node)
    }
}

/// The logger name of the node `fqn`, as rclpy names it: its full name with dots
/// (`/poacher/policy` logs as `poacher.policy`), which is what ROS 2 tools filter
/// `/rosout` and `--log-level logger:=LEVEL` by.
fn logger_name(fqn: &str) -> String {
    fqn.trim_start_matches('/').replace('/', ".")
}

/// Writes `line` and a newline to stderr in one write, so that the lines of the
/// processes of a launch sharing one terminal do not interleave.
pub fn log_line(line: &str) {
    use std::io::Write;
    let mut bytes = Vec::with_capacity(line.len() + 1);
    bytes.extend_from_slice(line.as_bytes());
    bytes.push(b'\n');
    let _ = std::io::stderr().write_all(&bytes);
}

/// Sleeps until one of the registered subscriptions may have data, or a time-out.
pub struct Waiter {
    poll: mio::Poll,
    events: mio::Events,
    /// Woken by same-process writers ([`crate::intra`]); mio allows one per poll.
    waker: Arc<mio::Waker>,
}

impl Waiter {
    /// A waiter with nothing registered.
    pub fn new() -> Result<Self, NodeError> {
        let poll = mio::Poll::new().map_err(|e| NodeError::Run(format!("mio poll: {e}")))?;
        let waker = mio::Waker::new(poll.registry(), mio::Token(usize::MAX))
            .map_err(|e| NodeError::Run(format!("mio waker: {e}")))?;
        Ok(Self {
            poll,
            events: mio::Events::with_capacity(64),
            waker: Arc::new(waker),
        })
    }

    /// Wakes the waiter when `sub` has data.
    pub fn register<M: RosMessage>(
        &self,
        sub: &mut Subscription<M>,
        token: usize,
    ) -> Result<(), NodeError> {
        if let Some(inbox) = &sub.inbox {
            inbox.wake_with(Arc::clone(&self.waker));
        }
        self.poll
            .registry()
            .register(&mut sub.dds, mio::Token(token), mio::Interest::READABLE)
            .map_err(|e| NodeError::Run(format!("registering a subscription: {e}")))
    }

    /// Waits at most `timeout`.
    pub fn wait(&mut self, timeout: Duration) {
        // An interrupted poll is a spurious wake-up; the caller looks at its readers again.
        let _ = self.poll.poll(&mut self.events, Some(timeout));
    }
}

/// How long a node keeps its participant after its last sample. RustDDS heartbeats each
/// writer at least once a second, so a reader that lost one of the last samples (an
/// rclpy tool, say) asks for it again and gets it before the writer is gone: the node
/// cannot wait for acknowledgements, which ros2-client does not expose.
pub const FINAL_LINGER: Duration = Duration::from_millis(1200);

/// Publishes `message`, turning a DDS error into a [`NodeError`] naming the topic.
pub fn publish<M: RosMessage>(
    publisher: &Publisher<M>,
    message: M,
    topic: &str,
) -> Result<(), NodeError> {
    publisher
        .publish(message)
        .map_err(|e| NodeError::dds(&format!("publishing on {topic}"), format!("{e:?}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    #[test]
    fn settling_alone_takes_one_quiet_period() {
        let t0 = Instant::now();
        let s = DiscoverySettling::new(t0);
        assert_eq!(s.remaining(t0), DISCOVERY_QUIET);
        assert!(s.remaining(t0 + DISCOVERY_QUIET).is_zero());
    }

    #[test]
    fn each_discovery_restarts_the_quiet_period() {
        let t0 = Instant::now();
        let mut s = DiscoverySettling::new(t0);
        let later = t0 + DISCOVERY_QUIET / 2;
        s.discovered_at(later);
        assert_eq!(s.remaining(t0 + DISCOVERY_QUIET), DISCOVERY_QUIET / 2);
        assert!(s.remaining(later + DISCOVERY_QUIET).is_zero());
        // An event seen late (taken from the channel after a newer one) moves nothing back.
        s.discovered_at(t0);
        assert!(s.remaining(later + DISCOVERY_QUIET).is_zero());
        assert_eq!(s.discovered, 2);
    }

    #[test]
    fn a_steady_stream_of_new_participants_ends_at_the_limit() {
        let t0 = Instant::now();
        let mut s = DiscoverySettling::new(t0);
        let mut t = t0;
        while t < t0 + DISCOVERY_SETTLE_MAX * 2 {
            s.discovered_at(t);
            t += DISCOVERY_QUIET / 4;
        }
        assert!(s.remaining(t0 + DISCOVERY_SETTLE_MAX).is_zero());
        assert!(!s.remaining(t0 + DISCOVERY_SETTLE_MAX / 2).is_zero());
    }
}
