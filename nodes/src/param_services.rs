//! The node's six parameter services, served from its [`ParamTable`]: what `ros2 param`
//! and rclpy read and set. ros2-client's own services describe every parameter as
//! "(description missing, not implemented)" and writable, so a node serves these
//! instead, with each parameter's description, range and read-only flag, and publishes
//! each accepted change on `/parameter_events` as rclcpp does.
//!
//! A reply is sent only once this participant knows the caller's reply reader: a reply
//! written before that reaches no one (the reply topic is volatile), and `ros2 param`
//! waits for it without asking again. A tool that calls right after starting can be
//! there first (RustDDS learns Fast DDS's endpoints up to its 3 s heartbeat late:
//! `docs/upstream-discovery.md`), so its request is held until then, for at most
//! [`HOLD_MAX`]; rmw_fastrtps guards the same race on its side.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use ros2_client::builtin_interfaces::Time;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces as srv;
use ros2_client::{
    MessageTypeName, Name, Node, Publisher, QosProfile, RmwRequestId, Server, ServiceMapping,
    ServiceTypeName,
};
use std::time::Instant;

use crate::dds::{NodeClock, NodeError, from_ros, lock, to_ros};
use crate::{ParamTable, ParameterDescriptor, ParameterValue};

type ServerOf<Req, Resp> = Server<Req, Resp>;

/// The six servers and the parameter event writer of one node.
pub struct ParamServices {
    list: ServerOf<srv::ListParametersRequest, srv::ListParametersResponse>,
    get: ServerOf<srv::GetParametersRequest, srv::GetParametersResponse>,
    get_types: ServerOf<srv::GetParameterTypesRequest, srv::GetParameterTypesResponse>,
    set: ServerOf<srv::SetParametersRequest, srv::SetParametersResponse>,
    set_atomically: ServerOf<srv::SetParametersRequest, srv::SetParametersAtomicallyResponse>,
    describe: ServerOf<srv::DescribeParametersRequest, srv::DescribeParametersResponse>,
    events: Arc<ParamEvents>,
    table: Arc<Mutex<ParamTable>>,
    fqn: String,
    participant: rustdds::DomainParticipant,
    /// Requests whose caller's reply reader is not known yet.
    held: HeldReplies<Request>,
}

/// The longest a request is held for its caller's reply reader to be discovered; then it
/// is answered anyway (a caller that retries gets the next answer).
pub const HOLD_MAX: Duration = Duration::from_secs(10);

/// One request to one of the six services.
enum Request {
    List(srv::ListParametersRequest),
    Get(srv::GetParametersRequest),
    GetTypes(srv::GetParameterTypesRequest),
    Set(srv::SetParametersRequest),
    SetAtomically(srv::SetParametersRequest),
    Describe(srv::DescribeParametersRequest),
}

impl Request {
    /// The service's name under the node.
    fn service(&self) -> &'static str {
        match self {
            Request::List(_) => "list_parameters",
            Request::Get(_) => "get_parameters",
            Request::GetTypes(_) => "get_parameter_types",
            Request::Set(_) => "set_parameters",
            Request::SetAtomically(_) => "set_parameters_atomically",
            Request::Describe(_) => "describe_parameters",
        }
    }
}

/// Requests (or replies) of a node's services waiting for their callers' reply readers,
/// oldest first (see the module doc).
pub(crate) struct HeldReplies<T> {
    held: Vec<Held<T>>,
}

struct Held<T> {
    id: RmwRequestId,
    service: &'static str,
    item: T,
    since: Instant,
}

impl<T> HeldReplies<T> {
    /// Nothing held.
    pub(crate) fn new() -> Self {
        Self { held: Vec::new() }
    }

    /// Holds `item`, for request `id` to the node's `service`, from now.
    pub(crate) fn push(&mut self, id: RmwRequestId, service: &'static str, item: T) {
        self.held.push(Held {
            id,
            service,
            item,
            since: Instant::now(),
        });
    }

    /// Whether nothing is held.
    pub(crate) fn is_empty(&self) -> bool {
        self.held.is_empty()
    }

