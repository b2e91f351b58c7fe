//! The MADDPG / DDPG learner of openai/maddpg (commit 3ceefa0), batched.
//!
//! One update round, for each agent `i` in order: sample `i`'s own indices;
//! target actions from every target actor's Gumbel *sample* on the next
//! observations; `y = r_i + gamma (1 - done) Q'_i(o', a')`; critic step on
//! `mean((Q_i - y)²)`; actor step on `-mean(Q_i(o, a | a_i = fresh sample)) +
//! policy_reg mean(logits²)` through the just-updated critic; then Polyak
//! updates of `i`'s targets, which agent `i + 1` already sees.
//!
//! Each phase of a step runs on two fixed halves of the batch's columns,
//! each with its own workspace, at once on two threads when
//! `Config::update_threads` is 2 (the agents' chain leaves no coarser
//! parallelism). The halves' parameter gradients are summed, half 0 plus
//! half 1, before clipping and the one Adam step; losses and means are over
//! the whole batch; each half draws its Gumbel noise at its own columns'
//! place in the agent's stream. So a step is the single-pass step up to
//! summation order, and bit-identical for one thread or two.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::LearnError;
use crate::gumbel::{self, MOVEMENT_DIM};
use crate::linalg::{MatMut, MatRef};
use crate::mlp::{Mlp, MlpWorkspace};
use crate::optim::{Adam, AdamConfig, sum_and_clip_tensors};
use crate::replay::{self, Field, ReplayBuffer, TransitionLayout};
use crate::tanh_head::{self, CONTROL_DIM};

/// What the critic takes as an agent's action.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CriticAction {
    /// The planar control `u` (2 values): what this project's design uses.
    #[default]
    Control,
    /// The 5-value Gumbel-softmax sample, as the original.
    Movement,
}

impl CriticAction {
    /// Values per agent in the critic's input.
    pub fn dim(self) -> usize {
        match self {
            CriticAction::Control => CONTROL_DIM,
            CriticAction::Movement => MOVEMENT_DIM,
        }
    }
}

/// The actor's output head.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum ActorHead {
    /// 5 logits, Gumbel-softmax sample, control `(a1 - a2, a3 - a4)`: the original.
    #[default]
    Gumbel,
    /// 2 outputs, `u = tanh(out)`; exploration adds N(0, noise_std²) and clamps to [-1, 1].
    /// Targets and the actor loss use the deterministic `tanh(out)`, as DDPG.
    Tanh {
        /// Standard deviation of the exploration noise.
        noise_std: f32,
    },
}

impl ActorHead {
    /// The default continuous head (noise std 0.1).
    pub fn tanh() -> Self {
        ActorHead::Tanh { noise_std: 0.1 }
    }

    /// Number of actor outputs.
    pub fn output_dim(self) -> usize {
        match self {
            ActorHead::Gumbel => MOVEMENT_DIM,
            ActorHead::Tanh { .. } => CONTROL_DIM,
        }
    }
}

/// Per-agent algorithm, as the original's `--good-policy` / `--adv-policy`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    /// Centralised critic on all observations then all actions.
    Maddpg,
    /// Critic on the agent's own observation and action (`local_q_func`).
    Ddpg,
}

/// Which of an agent's four networks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum NetKind {
    /// The policy being trained.
    Actor,
    /// The Q function being trained.
    Critic,
    /// Polyak-averaged policy used for targets.
    TargetActor,
    /// Polyak-averaged Q function used for targets.
    TargetCritic,
}

/// Learner settings; `Default` is the original's numbers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Config {
    /// Adam learning rate, both networks.
    pub lr: f32,
    /// Adam first-moment decay.
    pub adam_beta1: f32,
    /// Adam second-moment decay.
    pub adam_beta2: f32,
    /// Adam epsilon.
    pub adam_eps: f32,
    /// Discount.
    pub gamma: f32,
    /// Polyak rate of the target networks.
    pub tau: f32,
    /// Samples per gradient step.
    pub batch_size: usize,
    /// Replay capacity in transitions.
    pub buffer_capacity: usize,
    /// Update only on train steps divisible by this.
    pub update_every: u64,
    /// Per-tensor gradient norm clip.
    pub grad_clip: f32,
    /// Hidden layer sizes of every actor and critic.
    pub hidden: Vec<usize>,
    /// Weight of `mean(logits²)` in the actor loss.
    pub policy_reg: f32,
    /// Episode length; warm-up is `batch_size * max_episode_len` transitions.
    pub max_episode_len: usize,
    /// What the critic takes as actions.
    pub critic_action: CriticAction,
    /// The actor's output head.
    pub actor_head: ActorHead,
    /// Start targets as copies of their networks; the original (false) initialises them independently.
    pub init_targets_from_source: bool,
    /// Threads an update round runs on, 1 or 2. The batch is always split
    /// into the same two halves whose gradients are summed in a fixed order,
    /// so both settings give bit-identical results; 2 runs the halves at once.
    pub update_threads: usize,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            lr: 1e-2,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            gamma: 0.95,
            tau: 0.01,
            batch_size: 1024,
            buffer_capacity: 1_000_000,
            update_every: 100,
            grad_clip: 0.5,
            hidden: vec![64, 64],
            policy_reg: 1e-3,
            max_episode_len: 25,
            critic_action: CriticAction::Control,
            actor_head: ActorHead::Gumbel,
            init_targets_from_source: false,
            update_threads: 2,
        }
    }
}

impl Config {
    /// Adam settings derived from this config.
    pub fn adam(&self) -> AdamConfig {
        AdamConfig {
            lr: self.lr,
            beta1: self.adam_beta1,
            beta2: self.adam_beta2,
            eps: self.adam_eps,
        }
    }

    /// Transitions needed before the first update.
    pub fn warmup_len(&self) -> usize {
        self.batch_size.saturating_mul(self.max_episode_len)
    }

