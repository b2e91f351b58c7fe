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

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::LearnError;
use maddpg_nn::linalg::MatRef;
use maddpg_nn::mlp::Mlp;
use maddpg_nn::optim::{Adam, AdamConfig};
use maddpg_nn::replay::{self, Field, ReplayBuffer, TransitionLayout};
use maddpg_nn::tanh_head::CONTROL_DIM;
use maddpg_world::symmetry::MirrorObservation;

mod checkpoint;
mod config;
mod policy;
mod pool;
mod update;

pub use config::{ActorHead, Algorithm, Config, CriticAction, NetKind};
pub use policy::{Action, Policy};
use update::{Rows, Workspace};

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
    /// One entry per agent, in update order (all zero for a scripted agent, which is not updated).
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

/// The learner: every agent's actor, critic, targets, optimisers and RNG streams, and one shared replay buffer.
#[derive(Clone, Debug)]
pub struct Maddpg {
    config: Config,
    obs_dims: Vec<usize>,
    agents: Vec<Agent>,
    replay: ReplayBuffer,
    ws: Option<Box<Workspace>>,
    pool: pool::Pair,
    /// Set: each sampled transition is replayed under a symmetry of the game drawn for it.
    mirror: Option<MirrorObservation>,
}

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
        let scripted = algorithms.iter().filter(|a| !a.learns()).count();
        if scripted == algorithms.len() {
            return Err(LearnError::Config(
                "every agent is scripted, so there is nothing to learn; make at least one team maddpg or ddpg".into(),
            ));
        }
        if scripted > update::MAX_SCRIPTED {
            return Err(LearnError::Config(format!(
                "{scripted} scripted agents; at most {} are supported",
                update::MAX_SCRIPTED
            )));
        }
        if scripted > 0 && config.critic_action != CriticAction::Control {
            return Err(LearnError::Config(format!(
                "a scripted agent gives the critics its control, but critic_action is {:?}; use critic_action control",
                config.critic_action
            )));
        }
        let layout = TransitionLayout::new(obs_dims, config.critic_action.dim())?
            .with_next_actions(scripted);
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
            mirror: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Sets every network's Adam learning rate (a schedule's value), keeping the moments.
    pub fn set_lr(&mut self, lr: f32) -> Result<(), LearnError> {
        let adam = AdamConfig {
            lr,
            ..self.config.adam()
        };
        adam.validate()?;
        self.config.lr = lr;
        for a in &mut self.agents {
            a.actor_opt.set_config(adam);
            a.critic_opt.set_config(adam);
        }
        Ok(())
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
    /// terminal flag only (a time limit is not terminal). A learner with
    /// scripted agents needs [`Maddpg::store_with_scripted`].
    pub fn store(
        &mut self,
        obs: &[&[f32]],
        actions: &[Action],
        rewards: &[f32],
        next_obs: &[&[f32]],
        done: bool,
    ) -> Result<(), LearnError> {
        self.store_with_scripted(obs, actions, rewards, next_obs, done, &[])
    }

    /// Whether agent `i` plays a fixed script rather than learning.
    pub fn is_scripted(&self, i: usize) -> Result<bool, LearnError> {
        Ok(!self.agent(i)?.algorithm.learns())
    }

    /// Starts every learning agent from `from`'s networks and optimiser moments (a warm
    /// start: a curriculum's earlier stage); the optimisers' settings, the replay, the RNG
    /// streams and the step count stay this learner's own. Refused where an agent's networks differ in shape.
    pub fn warm_start_from(&mut self, from: &Maddpg) -> Result<(), LearnError> {
        let head = |m: &Maddpg| std::mem::discriminant(&m.config.actor_head);
        if from.agents.len() != self.agents.len() || head(from) != head(self) {
            return Err(LearnError::Config(format!(
                "the warm start holds {} agents with the {:?} actor head, this run {} with {:?}; start from a run of the same game and actor_head",
                from.agents.len(),
                from.config.actor_head,
                self.agents.len(),
                self.config.actor_head
            )));
        }
        for (i, (to, src)) in self.agents.iter_mut().zip(&from.agents).enumerate() {
            if !to.algorithm.learns() {
                continue;
            }
            if !src.algorithm.learns() {
                return Err(LearnError::Config(format!(
                    "agent {i} played its script in the warm start's run, so its networks never trained; start from a run in which it learned"
                )));
            }
            let shapes = |a: &Agent| (a.actor.net.sizes().to_vec(), a.critic.sizes().to_vec());
            if shapes(to) != shapes(src) {
                return Err(LearnError::Config(format!(
                    "agent {i}: the warm start's actor and critic have layers {:?}, this run's {:?}; use the same hidden sizes and, for the critic, the same policy (maddpg or ddpg) as the run started from",
                    shapes(src),
                    shapes(to)
                )));
            }
            to.actor.net = src.actor.net.clone();
            to.target_actor = src.target_actor.clone();
            to.critic = src.critic.clone();
            to.target_critic = src.target_critic.clone();
            // The moments carry over; the learning rate and betas stay this run's.
            for (opt, from) in [
                (&mut to.actor_opt, &src.actor_opt),
                (&mut to.critic_opt, &src.critic_opt),
            ] {
                let own = *opt.config();
                *opt = from.clone();
                opt.set_config(own);
            }
        }
        Ok(())
    }

    /// [`Maddpg::store`], with the control each scripted agent (in id order) takes at
    /// `next_obs`, which the learners' critic targets use.
    pub fn store_with_scripted(
        &mut self,
        obs: &[&[f32]],
        actions: &[Action],
        rewards: &[f32],
        next_obs: &[&[f32]],
        done: bool,
        next_scripted: &[[f32; CONTROL_DIM]],
    ) -> Result<(), LearnError> {
        let want_next = self.replay.layout().next_actions();
        if next_scripted.len() != want_next {
            return Err(LearnError::Input(format!(
                "got next controls of {} scripted agents, but this learner has {want_next}",
                next_scripted.len()
            )));
        }
        if let Some((k, u)) = next_scripted
            .iter()
            .enumerate()
            .find(|(_, u)| !u.iter().all(|v| v.is_finite()))
        {
            return Err(LearnError::Input(format!(
                "next control {u:?} of scripted agent {k} is not finite"
            )));
        }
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
            replay::write_row(layout, row, obs, action, rewards, next_obs, done);
            for (k, u) in next_scripted.iter().enumerate() {
                let r = layout
                    .range(Field::NextAct(k))
                    .expect("the layout holds one next action per scripted agent");
                row[r].copy_from_slice(u);
            }
        });
        Ok(())
    }

    /// Replays every sampled transition under one of the game's symmetries, drawn per
    /// sample from the agent's training stream: the observations (`mirror` moves each
    /// agent's), the controls, the next observations and a scripted agent's next control
    /// all move together, and the rewards stay. Since the game is the same under each
    /// symmetry, one experience teaches all of them. `None` replays as stored (the
    /// original). Needs the control as the critic's action.
    pub fn replay_mirrored(&mut self, mirror: Option<MirrorObservation>) -> Result<(), LearnError> {
        if mirror.is_some() && self.config.critic_action != CriticAction::Control {
            return Err(LearnError::Config(
                "mirrored replay moves the critic's action as a planar control; use critic_action control".into(),
            ));
        }
        self.mirror = mirror;
        Ok(())
    }

    /// Whether transitions are replayed under the game's symmetries.
    pub fn replays_mirrored(&self) -> bool {
        self.mirror.is_some()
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
            .map(|i| {
                if self.agents[i].algorithm.learns() {
                    self.update_agent(i)
                } else {
                    AgentStats::default()
                }
            })
            .collect();
        Some(UpdateStats { train_step, agents })
    }
}

#[cfg(test)]
mod tests;