    /// Takes, in arrival order, every item whose caller's reply reader `participant`
    /// knows (on node `fqn`'s reply topic of its service), or that has waited [`HOLD_MAX`].
    pub(crate) fn ready(
        &mut self,
        participant: &rustdds::DomainParticipant,
        fqn: &str,
    ) -> Vec<(RmwRequestId, T)> {
        if self.held.is_empty() {
            return Vec::new();
        }
        let known = ReplyReaders::of(participant);
        let now = Instant::now();
        let mut ready = Vec::new();
        for h in std::mem::take(&mut self.held) {
            let topic = reply_topic(fqn, h.service);
            if known.knows(&h.id, &topic) || now.duration_since(h.since) >= HOLD_MAX {
                ready.push((h.id, h.item));
            } else {
                self.held.push(h);
            }
        }
        ready
    }
}

/// The DDS topic of `service`'s replies on node `fqn`: `rr/<fqn without the first
/// slash>/<service>Reply`.
pub(crate) fn reply_topic(fqn: &str, service: &str) -> String {
    format!("rr{fqn}/{service}Reply")
}

/// The reply readers `participant` knows now: each one's participant and topic.
pub(crate) struct ReplyReaders(Vec<(rustdds::GUID, String)>);

impl ReplyReaders {
    /// What `participant` has discovered so far.
    pub(crate) fn of(participant: &rustdds::DomainParticipant) -> Self {
        Self(
            participant
                .discovered_readers()
                .into_iter()
                .map(|r| {
                    (
                        r.reader_proxy.remote_reader_guid,
                        r.subscription_topic_data.topic_name().clone(),
                    )
                })
                .collect(),
        )
    }

    /// Whether the caller of request `id` has its reader of `topic` known: a reply sent
    /// now reaches it.
    pub(crate) fn knows(&self, id: &RmwRequestId, topic: &str) -> bool {
        let caller = rustdds::GUID::from(id.writer_gid).prefix;
        self.0.iter().any(|(g, t)| g.prefix == caller && t == topic)
    }
}

/// rmw's default for services: reliable, volatile, the last 10 requests (a burst of
/// calls from several tools is answered, not cut to the newest).
fn service_qos() -> QosProfile {
    crate::dds::qos::reliable(10)
}

/// The package of the parameter services' types.
const RCL: &str = "rcl_interfaces";

/// A server of `package`'s service type `type_name` as `<fqn>/<service>`, with rmw's QoS.
pub(crate) fn server<Req, Resp>(
    node: &mut Node,
    fqn: &str,
    service: &str,
    package: &str,
    type_name: &str,
) -> Result<Server<Req, Resp>, NodeError>
where
    Req: ros2_client::Message + Clone + 'static,
    Resp: ros2_client::Message + 'static,
{
    let name = Name::new(fqn, service)
        .map_err(|e| NodeError::dds(&format!("naming {fqn}/{service}"), format!("{e:?}")))?;
    node.create_server(
        ServiceMapping::Enhanced,
        &name,
        &ServiceTypeName::new(package, type_name),
        service_qos(),
        service_qos(),
    )
    .map_err(|e| NodeError::dds(&format!("serving {fqn}/{service}"), e))
}

fn raw_value(v: &ParameterValue) -> raw::ParameterValue {
    raw::ParameterValue::from(to_ros(v))
}

fn ours(v: &raw::ParameterValue) -> ParameterValue {
    from_ros(&ros2_client::ParameterValue::from(v.clone()))
}

/// `rcl_interfaces/msg/ParameterDescriptor` of `d`.
fn raw_descriptor(d: ParameterDescriptor) -> raw::ParameterDescriptor {
    raw::ParameterDescriptor {
        name: d.name,
        r#type: d.parameter_type.code(),
        description: d.description,
        additional_constraints: d.additional_constraints,
        read_only: d.read_only,
        dynamic_typing: d.dynamic_typing,
        floating_point_range: d
            .floating_point_range
            .map(|r| raw::FloatingPointRange {
                from_value: r.from_value,
                to_value: r.to_value,
                step: r.step,
            })
            .into_iter()
            .collect(),
        integer_range: d
            .integer_range
            .map(|r| raw::IntegerRange {
                from_value: r.from_value,
                to_value: r.to_value,
                step: i64::try_from(r.step).unwrap_or(i64::MAX),
            })
            .into_iter()
            .collect(),
    }
}