    /// Checks every value; the error says which field and why.
    pub fn validate(&self) -> Result<(), LearnError> {
        let bad = |m: String| Err(LearnError::Config(m));
        self.adam().validate()?;
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad(format!("gamma must be in [0, 1], got {}", self.gamma));
        }
        if !(0.0..=1.0).contains(&self.tau) {
            return bad(format!("tau must be in [0, 1], got {}", self.tau));
        }
        if self.batch_size == 0 {
            return bad("batch_size must be at least 1".into());
        }
        if self.buffer_capacity == 0 {
            return bad("buffer_capacity must be at least 1".into());
        }
        if self.update_every == 0 {
            return bad("update_every must be at least 1".into());
        }
        if self.grad_clip.is_nan() || self.grad_clip <= 0.0 {
            return bad(format!(
                "grad_clip must be positive, got {}",
                self.grad_clip
            ));
        }
        if self.hidden.contains(&0) {
            return bad(format!(
                "hidden sizes must be positive, got {:?}",
                self.hidden
            ));
        }
        if !(self.policy_reg.is_finite() && self.policy_reg >= 0.0) {
            return bad(format!(
                "policy_reg must be finite and >= 0, got {}",
                self.policy_reg
            ));
        }
        if self.max_episode_len == 0 {
            return bad("max_episode_len must be at least 1".into());
        }
        if !(1..=2).contains(&self.update_threads) {
            return bad(format!(
                "update_threads must be 1 or 2, got {}",
                self.update_threads
            ));
        }
        if self.warmup_len() > self.buffer_capacity {
            return bad(format!(
                "warm-up of batch_size * max_episode_len = {} transitions exceeds buffer_capacity {}; no update would ever run",
                self.warmup_len(),
                self.buffer_capacity
            ));
        }
        if let ActorHead::Tanh { noise_std } = self.actor_head {
            if !(noise_std.is_finite() && noise_std >= 0.0) {
                return bad(format!(
                    "tanh noise_std must be finite and >= 0, got {noise_std}"
                ));
            }
            if self.critic_action == CriticAction::Movement {
                return bad(
                    "the Tanh head has no movement vector; use critic_action Control".into(),
                );
            }
        }
        Ok(())
    }
}

/// One agent's action: what the environment needs and what the critic stores.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Action {
    movement: Option<[f32; MOVEMENT_DIM]>,
    control: [f32; 2],
    critic: CriticAction,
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

fn action_from_output(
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

fn check_obs(obs: &[f32], dim: usize) -> Result<(), LearnError> {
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
    net: Mlp,
    head: ActorHead,
    critic_action: CriticAction,
    ws: Option<MlpWorkspace>,
}

#[derive(Serialize, Deserialize)]
struct PolicyData {
    net: Mlp,
    head: ActorHead,
    critic_action: CriticAction,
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

/// Losses and means of one agent's step, as the original's `update` returns.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AgentStats {
    /// `mean((Q - y)²)` before the critic step.
    pub q_loss: f32,
    /// Actor loss before the actor step (incl. the regulariser).
    pub p_loss: f32,
    /// Mean of the critic's Q on the sampled batch before its step.
    pub mean_q: f32,
    /// Mean of the target `y`.
    pub mean_target_q: f32,
    /// Standard deviation of the target `y`.
    pub std_target_q: f32,
    /// Mean of the target critic's `Q'(o', a')`.
    pub mean_target_q_next: f32,
    /// Mean of the sampled rewards.
    pub mean_reward: f32,
}

/// Statistics of one update round.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// The train step the round ran at.
    pub train_step: u64,
    /// One entry per agent, in update order.
    pub agents: Vec<AgentStats>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct Agent {
    algorithm: Algorithm,
    actor: Policy,
    target_actor: Mlp,
    critic: Mlp,
    target_critic: Mlp,
    actor_opt: Adam,
    critic_opt: Adam,
    act_rng: ChaCha8Rng,
    train_rng: ChaCha8Rng,
}

/// Where agent `agent`'s critic input puts each agent's observation and action.
#[derive(Clone, Copy)]
struct Rows<'a> {
    algorithm: Algorithm,
    obs_dims: &'a [usize],
    act_dim: usize,
    agent: usize,
}

impl<'a> Rows<'a> {
    /// The layout of agent `agent`'s critic input under `config`.
    fn new(config: &Config, obs_dims: &'a [usize], algorithm: Algorithm, agent: usize) -> Self {
        Rows {
            algorithm,
            obs_dims,
            act_dim: config.critic_action.dim(),
            agent,
        }
    }

    fn obs_total(&self) -> usize {
        self.obs_dims.iter().sum()
    }

    fn input(&self) -> usize {
        match self.algorithm {
            Algorithm::Maddpg => self.obs_total() + self.obs_dims.len() * self.act_dim,
            Algorithm::Ddpg => self.obs_dims[self.agent] + self.act_dim,
        }
    }

    fn obs(&self, j: usize) -> Option<usize> {
        match self.algorithm {
            Algorithm::Maddpg => Some(self.obs_dims[..j].iter().sum()),
            Algorithm::Ddpg => (j == self.agent).then_some(0),
        }
    }

    fn act(&self, j: usize) -> Option<usize> {
        match self.algorithm {
            Algorithm::Maddpg => Some(self.obs_total() + j * self.act_dim),
            Algorithm::Ddpg => (j == self.agent).then_some(self.obs_dims[self.agent]),
        }
    }
}

/// The two fixed parts of a batch of `b` columns: `(first column, count)`.
/// Always the same split, whatever the thread count, so results do not depend on it.
fn halves(b: usize) -> [(usize, usize); 2] {
    let n0 = b.div_ceil(2);
    [(0, n0), (n0, b - n0)]
}

/// Partial sums of one half of the batch; a statistic is the sum of both
/// halves' values (half 0 + half 1) over the full batch size.
#[derive(Clone, Copy, Debug, Default)]
struct HalfSums {
    q_next: f64,
    reward: f64,
    y: f64,
    y2: f64,
    sq_err: f64,
    q: f64,
    actor_q: f64,
    logits2: f64,
}

