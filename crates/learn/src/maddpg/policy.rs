//! A standalone policy (an actor and its head) and the actions it takes.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::LearnError;
use maddpg_nn::gumbel::{self, MOVEMENT_DIM};
use maddpg_nn::linalg::MatRef;
use maddpg_nn::mlp::{Mlp, MlpWorkspace};
use maddpg_nn::tanh_head::{self};

use super::{ActorHead, CriticAction};

/// One agent's action: what the environment needs and what the critic stores.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Action {
    pub(super) movement: Option<[f32; MOVEMENT_DIM]>,
    pub(super) control: [f32; 2],
    pub(super) critic: CriticAction,
}

impl Action {
    /// From a Gumbel head's 5-vector; the control is derived from it.
    pub fn from_movement(movement: [f32; MOVEMENT_DIM], critic: CriticAction) -> Self {
        Self {
            movement: Some(movement),
            control: gumbel::control(&movement),
            critic,
        }
    }

    /// From a plain control (Tanh head); the critic takes the control.
    pub fn from_control(control: [f32; 2]) -> Self {
        Self {
            movement: None,
            control,
            critic: CriticAction::Control,
        }
    }

    /// The 5-vector of a Gumbel head, if any.
    pub fn movement(&self) -> Option<&[f32; MOVEMENT_DIM]> {
        self.movement.as_ref()
    }

    /// The planar control `u`.
    pub fn control(&self) -> [f32; 2] {
        self.control
    }

    /// Which form the critic takes.
    pub fn critic_action(&self) -> CriticAction {
        self.critic
    }

    /// The values the critic sees (2 or 5); `None` if Movement is asked of an action without one.
    pub fn critic_input(&self) -> Option<&[f32]> {
        match self.critic {
            CriticAction::Control => Some(&self.control),
            CriticAction::Movement => self.movement.as_ref().map(|m| &m[..]),
        }
    }
}

pub(super) fn action_from_output(
    head: ActorHead,
    critic: CriticAction,
    out: &[f32],
    explore: bool,
    rng: &mut impl Rng,
) -> Action {
    match head {
        ActorHead::Gumbel => {
            let p = if explore {
                gumbel::sample(out, rng)
            } else {
                gumbel::mode(out)
            };
            Action::from_movement(p, critic)
        }
        ActorHead::Tanh { noise_std } => Action::from_control(if explore {
            tanh_head::explore(out, noise_std, rng)
        } else {
            tanh_head::control(out)
        }),
    }
}

pub(super) fn check_obs(obs: &[f32], dim: usize) -> Result<(), LearnError> {
    if obs.len() != dim {
        return Err(LearnError::Shape(format!(
            "observation has {} values, the policy takes {dim}",
            obs.len()
        )));
    }
    if let Some(k) = obs.iter().position(|v| !v.is_finite()) {
        return Err(LearnError::Input(format!(
            "observation value {k} is {}; observations must be finite (and within an f32's ±3.4e38)",
            obs[k]
        )));
    }
    Ok(())
}

/// A standalone policy: actor weights and head, no critic, no optimiser.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "PolicyData", into = "PolicyData")]
pub struct Policy {
    pub(super) net: Mlp,
    pub(super) head: ActorHead,
    pub(super) critic_action: CriticAction,
    pub(super) ws: Option<MlpWorkspace>,
}

#[derive(Serialize, Deserialize)]
pub(super) struct PolicyData {
    pub(super) net: Mlp,
    pub(super) head: ActorHead,
    pub(super) critic_action: CriticAction,
}

impl From<Policy> for PolicyData {
    fn from(p: Policy) -> Self {
        Self {
            net: p.net,
            head: p.head,
            critic_action: p.critic_action,
        }
    }
}

impl TryFrom<PolicyData> for Policy {
    type Error = LearnError;
    fn try_from(d: PolicyData) -> Result<Self, LearnError> {
        Policy::from_network(d.net, d.head, d.critic_action)
    }
}

impl PartialEq for Policy {
    fn eq(&self, other: &Self) -> bool {
        self.net == other.net
            && self.head == other.head
            && self.critic_action == other.critic_action
    }
}

impl Policy {
    /// Freshly initialised policy `[obs_dim, hidden.., head outputs]`.
    pub fn new(
        obs_dim: usize,
        hidden: &[usize],
        head: ActorHead,
        critic_action: CriticAction,
        rng: &mut impl Rng,
    ) -> Result<Self, LearnError> {
        let mut sizes = vec![obs_dim];
        sizes.extend_from_slice(hidden);
        sizes.push(head.output_dim());
        Self::from_network(Mlp::new(&sizes, rng)?, head, critic_action)
    }

    /// Wraps existing weights; the network's output size must match the head.
    pub fn from_network(
        net: Mlp,
        head: ActorHead,
        critic_action: CriticAction,
    ) -> Result<Self, LearnError> {
        if net.output_dim() != head.output_dim() {
            return Err(LearnError::Shape(format!(
                "the {head:?} head needs {} network outputs, the network has sizes {:?}",
                head.output_dim(),
                net.sizes()
            )));
        }
        if matches!(head, ActorHead::Tanh { .. }) && critic_action == CriticAction::Movement {
            return Err(LearnError::Config(
                "the Tanh head has no movement vector; use critic_action Control".into(),
            ));
        }
        Ok(Self {
            net,
            head,
            critic_action,
            ws: None,
        })
    }

    /// Observation size.
    pub fn obs_dim(&self) -> usize {
        self.net.input_dim()
    }

    /// The head.
    pub fn head(&self) -> ActorHead {
        self.head
    }

    /// What the produced actions give the critic.
    pub fn critic_action(&self) -> CriticAction {
        self.critic_action
    }

    /// The actor network (for named tensors).
    pub fn network(&self) -> &Mlp {
        &self.net
    }

    /// The actor network, mutable (sizes cannot change through it).
    pub fn network_mut(&mut self) -> &mut Mlp {
        &mut self.net
    }

    /// Replaces the weights with those of a network of identical sizes.
    pub fn load_weights(&mut self, net: &Mlp) -> Result<(), LearnError> {
        self.net.copy_from(net)
    }

    /// Action for one observation; `explore` samples (Gumbel noise or Gaussian), else the mode.
    pub fn act(
        &mut self,
        obs: &[f32],
        explore: bool,
        rng: &mut impl Rng,
    ) -> Result<Action, LearnError> {
        check_obs(obs, self.obs_dim())?;
        let net = &self.net;
        let ws = self.ws.get_or_insert_with(|| MlpWorkspace::new(net, 1));
        let d = obs.len();
        net.forward_unchecked(MatRef::from_parts(obs, d, 1, d), ws);
        Ok(action_from_output(
            self.head,
            self.critic_action,
            ws.output().col(0),
            explore,
            rng,
        ))
    }

    /// Actions for a batch of observations (one per column).
    pub fn act_batch(
        &self,
        obs: MatRef<'_>,
        explore: bool,
        rng: &mut impl Rng,
    ) -> Result<Vec<Action>, LearnError> {
        for j in 0..obs.cols() {
            check_obs(obs.col(j), self.obs_dim())?;
        }
        let mut ws = MlpWorkspace::new(&self.net, obs.cols());
        self.net.forward(obs, &mut ws)?;
        let out = ws.output();
        Ok((0..obs.cols())
            .map(|j| action_from_output(self.head, self.critic_action, out.col(j), explore, rng))
            .collect())
    }
}