/// What `describe_parameters` answers for a name that is not declared: its name and
/// type "not set", as ros2-client did.
fn undeclared(name: &str) -> raw::ParameterDescriptor {
    raw::ParameterDescriptor {
        name: name.to_string(),
        r#type: crate::ParameterType::NotSet.code(),
        description: String::new(),
        additional_constraints: String::new(),
        read_only: false,
        dynamic_typing: false,
        floating_point_range: Vec::new(),
        integer_range: Vec::new(),
    }
}

fn result(r: Result<(), String>) -> raw::SetParametersResult {
    match r {
        Ok(()) => raw::SetParametersResult {
            successful: true,
            reason: String::new(),
        },
        Err(reason) => raw::SetParametersResult {
            successful: false,
            reason,
        },
    }
}

impl ParamServices {
    /// Creates the services of the node `fqn` on `node`, answering from `table`;
    /// `changed` counts the sets that took effect.
    pub fn create(
        node: &mut Node,
        participant: rustdds::DomainParticipant,
        fqn: &str,
        table: Arc<Mutex<ParamTable>>,
        events: Arc<ParamEvents>,
    ) -> Result<Self, NodeError> {
        Ok(Self {
            list: server(node, fqn, "list_parameters", RCL, "ListParameters")?,
            get: server(node, fqn, "get_parameters", RCL, "GetParameters")?,
            get_types: server(node, fqn, "get_parameter_types", RCL, "GetParameterTypes")?,
            set: server(node, fqn, "set_parameters", RCL, "SetParameters")?,
            set_atomically: server(
                node,
                fqn,
                "set_parameters_atomically",
                RCL,
                "SetParametersAtomically",
            )?,
            describe: server(node, fqn, "describe_parameters", RCL, "DescribeParameters")?,
            events,
            table,
            fqn: fqn.to_string(),
            participant,
            held: HeldReplies::new(),
        })
    }

    /// Serves requests on a thread of its own until `stop` is set.
    pub fn spawn(self, stop: Arc<AtomicBool>) -> Result<std::thread::JoinHandle<()>, NodeError> {
        std::thread::Builder::new()
            .name("param-services".into())
            .spawn(move || self.serve(&stop))
            .map_err(|e| NodeError::Run(format!("starting the parameter services: {e}")))
    }

    fn serve(mut self, stop: &AtomicBool) {
        let Ok(mut poll) = mio::Poll::new() else {
            crate::dds::log_line(&format!("[{}] parameter services: no poller", self.fqn));
            return;
        };
        let registry = poll.registry();
        let interest = mio::Interest::READABLE;
        let registered = [
            registry.register(&mut self.list, mio::Token(0), interest),
            registry.register(&mut self.get, mio::Token(1), interest),
            registry.register(&mut self.get_types, mio::Token(2), interest),
            registry.register(&mut self.set, mio::Token(3), interest),
            registry.register(&mut self.set_atomically, mio::Token(4), interest),
            registry.register(&mut self.describe, mio::Token(5), interest),
        ];
        // Without wake-ups the loop still answers, at its poll interval.
        let woken = registered.iter().all(Result::is_ok);
        let interval = Duration::from_millis(if woken { 250 } else { 20 });
        let mut events = mio::Events::with_capacity(16);
        while !stop.load(Ordering::Acquire) {
            let wait = if self.held.is_empty() {
                interval
            } else {
                Duration::from_millis(20)
            };
            let _ = poll.poll(&mut events, Some(wait));
            // Every server is looked at on every wake-up: cheap, and no request waits
            // on a lost notification.
            self.take_requests();
            self.answer_ready();
        }
    }

    fn take_requests(&mut self) {
        let mut new = Vec::new();
        while let Ok(Some((id, r))) = self.list.receive_request() {
            new.push((id, Request::List(r)));
        }
        while let Ok(Some((id, r))) = self.get.receive_request() {
            new.push((id, Request::Get(r)));
        }
        while let Ok(Some((id, r))) = self.get_types.receive_request() {
            new.push((id, Request::GetTypes(r)));
        }
        while let Ok(Some((id, r))) = self.set.receive_request() {
            new.push((id, Request::Set(r)));
        }
        while let Ok(Some((id, r))) = self.set_atomically.receive_request() {
            new.push((id, Request::SetAtomically(r)));
        }
        while let Ok(Some((id, r))) = self.describe.receive_request() {
            new.push((id, Request::Describe(r)));
        }
        for (id, request) in new {
            let service = request.service();
            self.held.push(id, service, request);
        }
    }