impl std::ops::Add for HalfSums {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            q_next: self.q_next + o.q_next,
            reward: self.reward + o.reward,
            y: self.y + o.y,
            y2: self.y2 + o.y2,
            sq_err: self.sq_err + o.sq_err,
            q: self.q + o.q,
            actor_q: self.actor_q + o.actor_q,
            logits2: self.logits2 + o.logits2,
        }
    }
}

/// Everything one half of the batch writes during a round, allocated once.
#[derive(Clone, Debug)]
struct Half {
    /// First batch column of this half.
    off: usize,
    /// Columns in this half (0 only for a batch of 1).
    len: usize,
    x: Vec<f32>,
    x_next: Vec<f32>,
    rew: Vec<f32>,
    done: Vec<f32>,
    y: Vec<f32>,
    noise: Vec<f32>,
    probs: Vec<f32>,
    d_act: Vec<f32>,
    actor_ws: MlpWorkspace,
    critic_ws: MlpWorkspace,
    actor_grads: Vec<f32>,
    critic_grads: Vec<f32>,
    sums: HalfSums,
}

/// Everything the update loop writes, allocated once per batch size.
#[derive(Clone, Debug)]
struct Workspace {
    idx: Vec<usize>,
    halves: [Half; 2],
}

/// Where in agent `i`'s training stream each Gumbel noise block of one
/// update lies, so each half draws its own columns' noise: the values are
/// those of one sequential pass over the whole batch.
#[derive(Clone, Copy, Debug)]
struct NoisePlan {
    /// Stream position (32-bit words) right after the index draws.
    start: u128,
    batch: usize,
    /// Target actors whose actions this agent's critic sees.
    targets: usize,
    gumbel: bool,
}

impl NoisePlan {
    /// Position of target actor `k`'s noise for batch column `col`.
    fn target(&self, k: usize, col: usize) -> u128 {
        self.start + (MOVEMENT_DIM * (k * self.batch + col)) as u128
    }

    /// Position of the actor loss's fresh noise for batch column `col`.
    fn actor(&self, col: usize) -> u128 {
        self.target(self.targets, col)
    }

    /// Position after this update's draws.
    fn end(&self) -> u128 {
        if self.gumbel {
            self.actor(self.batch)
        } else {
            self.start
        }
    }
}

/// What both halves of one agent's update read.
#[derive(Clone, Copy)]
struct Round<'a> {
    config: &'a Config,
    obs_dims: &'a [usize],
    replay: &'a ReplayBuffer,
    idx: &'a [usize],
    noise: NoisePlan,
}

/// The learner: every agent's actor, critic, targets, optimisers and RNG streams, and one shared replay buffer.
#[derive(Clone, Debug)]
pub struct Maddpg {
    config: Config,
    obs_dims: Vec<usize>,
    agents: Vec<Agent>,
    replay: ReplayBuffer,
    ws: Option<Box<Workspace>>,
    pool: pool::Pair,
}

/// Format version of serialized learners.
const CHECKPOINT_VERSION: u32 = 1;

