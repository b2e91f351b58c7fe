//! One update round: each agent's critic and actor phases on the batch's two halves.

use rand::Rng;

use maddpg_nn::gumbel::{self, MOVEMENT_DIM};
use maddpg_nn::linalg::{MatMut, MatRef};
use maddpg_nn::mlp::{Mlp, MlpWorkspace};
use maddpg_nn::optim::sum_and_clip_tensors;
use maddpg_nn::replay::{Field, ReplayBuffer};
use maddpg_nn::tanh_head::{self};
use maddpg_world::symmetry::{MirrorObservation, Symmetry};

use super::*;

/// Where agent `agent`'s critic input puts each agent's observation and action.
#[derive(Clone, Copy)]
pub(super) struct Rows<'a> {
    pub(super) algorithm: Algorithm,
    pub(super) obs_dims: &'a [usize],
    pub(super) act_dim: usize,
    pub(super) agent: usize,
}

impl<'a> Rows<'a> {
    /// The layout of agent `agent`'s critic input under `config`.
    pub(super) fn new(
        config: &Config,
        obs_dims: &'a [usize],
        algorithm: Algorithm,
        agent: usize,
    ) -> Self {
        Rows {
            algorithm,
            obs_dims,
            act_dim: config.critic_action.dim(),
            agent,
        }
    }

    pub(super) fn obs_total(&self) -> usize {
        self.obs_dims.iter().sum()
    }

    pub(super) fn input(&self) -> usize {
        match self.algorithm {
            Algorithm::Maddpg | Algorithm::Scripted => {
                self.obs_total() + self.obs_dims.len() * self.act_dim
            }
            Algorithm::Ddpg => self.obs_dims[self.agent] + self.act_dim,
        }
    }

    pub(super) fn obs(&self, j: usize) -> Option<usize> {
        match self.algorithm {
            Algorithm::Maddpg | Algorithm::Scripted => Some(self.obs_dims[..j].iter().sum()),
            Algorithm::Ddpg => (j == self.agent).then_some(0),
        }
    }

    pub(super) fn act(&self, j: usize) -> Option<usize> {
        match self.algorithm {
            Algorithm::Maddpg | Algorithm::Scripted => Some(self.obs_total() + j * self.act_dim),
            Algorithm::Ddpg => (j == self.agent).then_some(self.obs_dims[self.agent]),
        }
    }
}

/// Most agents playing a fixed policy in one learner (more is refused at its start).
pub(super) const MAX_SCRIPTED: usize = 8;

/// The two fixed parts of a batch of `b` columns: `(first column, count)`.
/// Always the same split, whatever the thread count, so results do not depend on it.
pub(super) fn halves(b: usize) -> [(usize, usize); 2] {
    let n0 = b.div_ceil(2);
    [(0, n0), (n0, b - n0)]
}

/// Partial sums of one half of the batch; a statistic is the sum of both
/// halves' values (half 0 + half 1) over the full batch size.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct HalfSums {
    pub(super) q_next: f64,
    pub(super) reward: f64,
    pub(super) y: f64,
    pub(super) y2: f64,
    pub(super) sq_err: f64,
    pub(super) q: f64,
    pub(super) actor_q: f64,
    pub(super) logits2: f64,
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
pub(super) struct Half {
    /// First batch column of this half.
    pub(super) off: usize,
    /// Columns in this half (0 only for a batch of 1).
    pub(super) len: usize,
    pub(super) x: Vec<f32>,
    pub(super) x_next: Vec<f32>,
    pub(super) rew: Vec<f32>,
    pub(super) done: Vec<f32>,
    pub(super) y: Vec<f32>,
    pub(super) noise: Vec<f32>,
    pub(super) probs: Vec<f32>,
    pub(super) d_act: Vec<f32>,
    pub(super) actor_ws: MlpWorkspace,
    pub(super) critic_ws: MlpWorkspace,
    pub(super) actor_grads: Vec<f32>,
    pub(super) critic_grads: Vec<f32>,
    pub(super) sums: HalfSums,
}

/// Everything the update loop writes, allocated once per batch size.
#[derive(Clone, Debug)]
pub(super) struct Workspace {
    pub(super) idx: Vec<usize>,
    /// Per batch column, the symmetry it is replayed under (mirrored replay only).
    pub(super) symmetry: Vec<u8>,
    pub(super) halves: [Half; 2],
}

/// Where in agent `i`'s training stream each Gumbel noise block of one
/// update lies, so each half draws its own columns' noise: the values are
/// those of one sequential pass over the whole batch.
#[derive(Clone, Copy, Debug)]
pub(super) struct NoisePlan {
    /// Stream position (32-bit words) right after the index draws.
    pub(super) start: u128,
    pub(super) batch: usize,
    /// Target actors whose actions this agent's critic sees.
    pub(super) targets: usize,
    pub(super) gumbel: bool,
}

impl NoisePlan {
    /// Position of target actor `k`'s noise for batch column `col`.
    pub(super) fn target(&self, k: usize, col: usize) -> u128 {
        self.start + (MOVEMENT_DIM * (k * self.batch + col)) as u128
    }

    /// Position of the actor loss's fresh noise for batch column `col`.
    pub(super) fn actor(&self, col: usize) -> u128 {
        self.target(self.targets, col)
    }

    /// Position after this update's draws.
    pub(super) fn end(&self) -> u128 {
        if self.gumbel {
            self.actor(self.batch)
        } else {
            self.start
        }
    }
}