    /// Answers, in arrival order, every held request whose caller's reply reader is
    /// known (or that has waited [`HOLD_MAX`]).
    fn answer_ready(&mut self) {
        for (id, request) in self.held.ready(&self.participant, &self.fqn) {
            self.answer(id, request);
        }
    }

    fn answer(&self, id: RmwRequestId, request: Request) {
        // A reply that cannot be sent is the caller's loss only; the node goes on.
        match request {
            Request::List(req) => {
                let r = lock(&self.table).list(&req.prefixes, req.depth);
                let result = srv::ListParametersResult {
                    names: r.names,
                    prefixes: r.prefixes,
                };
                let _ = self
                    .list
                    .send_response(id, srv::ListParametersResponse { result });
            }
            Request::Get(req) => {
                let table = lock(&self.table);
                let values = req
                    .names
                    .iter()
                    .map(|n| raw_value(table.get(n).unwrap_or(&ParameterValue::NotSet)))
                    .collect();
                drop(table);
                let _ = self
                    .get
                    .send_response(id, srv::GetParametersResponse { values });
            }
            Request::GetTypes(req) => {
                let table = lock(&self.table);
                let values = req
                    .names
                    .iter()
                    .map(|n| {
                        table
                            .get(n)
                            .map_or(crate::ParameterType::NotSet, ParameterValue::parameter_type)
                            .code()
                    })
                    .collect();
                drop(table);
                let _ = self
                    .get_types
                    .send_response(id, srv::GetParameterTypesResponse { values });
            }
            Request::Set(req) => {
                let mut changed = Vec::new();
                let results = {
                    let mut table = lock(&self.table);
                    req.parameter
                        .iter()
                        .map(|p| {
                            let r = table.set(&p.name, ours(&p.value));
                            if r.is_ok() {
                                changed.push(p.clone());
                            }
                            result(r)
                        })
                        .collect()
                };
                self.events.changed(changed);
                let _ = self
                    .set
                    .send_response(id, srv::SetParametersResponse { results });
            }
            Request::SetAtomically(req) => {
                let values: Vec<(String, ParameterValue)> = req
                    .parameter
                    .iter()
                    .map(|p| (p.name.clone(), ours(&p.value)))
                    .collect();
                let r = lock(&self.table).set_atomically(&values);
                if r.is_ok() {
                    self.events.changed(req.parameter.clone());
                }
                let _ = self.set_atomically.send_response(
                    id,
                    srv::SetParametersAtomicallyResponse { result: result(r) },
                );
            }
            Request::Describe(req) => {
                let table = lock(&self.table);
                let values = req
                    .names
                    .iter()
                    .map(|n| {
                        table
                            .describe(n)
                            .map_or_else(|| undeclared(n), raw_descriptor)
                    })
                    .collect();
                drop(table);
                let _ = self
                    .describe
                    .send_response(id, srv::DescribeParametersResponse { values });
            }
        }
    }
}

/// A node's accepted parameter sets: counted (the node re-reads its parameters when the
/// count moves) and told on `/parameter_events`, stamped on the node's clock, as rclcpp
/// does. Shared by the parameter services and the node itself (a service of its own
/// that sets a parameter, as `~/pause` sets `paused`).
pub struct ParamEvents {
    publisher: Mutex<Publisher<raw::ParameterEvent>>,
    changed: Arc<AtomicU64>,
    clock: NodeClock,
    fqn: String,
}