impl Maddpg {
    /// Learner for agents with these observation sizes and algorithms; every
    /// random number derives from `seed` through ChaCha8 streams.
    pub fn new(
        obs_dims: &[usize],
        algorithms: &[Algorithm],
        config: Config,
        seed: u64,
    ) -> Result<Self, LearnError> {
        config.validate()?;
        if obs_dims.len() != algorithms.len() {
            return Err(LearnError::Config(format!(
                "{} observation sizes but {} algorithms; give one algorithm per agent",
                obs_dims.len(),
                algorithms.len()
            )));
        }
        let layout = TransitionLayout::new(obs_dims, config.critic_action.dim())?;
        let mut init = ChaCha8Rng::seed_from_u64(seed);
        let mut agents = Vec::with_capacity(obs_dims.len());
        for (i, (&d, &algorithm)) in obs_dims.iter().zip(algorithms).enumerate() {
            let rows = Rows::new(&config, obs_dims, algorithm, i);
            let actor = Policy::new(
                d,
                &config.hidden,
                config.actor_head,
                config.critic_action,
                &mut init,
            )?;
            let mut critic_sizes = vec![rows.input()];
            critic_sizes.extend_from_slice(&config.hidden);
            critic_sizes.push(1);
            let critic = Mlp::new(&critic_sizes, &mut init)?;
            let (target_actor, target_critic) = if config.init_targets_from_source {
                (actor.net.clone(), critic.clone())
            } else {
                (
                    Mlp::new(actor.net.sizes(), &mut init)?,
                    Mlp::new(&critic_sizes, &mut init)?,
                )
            };
            let stream = |k: u64| {
                let mut r = ChaCha8Rng::seed_from_u64(seed);
                r.set_stream(k);
                r
            };
            agents.push(Agent {
                algorithm,
                actor_opt: Adam::new(config.adam(), actor.net.num_params()),
                critic_opt: Adam::new(config.adam(), critic.num_params()),
                actor,
                target_actor,
                critic,
                target_critic,
                act_rng: stream(1 + 2 * i as u64),
                train_rng: stream(2 + 2 * i as u64),
            });
        }
        let replay = ReplayBuffer::new(layout, config.buffer_capacity)?;
        Ok(Self {
            config,
            obs_dims: obs_dims.to_vec(),
            agents,
            replay,
            ws: None,
            pool: pool::Pair::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Number of agents.
    pub fn num_agents(&self) -> usize {
        self.agents.len()
    }

    /// Observation size of each agent.
    pub fn obs_dims(&self) -> &[usize] {
        &self.obs_dims
    }

    /// The shared replay buffer.
    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// Whether the buffer holds enough transitions for updates to run.
    pub fn warmed_up(&self) -> bool {
        self.replay.len() >= self.config.warmup_len()
    }

    fn agent(&self, i: usize) -> Result<&Agent, LearnError> {
        self.agents.get(i).ok_or_else(|| {
            LearnError::Input(format!(
                "agent {i} does not exist; there are {} agents",
                self.agents.len()
            ))
        })
    }

    fn agent_mut(&mut self, i: usize) -> Result<&mut Agent, LearnError> {
        let n = self.agents.len();
        self.agents.get_mut(i).ok_or_else(|| {
            LearnError::Input(format!("agent {i} does not exist; there are {n} agents"))
        })
    }

    /// Agent `i`'s algorithm.
    pub fn algorithm(&self, i: usize) -> Result<Algorithm, LearnError> {
        Ok(self.agent(i)?.algorithm)
    }

    /// Size of agent `i`'s critic input: `obs_0..obs_N-1, act_0..act_N-1` (MADDPG) or `obs_i, act_i` (DDPG).
    pub fn critic_input_dim(&self, i: usize) -> Result<usize, LearnError> {
        Ok(self.rows(i, self.agent(i)?.algorithm).input())
    }

    fn rows(&self, i: usize, algorithm: Algorithm) -> Rows<'_> {
        Rows::new(&self.config, &self.obs_dims, algorithm, i)
    }

    /// Agent `i`'s policy (actor and head), e.g. to publish its weights.
    pub fn policy(&self, i: usize) -> Result<&Policy, LearnError> {
        Ok(&self.agent(i)?.actor)
    }

    /// One of agent `i`'s networks, for named tensors.
    pub fn network(&self, i: usize, kind: NetKind) -> Result<&Mlp, LearnError> {
        let a = self.agent(i)?;
        Ok(match kind {
            NetKind::Actor => &a.actor.net,
            NetKind::Critic => &a.critic,
            NetKind::TargetActor => &a.target_actor,
            NetKind::TargetCritic => &a.target_critic,
        })
    }

    /// One of agent `i`'s networks, mutable (sizes cannot change through it).
    pub fn network_mut(&mut self, i: usize, kind: NetKind) -> Result<&mut Mlp, LearnError> {
        let a = self.agent_mut(i)?;
        Ok(match kind {
            NetKind::Actor => &mut a.actor.net,
            NetKind::Critic => &mut a.critic,
            NetKind::TargetActor => &mut a.target_actor,
            NetKind::TargetCritic => &mut a.target_critic,
        })
    }

    /// Agent `i`'s actor and critic optimiser states.
    pub fn optimizers(&self, i: usize) -> Result<(&Adam, &Adam), LearnError> {
        let a = self.agent(i)?;
        Ok((&a.actor_opt, &a.critic_opt))
    }

    /// Action of agent `i` from its acting RNG stream.
    pub fn act(&mut self, i: usize, obs: &[f32], explore: bool) -> Result<Action, LearnError> {
        let a = self.agent_mut(i)?;
        a.actor.act(obs, explore, &mut a.act_rng)
    }

    /// Actions of agent `i` for a batch of observations (one per column).
    pub fn act_batch(
        &mut self,
        i: usize,
        obs: MatRef<'_>,
        explore: bool,
    ) -> Result<Vec<Action>, LearnError> {
        let a = self.agent_mut(i)?;
        a.actor.act_batch(obs, explore, &mut a.act_rng)
    }

    /// Stores one transition of all agents; `done` is the environment's
    /// terminal flag only (a time limit is not terminal).
    pub fn store(
        &mut self,
        obs: &[&[f32]],
        actions: &[Action],
        rewards: &[f32],
        next_obs: &[&[f32]],
        done: bool,
    ) -> Result<(), LearnError> {
        let want = self.config.critic_action;
        for (j, a) in actions.iter().enumerate() {
            if a.critic_action() != want || a.critic_input().is_none() {
                return Err(LearnError::Input(format!(
                    "action of agent {j} gives the critic {:?} (movement vector present: {}), but this learner's critic takes {want:?}",
                    a.critic_action(),
                    a.movement().is_some()
                )));
            }
        }
        let action = |j: usize| actions[j].critic_input().unwrap_or(&[]);
        replay::validate_transition(
            self.replay.layout(),
            obs,
            actions.len(),
            &action,
            rewards,
            next_obs,
        )?;
        self.replay.push_with(|layout, row| {
            replay::write_row(layout, row, obs, action, rewards, next_obs, done)
        });
        Ok(())
    }

    /// One update round if due: needs `batch_size * max_episode_len`
    /// transitions and `train_step % update_every == 0`, else `None`.
    pub fn update(&mut self, train_step: u64) -> Option<UpdateStats> {
        if !self.warmed_up() || !train_step.is_multiple_of(self.config.update_every) {
            return None;
        }
        if self.ws.is_none() {
            self.ws = Some(Box::new(self.build_workspace()));
        }
        let agents = (0..self.agents.len())
            .map(|i| self.update_agent(i))
            .collect();
        Some(UpdateStats { train_step, agents })
    }

    fn build_workspace(&self) -> Workspace {
        let b = self.config.batch_size;
        let a = self.config.critic_action.dim();
        let h = self.config.actor_head.output_dim();
        let max_in = (0..self.agents.len())
            .map(|i| self.rows(i, self.agents[i].algorithm).input())
            .max()
            .unwrap_or(0);
        let actors: Vec<&Mlp> = self
            .agents
            .iter()
            .flat_map(|g| [&g.actor.net, &g.target_actor])
            .collect();
        let critics: Vec<&Mlp> = self
            .agents
            .iter()
            .flat_map(|g| [&g.critic, &g.target_critic])
            .collect();
        let half = |(off, n): (usize, usize)| Half {
            off,
            len: n,
            x: vec![0.0; max_in * n],
            x_next: vec![0.0; max_in * n],
            rew: vec![0.0; n],
            done: vec![0.0; n],
            y: vec![0.0; n],
            noise: vec![0.0; h * n],
            probs: vec![0.0; h * n],
            d_act: vec![0.0; a * n],
            actor_ws: MlpWorkspace::for_nets(&actors, n),
            critic_ws: MlpWorkspace::for_nets(&critics, n),
            actor_grads: vec![0.0; actors.iter().map(|n| n.num_params()).max().unwrap_or(0)],
            critic_grads: vec![0.0; critics.iter().map(|n| n.num_params()).max().unwrap_or(0)],
            sums: HalfSums::default(),
        };
        Workspace {
            idx: vec![0; b],
            halves: halves(b).map(half),
        }
    }

    /// Agent `i`'s step. The batch columns are split in two fixed halves
    /// (`halves`); each phase runs on both, on two threads if configured,
    /// and the parameter gradients are summed (half 0 + half 1) before
    /// clipping and the single Adam step, so the thread count changes
    /// nothing but the speed.
    fn update_agent(&mut self, i: usize) -> AgentStats {
        let Self {
            config,
            obs_dims,
            agents,
            replay,
            ws,
            pool,
        } = self;
        let ws = ws
            .as_deref_mut()
            .expect("workspace is built before the first agent update");
        let b = config.batch_size;
        let rows = Rows::new(config, obs_dims, agents[i].algorithm, i);

        let rng = &mut agents[i].train_rng;
        for slot in ws.idx.iter_mut() {
            *slot = rng.random_range(0..replay.len() as u64) as usize;
        }
        let noise = NoisePlan {
            start: rng.get_word_pos(),
            batch: b,
            targets: (0..obs_dims.len())
                .filter(|&j| rows.obs(j).is_some() && rows.act(j).is_some())
                .count(),
            gumbel: config.actor_head == ActorHead::Gumbel,
        };
        let round = Round {
            config,
            obs_dims,
            replay,
            idx: &ws.idx,
            noise,
        };
        let [h0, h1] = &mut ws.halves;
        let threads = config.update_threads;

        {
            let agents: &[Agent] = agents;
            both(pool, threads, h0, h1, |h| critic_half(round, agents, h, i));
        }
        // Critic step, and at once the target critic's Polyak step (nothing
        // reads the target critic before the end of this agent's update).
        let agent = &mut agents[i];
        let np = agent.critic.num_params();
        sum_and_clip_tensors(
            &mut h0.critic_grads[..np],
            (h1.len > 0).then(|| &h1.critic_grads[..np]),
            agent.critic.tensor_ranges(),
            config.grad_clip,
        );
        agent.critic_opt.step_then_soft_update_unchecked(
            agent.critic.params_mut(),
            &h0.critic_grads[..np],
            agent.target_critic.params_mut(),
            config.tau,
        );

        {
            let agents: &[Agent] = agents;
            both(pool, threads, h0, h1, |h| actor_half(round, agents, h, i));
        }
        let agent = &mut agents[i];
        let npa = agent.actor.net.num_params();
        sum_and_clip_tensors(
            &mut h0.actor_grads[..npa],
            (h1.len > 0).then(|| &h1.actor_grads[..npa]),
            agent.actor.net.tensor_ranges(),
            config.grad_clip,
        );
        agent.actor_opt.step_then_soft_update_unchecked(
            agent.actor.net.params_mut(),
            &h0.actor_grads[..npa],
            agent.target_actor.params_mut(),
            config.tau,
        );
        agent.train_rng.set_word_pos(noise.end());

        let s = if h1.len > 0 {
            h0.sums + h1.sums
        } else {
            h0.sums
        };
        let nb = b as f64;
        let mean_y = s.y / nb;
        let out_dim = config.actor_head.output_dim();
        let p_loss =
            -s.actor_q / nb + f64::from(config.policy_reg) * s.logits2 / (out_dim as f64 * nb);
        AgentStats {
            q_loss: (s.sq_err / nb) as f32,
            p_loss: p_loss as f32,
            mean_q: (s.q / nb) as f32,
            mean_target_q: mean_y as f32,
            std_target_q: (s.y2 / nb - mean_y * mean_y).max(0.0).sqrt() as f32,
            mean_target_q_next: (s.q_next / nb) as f32,
            mean_reward: (s.reward / nb) as f32,
        }
    }

    fn from_state(st: StateOwned) -> Result<Self, LearnError> {
        let bad = |m: String| Err(LearnError::Checkpoint(m));
        if st.version != CHECKPOINT_VERSION {
            return bad(format!(
                "checkpoint format version {} is not the supported version {CHECKPOINT_VERSION}",
                st.version
            ));
        }
        st.config
            .validate()
            .map_err(|e| LearnError::Checkpoint(e.to_string()))?;
        if st.agents.len() != st.obs_dims.len() {
            return bad(format!(
                "{} agents but {} observation sizes",
                st.agents.len(),
                st.obs_dims.len()
            ));
        }
        let algorithms: Vec<Algorithm> = st.agents.iter().map(|a| a.algorithm).collect();
        // A fresh learner gives the expected shapes and the empty replay buffer.
        let mut fresh = Maddpg::new(&st.obs_dims, &algorithms, st.config.clone(), 0)
            .map_err(|e| LearnError::Checkpoint(e.to_string()))?;
        for (i, (got, want)) in st.agents.iter().zip(&fresh.agents).enumerate() {
            let nets = [
                ("actor", &got.actor.net, &want.actor.net),
                ("target actor", &got.target_actor, &want.target_actor),
                ("critic", &got.critic, &want.critic),
                ("target critic", &got.target_critic, &want.target_critic),
            ];
            for (name, g, w) in nets {
                if g.sizes() != w.sizes() {
                    return bad(format!(
                        "agent {i}'s {name} has sizes {:?}, the config and observation sizes need {:?}",
                        g.sizes(),
                        w.sizes()
                    ));
                }
            }
            if got.actor.head != st.config.actor_head
                || got.actor.critic_action != st.config.critic_action
            {
                return bad(format!(
                    "agent {i}'s policy head or critic action disagrees with the config"
                ));
            }
            for (name, opt, net) in [
                ("actor", &got.actor_opt, &got.actor.net),
                ("critic", &got.critic_opt, &got.critic),
            ] {
                if opt.len() != net.num_params() {
                    return bad(format!(
                        "agent {i}'s {name} optimiser has {} moments for {} parameters",
                        opt.len(),
                        net.num_params()
                    ));
                }
                if opt.m().iter().chain(opt.v()).any(|v| !v.is_finite())
                    || opt.v().iter().any(|&v| v < 0.0)
                {
                    return bad(format!(
                        "agent {i}'s {name} optimiser moments are not finite or negative"
                    ));
                }
            }
        }
        fresh.agents = st.agents;
        let adam = fresh.config.adam();
        for a in &mut fresh.agents {
            a.actor_opt.set_config(adam);
            a.critic_opt.set_config(adam);
        }
        Ok(fresh)
    }
}

/// Runs `f` on both halves: at once on two threads if `threads` is 2,
/// else one after the other; an empty half (batch of 1) is skipped.
fn both(
    pool: &mut pool::Pair,
    threads: usize,
    h0: &mut Half,
    h1: &mut Half,
    f: impl Fn(&mut Half) + Sync,
) {
    if h1.len == 0 {
        f(h0);
    } else if threads >= 2 {
        pool.join(|| f(h0), || f(h1));
    } else {
        f(h0);
        f(h1);
    }
}

/// One half of agent `i`'s critic phase: gather its columns, target
/// actions (each target actor's Gumbel sample), `y`, and the critic loss's
/// parameter gradient for these columns.
fn critic_half(r: Round<'_>, agents: &[Agent], h: &mut Half, i: usize) {
    let Round {
        config,
        obs_dims,
        replay,
        ..
    } = r;
    let (b, n, off) = (config.batch_size, h.len, h.off);
    let a = config.critic_action.dim();
    let head = config.actor_head;
    let agent = &agents[i];
    let rows = Rows::new(config, obs_dims, agent.algorithm, i);
    let cin = rows.input();
    let lay = replay.layout();
    let range = |f| lay.range(f).expect("fields of existing agents");
    let idx = &r.idx[off..off + n];
    let x = &mut h.x[..cin * n];
    let xn = &mut h.x_next[..cin * n];
    // (row range, first row in the column) of each part of x and x_next.
    let (x_parts, xn_part) = match rows.algorithm {
        Algorithm::Maddpg => (
            [(range(Field::CriticInput), 0), (0..0, 0)],
            range(Field::AllNextObs),
        ),
        Algorithm::Ddpg => (
            [
                (range(Field::Obs(i)), 0),
                (range(Field::Act(i)), obs_dims[i]),
            ],
            range(Field::NextObs(i)),
        ),
    };
    let (rew_at, done_at) = (range(Field::Reward(i)).start, range(Field::Done).start);
    let (rew, done) = (&mut h.rew[..n], &mut h.done[..n]);
    // One pass over the sampled rows, each row read once for all its parts.
    replay.for_rows_unchecked(idx, |j, row| {
        let col = &mut x[j * cin..(j + 1) * cin];
        for (r, at) in &x_parts {
            col[*at..*at + r.len()].copy_from_slice(&row[r.clone()]);
        }
        xn[j * cin..j * cin + xn_part.len()].copy_from_slice(&row[xn_part.clone()]);
        rew[j] = row[rew_at];
        done[j] = row[done_at];
    });

    // Target actions: every target actor's *sample*, as the original's target_act.
    let mut rng = agent.train_rng.clone();
    let mut k = 0;
    for (j, other) in agents.iter().enumerate() {
        let (Some(or), Some(ar)) = (rows.obs(j), rows.act(j)) else {
            continue;
        };
        let input = MatRef::from_parts(&xn[or..], obs_dims[j], n, cin);
        other.target_actor.forward_unchecked(input, &mut h.actor_ws);
        let dst = MatMut::from_parts(&mut xn[ar..], a, n, cin);
        let out = h.actor_ws.output();
        match head {
            ActorHead::Gumbel => {
                rng.set_word_pos(r.noise.target(k, off));
                gumbel::fill_noise(&mut h.noise[..MOVEMENT_DIM * n], &mut rng);
                gumbel::sample_batch(out, &h.noise, &mut h.probs, dst);
            }
            ActorHead::Tanh { .. } => tanh_head::forward_batch(out, &mut h.probs, dst),
        }
        k += 1;
    }

    agent
        .target_critic
        .forward_unchecked(MatRef::from_parts(xn, cin, n, cin), &mut h.critic_ws);
    let q_next = h.critic_ws.output().data();
    let mut s = HalfSums::default();
    for (((y_out, &r), &d), &qn) in h.y.iter_mut().zip(&h.rew).zip(&h.done).zip(q_next) {
        let y = r + config.gamma * (1.0 - d) * qn;
        *y_out = y;
        s.q_next += f64::from(qn);
        s.reward += f64::from(r);
        s.y += f64::from(y);
        s.y2 += f64::from(y) * f64::from(y);
    }

    let np = agent.critic.num_params();
    (s.sq_err, s.q) = critic_loss_and_grads(
        &agent.critic,
        MatRef::from_parts(x, cin, n, cin),
        &h.y,
        b,
        &mut h.critic_ws,
        &mut h.critic_grads[..np],
    );
    h.sums = s;
}

/// One half of agent `i`'s actor phase: the actor loss's parameter
/// gradient for these columns, through the just-updated critic, with the
/// half's part of the fresh Gumbel noise.
fn actor_half(r: Round<'_>, agents: &[Agent], h: &mut Half, i: usize) {
    let Round {
        config, obs_dims, ..
    } = r;
    let (n, off) = (h.len, h.off);
    let a = config.critic_action.dim();
    let head = config.actor_head;
    let agent = &agents[i];
    let rows = Rows::new(config, obs_dims, agent.algorithm, i);
    let cin = rows.input();
    if head == ActorHead::Gumbel {
        let mut rng = agent.train_rng.clone();
        rng.set_word_pos(r.noise.actor(off));
        gumbel::fill_noise(&mut h.noise[..MOVEMENT_DIM * n], &mut rng);
    }
    let npa = agent.actor.net.num_params();
    (h.sums.actor_q, h.sums.logits2) = actor_loss_and_grads(
        ActorPass {
            head,
            policy_reg: config.policy_reg,
            actor: &agent.actor.net,
            critic: &agent.critic,
            cin,
            obs_row: rows.obs(i).expect("own observation"),
            act_row: rows.act(i).expect("own action"),
            act_dim: a,
            batch: config.batch_size,
        },
        &mut h.x[..cin * n],
        &h.noise,
        &mut h.probs,
        &mut h.d_act,
        &mut h.actor_ws,
        &mut h.critic_ws,
        &mut h.actor_grads[..npa],
    );
}

/// Critic loss `mean((Q - y)²)` over a batch of `batch` samples, evaluated
/// on the columns in `x` (the whole batch or a part of it): overwrites
/// `grads` with those columns' share of the parameter gradient and returns
/// their sums of `(Q - y)²` and of `Q`.
fn critic_loss_and_grads(
    critic: &Mlp,
    x: MatRef<'_>,
    y: &[f32],
    batch: usize,
    ws: &mut MlpWorkspace,
    grads: &mut [f32],
) -> (f64, f64) {
    critic.forward_unchecked(x, ws);
    let n = x.cols();
    let (q, mut dq) = ws.output_and_grad();
    let (mut loss, mut sum_q) = (0.0f64, 0.0f64);
    let scale = 2.0 / batch as f32;
    let dq = dq.data_mut();
    for j in 0..n {
        let qj = q.get(0, j);
        let e = qj - y[j];
        loss += f64::from(e) * f64::from(e);
        sum_q += f64::from(qj);
        dq[j] = scale * e;
    }
    critic.backward_unchecked(x, ws, Some(grads), None);
    (loss, sum_q)
}

/// The networks and rows of one actor-loss evaluation.
#[derive(Clone, Copy)]
struct ActorPass<'a> {
    head: ActorHead,
    policy_reg: f32,
    actor: &'a Mlp,
    critic: &'a Mlp,
    cin: usize,
    obs_row: usize,
    act_row: usize,
    act_dim: usize,
    /// Samples the loss's means are over (the columns given may be part of them).
    batch: usize,
}

/// Actor loss `-mean(Q(o, a | a_i = head(actor(o_i), noise))) + reg mean(out²)`
/// over `p.batch` samples, evaluated on the columns of `x` (the critic input,
/// cin x n, holding replay actions; agent i's action rows are overwritten).
/// Overwrites `grads` with those columns' share of the actor's parameter
/// gradient and returns their sums of `Q` and of `out²`.
#[allow(clippy::too_many_arguments)]
fn actor_loss_and_grads(
    p: ActorPass<'_>,
    x: &mut [f32],
    noise: &[f32],
    probs: &mut [f32],
    d_act: &mut [f32],
    actor_ws: &mut MlpWorkspace,
    critic_ws: &mut MlpWorkspace,
    grads: &mut [f32],
) -> (f64, f64) {
    let cin = p.cin;
    let n = x.len() / cin;
    let d = p.actor.input_dim();
    let a = p.act_dim;
    p.actor
        .forward_unchecked(MatRef::from_parts(&x[p.obs_row..], d, n, cin), actor_ws);
    {
        let out = actor_ws.output();
        let dst = MatMut::from_parts(&mut x[p.act_row..], a, n, cin);
        match p.head {
            ActorHead::Gumbel => gumbel::sample_batch(out, noise, probs, dst),
            ActorHead::Tanh { .. } => tanh_head::forward_batch(out, probs, dst),
        }
    }
    let xm = MatRef::from_parts(x, cin, n, cin);
    p.critic.forward_unchecked(xm, critic_ws);
    let sum_q: f64 = critic_ws
        .output()
        .data()
        .iter()
        .map(|&q| f64::from(q))
        .sum();
    let sum_z2: f64 = actor_ws
        .output()
        .data()
        .iter()
        .map(|&z| f64::from(z) * f64::from(z))
        .sum();

    critic_ws
        .output_grad_mut()
        .data_mut()
        .fill(-1.0 / p.batch as f32);
    let d_act = &mut d_act[..a * n];
    p.critic.backward_unchecked(
        xm,
        critic_ws,
        None,
        Some((p.act_row, MatMut::from_parts(d_act, a, n, a))),
    );
    {
        let (z, dz) = actor_ws.output_and_grad();
        let da = MatRef::from_parts(d_act, a, n, a);
        match p.head {
            ActorHead::Gumbel => gumbel::backward_batch(z, probs, da, p.policy_reg, p.batch, dz),
            ActorHead::Tanh { .. } => {
                tanh_head::backward_batch(z, probs, da, p.policy_reg, p.batch, dz)
            }
        }
    }
    p.actor.backward_unchecked(
        MatRef::from_parts(&x[p.obs_row..], d, n, cin),
        actor_ws,
        Some(grads),
        None,
    );
    (sum_q, sum_z2)
}

#[derive(Serialize)]
struct StateRef<'a> {
    version: u32,
    config: &'a Config,
    obs_dims: &'a [usize],
    agents: &'a [Agent],
}

