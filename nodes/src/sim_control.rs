//! The simulator's world-control services, as Gazebo's world control offers them:
//! `~/reset` (`std_srvs/srv/Trigger`: a new episode now), `~/pause` (`std_srvs/srv/SetBool`)
//! and `~/step` (`maddpg_msgs/srv/Step`: exactly N lock-step steps while paused). This
//! module only carries requests in and replies out; what each does is the simulator's.
//!
//! As the parameter services do, a reply waits until the caller's reply reader is known
//! (or [`HOLD_MAX`] has passed): written before that it would reach no one.

use maddpg_msgs::std_srvs::{SetBoolRequest, SetBoolResponse, TriggerRequest, TriggerResponse};
use maddpg_msgs::{RosMessage, StepRequest, StepResponse};
use ros2_client::{RmwRequestId, Server};
use serde::{Deserialize, Serialize};

use crate::dds::{NodeError, RosNode};
use crate::param_services::HeldReplies;

/// A message of ours as ros2-client's services carry it.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Wire<T>(pub T);

impl<T: RosMessage> ros2_client::Message for Wire<T> {}

/// A call to one of the services.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlRequest {
    /// `~/reset`: end the episode now and start the next.
    Reset,
    /// `~/pause`: hold (true) or go on (false).
    Pause(bool),
    /// `~/step`: this many steps, then hold again.
    Step(u32),
}

/// The answer to a [`ControlRequest`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ControlReply {
    /// Whether it was done.
    pub success: bool,
    /// What was done, or why it was refused and what to do instead.
    pub message: String,
    /// The step count after it (the step service reports it).
    pub sim_step: u64,
}

impl ControlReply {
    /// Done, with what was done.
    pub fn done(message: impl Into<String>, sim_step: u64) -> Self {
        Self {
            success: true,
            message: message.into(),
            sim_step,
        }
    }

    /// Refused, with why.
    pub fn refused(message: impl Into<String>, sim_step: u64) -> Self {
        Self {
            success: false,
            message: message.into(),
            sim_step,
        }
    }
}

/// Which service a request came on (its reply goes back on the same).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Service {
    Reset,
    Pause,
    Step,
}

impl Service {
    fn name(self) -> &'static str {
        match self {
            Service::Reset => "reset",
            Service::Pause => "pause",
            Service::Step => "step",
        }
    }
}

/// A request taken and not yet answered: [`SimControl::reply`] answers it.
#[derive(Debug)]
pub struct Pending {
    id: RmwRequestId,
    service: Service,
}

/// The three servers of one simulator.
pub struct SimControl {
    reset: Server<Wire<TriggerRequest>, Wire<TriggerResponse>>,
    pause: Server<Wire<SetBoolRequest>, Wire<SetBoolResponse>>,
    step: Server<Wire<StepRequest>, Wire<StepResponse>>,
    participant: rustdds::DomainParticipant,
    fqn: String,
    held: HeldReplies<(Service, ControlReply)>,
}

fn server<Req, Resp>(
    node: &RosNode,
    service: &str,
    package: &str,
    type_name: &str,
) -> Result<Server<Req, Resp>, NodeError>
where
    Req: ros2_client::Message + Clone + 'static,
    Resp: ros2_client::Message + 'static,
{
    crate::param_services::server(&mut node.node(), &node.fqn(), service, package, type_name)
}

impl SimControl {
    /// Serves `~/reset`, `~/pause` and `~/step` on `node`.
    pub fn create(node: &RosNode) -> Result<Self, NodeError> {
        Ok(Self {
            reset: server(node, "reset", "std_srvs", "Trigger")?,
            pause: server(node, "pause", "std_srvs", "SetBool")?,
            step: server(node, "step", "maddpg_msgs", "Step")?,
            participant: node.participant(),
            fqn: node.fqn(),
            held: HeldReplies::new(),
        })
    }

    /// Every request that came since the last call, in the order of the services.
    pub fn take(&mut self) -> Vec<(Pending, ControlRequest)> {
        let mut out = Vec::new();
        while let Ok(Some((id, _))) = self.reset.receive_request() {
            let pending = Pending {
                id,
                service: Service::Reset,
            };
            out.push((pending, ControlRequest::Reset));
        }
        while let Ok(Some((id, r))) = self.pause.receive_request() {
            let pending = Pending {
                id,
                service: Service::Pause,
            };
            out.push((pending, ControlRequest::Pause(r.0.data)));
        }
        while let Ok(Some((id, r))) = self.step.receive_request() {
            let pending = Pending {
                id,
                service: Service::Step,
            };
            out.push((pending, ControlRequest::Step(r.0.steps)));
        }
        out
    }

    /// Answers `pending` with `reply`, once its caller can hear it.
    pub fn reply(&mut self, pending: Pending, reply: ControlReply) {
        let service = pending.service;
        self.held.push(pending.id, service.name(), (service, reply));
        self.send_ready();
    }

    /// Sends every held reply whose caller's reply reader is known (or that has waited
    /// [`HOLD_MAX`]); cheap when none is held, so the simulator calls it every step.
    pub fn send_ready(&mut self) {
        if self.held.is_empty() {
            return;
        }
        for (id, (service, reply)) in self.held.ready(&self.participant, &self.fqn) {
            self.send(Pending { id, service }, reply);
        }
    }

    fn send(&self, pending: Pending, reply: ControlReply) {
        let ControlReply {
            success,
            message,
            sim_step,
        } = reply;
        // A reply that cannot be sent is the caller's loss only; the simulator goes on.
        let _ = match pending.service {
            Service::Reset => self
                .reset
                .send_response(pending.id, Wire(TriggerResponse { success, message })),
            Service::Pause => self
                .pause
                .send_response(pending.id, Wire(SetBoolResponse { success, message })),
            Service::Step => self.step.send_response(
                pending.id,
                Wire(StepResponse {
                    success,
                    message,
                    sim_step,
                }),
            ),
        };
    }
}