impl ParamEvents {
    /// The `/parameter_events` writer of node `fqn` on `node` (rclcpp's QoS: reliable,
    /// volatile, the last 1000); `changed` counts the sets.
    pub fn create(
        node: &mut Node,
        fqn: &str,
        changed: Arc<AtomicU64>,
        clock: NodeClock,
    ) -> Result<Self, NodeError> {
        let name = Name::new("/", "parameter_events")
            .map_err(|e| NodeError::dds("naming /parameter_events", format!("{e:?}")))?;
        let qos = crate::dds::qos::reliable(1000);
        let topic = node
            .create_topic(
                &name,
                MessageTypeName::new("rcl_interfaces", "ParameterEvent"),
                &qos,
            )
            .map_err(|e| NodeError::dds("creating /parameter_events", e))?;
        let publisher = node
            .create_publisher(&topic, Some(qos))
            .map_err(|e| NodeError::dds("publishing on /parameter_events", e))?;
        Ok(Self {
            publisher: Mutex::new(publisher),
            changed,
            clock,
            fqn: fqn.to_string(),
        })
    }

    /// Counts one accepted set of `changed` and tells `/parameter_events`.
    pub fn changed(&self, changed: Vec<raw::Parameter>) {
        if changed.is_empty() {
            return;
        }
        self.changed.fetch_add(1, Ordering::Release);
        let stamp = Time::from_nanos(self.clock.now().as_nanos());
        let event = raw::ParameterEvent {
            stamp,
            node: self.fqn.clone(),
            new_parameters: Vec::new(),
            changed_parameters: changed,
            deleted_parameters: Vec::new(),
        };
        // A lost event must not stop the node; the set itself has taken effect.
        let publisher = self.publisher.lock().unwrap_or_else(|p| p.into_inner());
        let _ = publisher.publish(event);
    }

    /// `name` was set to `value` by the node itself.
    pub fn set_by_node(&self, name: &str, value: &ParameterValue) {
        self.changed(vec![raw::Parameter {
            name: name.to_string(),
            value: raw_value(value),
        }]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ParamDecl;

    #[test]
    fn a_descriptor_carries_description_range_and_read_only() {
        let mut t = ParamTable::empty();
        t.declare(
            ParamDecl::new("rate", ParameterValue::Double(10.0))
                .description("Steps per second")
                .double_range(0.1, 100.0, 0.0),
        )
        .unwrap();
        t.declare(
            ParamDecl::new("episodes", ParameterValue::Integer(0))
                .integer_range(0, 10, 2)
                .read_only(true),
        )
        .unwrap();
        let rate = raw_descriptor(t.describe("rate").unwrap());
        assert_eq!(rate.description, "Steps per second");
        assert_eq!(rate.r#type, crate::ParameterType::Double.code());
        assert!(!rate.read_only);
        assert_eq!(rate.floating_point_range.len(), 1);
        assert_eq!(rate.floating_point_range[0].from_value, 0.1);
        assert_eq!(rate.floating_point_range[0].to_value, 100.0);
        assert!(rate.integer_range.is_empty());
        let episodes = raw_descriptor(t.describe("episodes").unwrap());
        assert!(episodes.read_only);
        assert_eq!(episodes.integer_range.len(), 1);
        assert_eq!(
            (
                episodes.integer_range[0].from_value,
                episodes.integer_range[0].to_value,
                episodes.integer_range[0].step
            ),
            (0, 10, 2)
        );
        assert_eq!(
            undeclared("nope").r#type,
            crate::ParameterType::NotSet.code()
        );
    }

    #[test]
    fn values_survive_the_wire_form() {
        for v in [
            ParameterValue::Bool(true),
            ParameterValue::Integer(-3),
            ParameterValue::Double(0.25),
            ParameterValue::String("lockstep".into()),
            ParameterValue::StringArray(vec!["a".into(), "b".into()]),
            ParameterValue::DoubleArray(vec![1.0, 2.5]),
            ParameterValue::NotSet,
        ] {
            assert_eq!(ours(&raw_value(&v)), v);
        }
    }

    #[test]
    fn replies_go_on_the_topic_rmw_names() {
        assert_eq!(
            reply_topic("/simulator", "list_parameters"),
            "rr/simulator/list_parametersReply"
        );
        assert_eq!(
            reply_topic("/poacher/policy", "get_parameters"),
            "rr/poacher/policy/get_parametersReply"
        );
    }

    #[test]
    fn a_set_result_says_why_it_was_refused() {
        let r = result(Err("parameter 'scenario' is read-only".into()));
        assert!(!r.successful);
        assert_eq!(r.reason, "parameter 'scenario' is read-only");
        assert!(result(Ok(())).successful);
    }
}