#[derive(Deserialize)]
struct StateOwned {
    version: u32,
    config: Config,
    obs_dims: Vec<usize>,
    agents: Vec<Agent>,
}

/// Checkpoints hold the config, every network, Adam state and RNG stream;
/// not the replay buffer, which refills (and warms up again) after loading.
impl Serialize for Maddpg {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        StateRef {
            version: CHECKPOINT_VERSION,
            config: &self.config,
            obs_dims: &self.obs_dims,
            agents: &self.agents,
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for Maddpg {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let st = StateOwned::deserialize(d)?;
        Maddpg::from_state(st).map_err(serde::de::Error::custom)
    }
}

/// The second core for an update round: one persistent helper thread that
/// runs one closure while the caller runs another, as `rayon::join` does.
mod pool {
    use std::fmt;
    use std::panic::{self, AssertUnwindSafe};
    use std::sync::atomic::{AtomicU32, Ordering};
    use std::sync::{Arc, Mutex, PoisonError};
    use std::thread::{self, JoinHandle, Thread};
    use std::time::{Duration, Instant};

    /// How long a waiting thread spins before it sleeps: longer than the
    /// serial steps between two phases of a round (gradient sum, Adam, soft
    /// updates), far shorter than the environment steps between two rounds.
    const SPIN: Duration = Duration::from_micros(100);