/// What both halves of one agent's update read.
#[derive(Clone, Copy)]
pub(super) struct Round<'a> {
    pub(super) config: &'a Config,
    pub(super) obs_dims: &'a [usize],
    pub(super) replay: &'a ReplayBuffer,
    pub(super) idx: &'a [usize],
    /// With the game's mirror, each column's symmetry (see `Maddpg::replay_mirrored`).
    pub(super) mirror: Option<(MirrorObservation, &'a [u8])>,
    pub(super) noise: NoisePlan,
}

impl Maddpg {
    pub(super) fn build_workspace(&self) -> Workspace {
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
            symmetry: vec![0; b],
            halves: halves(b).map(half),
        }
    }

    /// Agent `i`'s step. The batch columns are split in two fixed halves
    /// (`halves`); each phase runs on both, on two threads if configured,
    /// and the parameter gradients are summed (half 0 + half 1) before
    /// clipping and the single Adam step, so the thread count changes
    /// nothing but the speed.
    pub(super) fn update_agent(&mut self, i: usize) -> AgentStats {
        let Self {
            config,
            obs_dims,
            agents,
            replay,
            ws,
            pool,
            mirror,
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
        // Drawn only when asked for, so the original's streams stay as they were.
        if mirror.is_some() {
            for s in ws.symmetry.iter_mut() {
                *s = rng.random_range(0..Symmetry::COUNT as u8);
            }
        }
        let noise = NoisePlan {
            start: rng.get_word_pos(),
            batch: b,
            targets: (0..obs_dims.len())
                .filter(|&j| {
                    agents[j].algorithm.learns() && rows.obs(j).is_some() && rows.act(j).is_some()
                })
                .count(),
            gumbel: config.actor_head == ActorHead::Gumbel,
        };
        let round = Round {
            config,
            obs_dims,
            replay,
            idx: &ws.idx,
            mirror: mirror.map(|m| (m, &ws.symmetry[..])),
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
}

/// Runs `f` on both halves: at once on two threads if `threads` is 2,
/// else one after the other; an empty half (batch of 1) is skipped.
pub(super) fn both(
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
pub(super) fn critic_half(r: Round<'_>, agents: &[Agent], h: &mut Half, i: usize) {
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
        Algorithm::Maddpg | Algorithm::Scripted => (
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
    // The scripted agents this critic sees: (stored next action, its rows in x_next). The
    // k-th scripted agent in id order stores the k-th next action.
    let mut scripted = [const { (0..0, 0) }; MAX_SCRIPTED];
    let mut n_scripted = 0;
    let scripted_ids = agents
        .iter()
        .enumerate()
        .filter(|(_, a)| !a.algorithm.learns());
    for (slot, (j, _)) in scripted_ids.enumerate() {
        if let Some(ar) = rows.act(j) {
            scripted[n_scripted] = (range(Field::NextAct(slot)), ar);
            n_scripted += 1;
        }
    }
    let scripted = &scripted[..n_scripted];
    // One pass over the sampled rows, each row read once for all its parts.
    replay.for_rows_unchecked(idx, |j, row| {
        let col = &mut x[j * cin..(j + 1) * cin];
        for (r, at) in &x_parts {
            col[*at..*at + r.len()].copy_from_slice(&row[r.clone()]);
        }
        let col_next = &mut xn[j * cin..(j + 1) * cin];
        col_next[..xn_part.len()].copy_from_slice(&row[xn_part.clone()]);
        for (r, at) in scripted {
            col_next[*at..*at + r.len()].copy_from_slice(&row[r.clone()]);
        }
        rew[j] = row[rew_at];
        done[j] = row[done_at];
    });
    if let Some((mirror, symmetry)) = r.mirror {
        for (c, &s) in symmetry[off..off + n].iter().enumerate() {
            let s = Symmetry::from_index(usize::from(s));
            let (col, col_next) = (
                &mut x[c * cin..(c + 1) * cin],
                &mut xn[c * cin..(c + 1) * cin],
            );
            for (j, &d) in obs_dims.iter().enumerate() {
                if let Some(o) = rows.obs(j) {
                    mirror(s, &mut col[o..o + d]);
                    mirror(s, &mut col_next[o..o + d]);
                }
                if let Some(at) = rows.act(j) {
                    s.apply_in_place(&mut col[at..at + a]);
                }
            }
            for (_, at) in scripted {
                s.apply_in_place(&mut col_next[*at..*at + a]);
            }
        }
    }

    // Target actions: every target actor's *sample*, as the original's target_act;
    // a scripted agent's came from the replay row above.
    let mut rng = agent.train_rng.clone();
    let mut k = 0;
    for (j, other) in agents.iter().enumerate() {
        let (true, Some(or), Some(ar)) = (other.algorithm.learns(), rows.obs(j), rows.act(j))
        else {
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
pub(super) fn actor_half(r: Round<'_>, agents: &[Agent], h: &mut Half, i: usize) {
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
pub(super) fn critic_loss_and_grads(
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
pub(super) struct ActorPass<'a> {
    pub(super) head: ActorHead,
    pub(super) policy_reg: f32,
    pub(super) actor: &'a Mlp,
    pub(super) critic: &'a Mlp,
    pub(super) cin: usize,
    pub(super) obs_row: usize,
    pub(super) act_row: usize,
    pub(super) act_dim: usize,
    /// Samples the loss's means are over (the columns given may be part of them).
    pub(super) batch: usize,
}

/// Actor loss `-mean(Q(o, a | a_i = head(actor(o_i), noise))) + reg mean(out²)`
/// over `p.batch` samples, evaluated on the columns of `x` (the critic input,
/// cin x n, holding replay actions; agent i's action rows are overwritten).
/// Overwrites `grads` with those columns' share of the actor's parameter
/// gradient and returns their sums of `Q` and of `out²`.
#[allow(clippy::too_many_arguments)]
pub(super) fn actor_loss_and_grads(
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