    const IDLE: u32 = 0;
    const POSTED: u32 = 1;
    const DONE: u32 = 2;
    const EXIT: u32 = 3;

    /// A posted closure, its lifetime erased, and the thread to wake when it is done.
    struct Job {
        run: *mut (dyn FnMut() + Send + 'static),
        caller: Thread,
    }

    // SAFETY: the closure is `Send` (the bound is part of the pointee type),
    // and the pointer is dereferenced only by the helper, only while the
    // `join` that posted it is waiting for it (see `join`).
    unsafe impl Send for Job {}

    struct Shared {
        state: AtomicU32,
        job: Mutex<Option<Job>>,
    }

    struct Worker {
        shared: Arc<Shared>,
        thread: Thread,
        handle: Option<JoinHandle<()>>,
    }

    impl Drop for Worker {
        fn drop(&mut self) {
            // Only `join` posts, and it returns after DONE: the helper is idle here.
            self.shared.state.store(EXIT, Ordering::Release);
            self.thread.unpark();
            if let Some(h) = self.handle.take() {
                let _ = h.join();
            }
        }
    }

    #[derive(Default)]
    enum State {
        #[default]
        NotStarted,
        Running(Worker),
        /// The helper could not be spawned: `join` runs both closures itself.
        Unavailable,
    }

    /// The calling thread plus one helper thread, started at the first
    /// `join` and ended when this is dropped. A clone starts its own.
    #[derive(Default)]
    pub(super) struct Pair {
        state: State,
    }

    impl Clone for Pair {
        fn clone(&self) -> Self {
            Self::default()
        }
    }

    impl fmt::Debug for Pair {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.debug_struct("Pair")
                .field("running", &matches!(self.state, State::Running(_)))
                .finish()
        }
    }

    /// Waits until `state` is no longer `busy`: spins for `SPIN`, then
    /// parks. With `helper`, panics if that thread has ended (it never
    /// does while a job is posted: jobs catch their panics).
    fn wait(state: &AtomicU32, busy: impl Fn(u32) -> bool, helper: Option<&JoinHandle<()>>) -> u32 {
        let t0 = Instant::now();
        loop {
            for _ in 0..64 {
                let s = state.load(Ordering::Acquire);
                if !busy(s) {
                    return s;
                }
                std::hint::spin_loop();
            }
            if t0.elapsed() >= SPIN {
                match helper {
                    Some(h) => {
                        assert!(!h.is_finished(), "the update helper thread ended");
                        thread::park_timeout(Duration::from_millis(10));
                    }
                    None => thread::park(),
                }
            }
        }
    }

    fn work(shared: &Shared) {
        loop {
            if wait(&shared.state, |s| s == IDLE || s == DONE, None) == EXIT {
                return;
            }
            let job = shared
                .job
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .take()
                .expect("a posted job");
            // SAFETY: `join` posted a pointer to its live closure and does
            // not return or unwind before it sees DONE, stored only below,
            // after the call. The closure catches its own panics.
            unsafe { (*job.run)() };
            shared.state.store(DONE, Ordering::Release);
            job.caller.unpark();
        }
    }

    impl Pair {
        fn worker(&mut self) -> Option<&Worker> {
            if matches!(self.state, State::NotStarted) {
                let shared = Arc::new(Shared {
                    state: AtomicU32::new(IDLE),
                    job: Mutex::new(None),
                });
                let theirs = Arc::clone(&shared);
                self.state = match thread::Builder::new()
                    .name("maddpg-update".into())
                    .spawn(move || work(&theirs))
                {
                    Ok(handle) => State::Running(Worker {
                        shared,
                        thread: handle.thread().clone(),
                        handle: Some(handle),
                    }),
                    Err(_) => State::Unavailable,
                };
            }
            match &self.state {
                State::Running(w) => Some(w),
                _ => None,
            }
        }

        /// Runs `a` on this thread and `b` on the helper at the same time;
        /// returns when both are done, re-raising a panic of either.
        pub(super) fn join(&mut self, a: impl FnOnce(), b: impl FnOnce() + Send) {
            let Some(w) = self.worker() else {
                a();
                b();
                return;
            };
            let mut b = Some(b);
            let mut b_out = None;
            let mut run = || {
                if let Some(b) = b.take() {
                    b_out = Some(panic::catch_unwind(AssertUnwindSafe(b)));
                }
            };
            let run: *mut (dyn FnMut() + Send + '_) = &mut run;
            // SAFETY: only the lifetime changes. The helper calls `run`
            // only between POSTED and DONE, and this function waits for
            // DONE before `run` goes out of scope, also if `a` panics
            // (caught), and the helper cannot end without storing DONE
            // while a job is posted.
            let run: *mut (dyn FnMut() + Send + 'static) = unsafe { std::mem::transmute(run) };
            *w.shared.job.lock().unwrap_or_else(PoisonError::into_inner) = Some(Job {
                run,
                caller: thread::current(),
            });
            w.shared.state.store(POSTED, Ordering::Release);
            w.thread.unpark();
            let a_out = panic::catch_unwind(AssertUnwindSafe(a));
            wait(&w.shared.state, |s| s == POSTED, w.handle.as_ref());
            w.shared.state.store(IDLE, Ordering::Relaxed);
            if let Err(p) = a_out {
                panic::resume_unwind(p);
            }
            match b_out {
                Some(Ok(())) => {}
                Some(Err(p)) => panic::resume_unwind(p),
                None => unreachable!("the helper ran the job before DONE"),
            }
        }
    }
}

#[cfg(test)]
mod tests;
