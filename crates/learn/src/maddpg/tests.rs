use super::update::{ActorPass, NoisePlan, actor_loss_and_grads, critic_loss_and_grads, halves};
use super::*;
use maddpg_nn::gradcheck::{forward_f64, grad_close};
use maddpg_nn::gumbel::{self, MOVEMENT_DIM};
use maddpg_nn::linalg::MatMut;
use maddpg_nn::mlp::MlpWorkspace;
use maddpg_nn::optim::{AdamConfig, sum_and_clip_tensors};
use maddpg_nn::replay::Field;
use rand::Rng;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn rand_vec(r: &mut ChaCha8Rng, n: usize, scale: f32) -> Vec<f32> {
    (0..n).map(|_| r.random_range(-scale..scale)).collect()
}

/// A network with non-zero biases so bias gradients are checked at a generic point.
fn random_net(sizes: &[usize], r: &mut ChaCha8Rng) -> Mlp {
    let mut net = Mlp::new(sizes, r).unwrap();
    let ranges: Vec<_> = net.tensor_ranges().skip(1).step_by(2).collect();
    for rg in ranges {
        for v in &mut net.params_mut()[rg] {
            *v = r.random_range(-0.3..0.3);
        }
    }
    net
}

fn to64(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| f64::from(x)).collect()
}

fn softmax64(z: &[f64]) -> Vec<f64> {
    let m = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let e: Vec<f64> = z.iter().map(|v| (v - m).exp()).collect();
    let s: f64 = e.iter().sum();
    e.iter().map(|v| v / s).collect()
}

#[test]
fn critic_action_gradient_matches_finite_differences() {
    let mut r = rng(11);
    // Two MADDPG agents, obs 4 and 3, Control actions: input = 4 + 3 + 2 + 2.
    let rows = Rows {
        algorithm: Algorithm::Maddpg,
        obs_dims: &[4, 3],
        act_dim: 2,
        agent: 1,
    };
    let cin = rows.input();
    assert_eq!(cin, 11);
    let critic = random_net(&[cin, 8, 7, 1], &mut r);
    let n = 7;
    let x = rand_vec(&mut r, cin * n, 1.0);
    let xm = MatRef::dense(&x, cin, n).unwrap();
    let mut ws = MlpWorkspace::new(&critic, n);
    critic.forward(xm, &mut ws).unwrap();
    ws.output_grad_mut().data_mut().fill(1.0 / n as f32);
    let ar = rows.act(1).unwrap();
    assert_eq!(ar, 9);
    let mut g = vec![0.0; 2 * n];
    critic
        .backward(
            xm,
            &mut ws,
            None,
            Some((ar, MatMut::dense(&mut g, 2, n).unwrap())),
        )
        .unwrap();
    let p = to64(critic.params());
    let mean_q = |xs: &[f64]| -> f64 {
        (0..n)
            .map(|j| forward_f64(critic.sizes(), &p, &xs[j * cin..(j + 1) * cin])[0])
            .sum::<f64>()
            / n as f64
    };
    let x64 = to64(&x);
    for j in 0..n {
        for k in 0..2 {
            let mut xs = x64.clone();
            let h = 1e-6;
            xs[j * cin + ar + k] += h;
            let lp = mean_q(&xs);
            xs[j * cin + ar + k] -= 2.0 * h;
            let num = (lp - mean_q(&xs)) / (2.0 * h);
            assert!(
                grad_close(f64::from(g[j * 2 + k]), num),
                "sample {j} action {k}: {} vs {num}",
                g[j * 2 + k]
            );
        }
    }
}

struct ActorCase {
    head: ActorHead,
    critic_action: CriticAction,
}

/// The column ranges `(first, count)` a batch of `n` is evaluated in:
/// whole (`split == n`) or as two parts, as the update's two halves.
fn parts(n: usize, split: usize) -> Vec<(usize, usize)> {
    [(0, split), (split, n - split)]
        .into_iter()
        .filter(|&(_, len)| len > 0)
        .collect()
}

/// Runs the production actor-loss path with fixed noise and compares loss
/// and gradient with an f64 re-implementation differenced numerically.
/// The batch is evaluated in the parts of `parts(n, split)`, each with its
/// own workspaces, and the parts' gradients and sums are added in order, as
/// an update round does with its two halves. `with_reg = false` drops the
/// regulariser from the reference, which must then disagree: proof the
/// check would catch a missing term.
fn check_actor_path(case: &ActorCase, with_reg: bool, split: usize) -> Result<(), String> {
    let mut r = rng(21);
    let obs_dims = [4usize, 6];
    let a = case.critic_action.dim();
    let rows = Rows {
        algorithm: Algorithm::Maddpg,
        obs_dims: &obs_dims,
        act_dim: a,
        agent: 0,
    };
    let cin = rows.input();
    let h = case.head.output_dim();
    let actor = random_net(&[4, 8, 7, h], &mut r);
    let critic = random_net(&[cin, 8, 7, 1], &mut r);
    let n = 7;
    let x = rand_vec(&mut r, cin * n, 1.0);
    let mut noise = vec![0.0; MOVEMENT_DIM * n];
    gumbel::fill_noise(&mut noise, &mut r);
    let reg = 0.2f32;
    let pass = ActorPass {
        head: case.head,
        policy_reg: reg,
        actor: &actor,
        critic: &critic,
        cin,
        obs_row: rows.obs(0).unwrap(),
        act_row: rows.act(0).unwrap(),
        act_dim: a,
        batch: n,
    };
    let mut grads = vec![0.0; actor.num_params()];
    let (mut sum_q, mut sum_z2) = (0.0, 0.0);
    for (off, len) in parts(n, split) {
        let mut xw = x[off * cin..(off + len) * cin].to_vec();
        let mut probs = vec![0.0; h * len];
        let mut d_act = vec![0.0; a * len];
        let mut aws = MlpWorkspace::new(&actor, len);
        let mut cws = MlpWorkspace::new(&critic, len);
        let mut g = vec![0.0; actor.num_params()];
        let (q, z2) = actor_loss_and_grads(
            pass,
            &mut xw,
            &noise[MOVEMENT_DIM * off..],
            &mut probs,
            &mut d_act,
            &mut aws,
            &mut cws,
            &mut g,
        );
        sum_q += q;
        sum_z2 += z2;
        for (t, v) in grads.iter_mut().zip(&g) {
            *t += v;
        }
    }
    let loss = -sum_q / n as f64 + f64::from(reg) * sum_z2 / (h * n) as f64;

    let cp = to64(critic.params());
    let x64 = to64(&x);
    let g64 = to64(&noise);
    let (obs_row, act_row) = (pass.obs_row, pass.act_row);
    let reference = |theta: &[f64], reg_on: bool| -> f64 {
        let mut sum_q = 0.0;
        let mut sum_z2 = 0.0;
        for j in 0..n {
            let col = &x64[j * cin..(j + 1) * cin];
            let z = forward_f64(actor.sizes(), theta, &col[obs_row..obs_row + 4]);
            sum_z2 += z.iter().map(|v| v * v).sum::<f64>();
            let act: Vec<f64> = match case.head {
                ActorHead::Gumbel => {
                    let s: Vec<f64> = z
                        .iter()
                        .zip(&g64[j * 5..(j + 1) * 5])
                        .map(|(a, b)| a + b)
                        .collect();
                    let p = softmax64(&s);
                    match case.critic_action {
                        CriticAction::Control => vec![p[1] - p[2], p[3] - p[4]],
                        CriticAction::Movement => p,
                    }
                }
                ActorHead::Tanh { .. } => z.iter().map(|v| v.tanh()).collect(),
            };
            let mut xi = col.to_vec();
            xi[act_row..act_row + a].copy_from_slice(&act);
            sum_q += forward_f64(critic.sizes(), &cp, &xi)[0];
        }
        let reg_term = if reg_on {
            f64::from(reg) * sum_z2 / (h * n) as f64
        } else {
            0.0
        };
        -sum_q / n as f64 + reg_term
    };
    let theta = to64(actor.params());
    let want = reference(&theta, with_reg);
    if (loss - want).abs() > 1e-4 * (1.0 + want.abs()) {
        return Err(format!("loss {loss} vs reference {want}"));
    }
    for (i, &g) in grads.iter().enumerate() {
        let num = central_difference(|t| reference(t, with_reg), &theta, i);
        if !grad_close(f64::from(g), num) {
            return Err(format!("actor param {i}: analytic {g} numeric {num}"));
        }
    }
    Ok(())
}

#[test]
fn actor_path_through_gumbel_and_control_map_matches_finite_differences() {
    let case = ActorCase {
        head: ActorHead::Gumbel,
        critic_action: CriticAction::Control,
    };
    check_actor_path(&case, true, 7).unwrap();
    assert!(
        check_actor_path(&case, false, 7).is_err(),
        "the check must notice a missing regulariser"
    );
}

#[test]
fn actor_path_with_movement_critic_input_matches_finite_differences() {
    check_actor_path(
        &ActorCase {
            head: ActorHead::Gumbel,
            critic_action: CriticAction::Movement,
        },
        true,
        7,
    )
    .unwrap();
}

#[test]
fn actor_path_through_tanh_head_matches_finite_differences() {
    check_actor_path(
        &ActorCase {
            head: ActorHead::tanh(),
            critic_action: CriticAction::Control,
        },
        true,
        7,
    )
    .unwrap();
}

// The update's two-half evaluation: each half with its own workspaces and
// the batch's means, gradients summed half 0 + half 1, is the gradient of
// the whole batch's loss.
#[test]
fn actor_path_in_two_halves_matches_finite_differences() {
    for head in [ActorHead::Gumbel, ActorHead::tanh()] {
        let case = ActorCase {
            head,
            critic_action: CriticAction::Control,
        };
        for split in [4, 3, 1] {
            check_actor_path(&case, true, split).unwrap();
        }
        assert!(check_actor_path(&case, false, 4).is_err());
    }
}

#[test]
fn critic_loss_in_two_halves_matches_finite_differences() {
    let mut r = rng(31);
    let critic = random_net(&[5, 8, 7, 1], &mut r);
    let n = 9;
    let x = rand_vec(&mut r, 5 * n, 1.0);
    let y = rand_vec(&mut r, n, 1.0);
    let p = to64(critic.params());
    let x64 = to64(&x);
    let reference = |theta: &[f64]| -> (f64, f64) {
        let (mut sq, mut q) = (0.0, 0.0);
        for j in 0..n {
            let v = forward_f64(critic.sizes(), theta, &x64[j * 5..(j + 1) * 5])[0];
            sq += (v - f64::from(y[j])).powi(2);
            q += v;
        }
        (sq / n as f64, q / n as f64)
    };
    for split in [9, 5, 4, 1] {
        let mut grads = vec![0.0; critic.num_params()];
        let (mut sq, mut q) = (0.0, 0.0);
        for (off, len) in parts(n, split) {
            let mut ws = MlpWorkspace::new(&critic, len);
            let mut g = vec![0.0; critic.num_params()];
            let (s, t) = critic_loss_and_grads(
                &critic,
                MatRef::dense(&x[off * 5..(off + len) * 5], 5, len).unwrap(),
                &y[off..off + len],
                n,
                &mut ws,
                &mut g,
            );
            sq += s;
            q += t;
            for (acc, v) in grads.iter_mut().zip(&g) {
                *acc += v;
            }
        }
        let (want_loss, want_q) = reference(&p);
        assert!((sq / n as f64 - want_loss).abs() < 1e-5 * (1.0 + want_loss));
        assert!((q / n as f64 - want_q).abs() < 1e-5 * (1.0 + want_q.abs()));
        for (i, &g) in grads.iter().enumerate() {
            let num = central_difference(|t| reference(t).0, &p, i);
            assert!(
                grad_close(f64::from(g), num),
                "split {split}, param {i}: analytic {g} numeric {num}"
            );
        }
    }
}

fn small_config() -> Config {
    Config {
        batch_size: 16,
        max_episode_len: 2,
        update_every: 1,
        hidden: vec![8, 8],
        buffer_capacity: 1000,
        ..Config::default()
    }
}

/// The central difference of `f` in `theta[i]` (step 1e-6).
fn central_difference(f: impl Fn(&[f64]) -> f64, theta: &[f64], i: usize) -> f64 {
    let eps = 1e-6;
    let mut t = theta.to_vec();
    t[i] += eps;
    let lp = f(&t);
    t[i] -= 2.0 * eps;
    (lp - f(&t)) / (2.0 * eps)
}

/// A learner of [`small_config`] for agents with `dims` observations and `algorithms`.
fn small(dims: &[usize], algorithms: &[Algorithm], seed: u64) -> Maddpg {
    Maddpg::new(dims, algorithms, small_config(), seed).unwrap()
}

fn fill(m: &mut Maddpg, steps: usize, seed: u64) {
    let mut r = rng(seed);
    let dims = m.obs_dims().to_vec();
    for _ in 0..steps {
        let obs: Vec<Vec<f32>> = dims.iter().map(|&d| rand_vec(&mut r, d, 1.0)).collect();
        let next: Vec<Vec<f32>> = dims.iter().map(|&d| rand_vec(&mut r, d, 1.0)).collect();
        let acts: Vec<Action> = (0..dims.len())
            .map(|i| m.act(i, &obs[i], true).unwrap())
            .collect();
        let rew = rand_vec(&mut r, dims.len(), 1.0);
        let o: Vec<&[f32]> = obs.iter().map(|v| &v[..]).collect();
        let nx: Vec<&[f32]> = next.iter().map(|v| &v[..]).collect();
        m.store(&o, &acts, &rew, &nx, r.random_bool(0.1)).unwrap();
    }
}

#[test]
fn defaults_are_the_originals_numbers() {
    let c = Config::default();
    assert_eq!(
        (c.lr, c.gamma, c.tau, c.grad_clip, c.policy_reg),
        (1e-2, 0.95, 0.01, 0.5, 1e-3)
    );
    assert_eq!(
        (
            c.batch_size,
            c.buffer_capacity,
            c.update_every,
            c.max_episode_len
        ),
        (1024, 1_000_000, 100, 25)
    );
    assert_eq!(c.hidden, vec![64, 64]);
    assert_eq!(c.warmup_len(), 25_600);
    assert_eq!(
        (c.critic_action, c.actor_head),
        (CriticAction::Control, ActorHead::Gumbel)
    );
    // A partial config file fills the rest from the defaults.
    let p: Config =
        serde_json::from_str(r#"{"batch_size": 32, "actor_head": {"Tanh": {"noise_std": 0.2}}}"#)
            .unwrap();
    assert_eq!(p.batch_size, 32);
    assert_eq!(p.actor_head, ActorHead::Tanh { noise_std: 0.2 });
    assert_eq!(p.gamma, 0.95);
}

#[test]
fn bad_configs_are_rejected_with_reasons() {
    let e = Maddpg::new(
        &[4],
        &[Algorithm::Maddpg, Algorithm::Ddpg],
        Config::default(),
        0,
    )
    .unwrap_err();
    assert!(e.to_string().contains("one algorithm per agent"), "{e}");
    let c = Config {
        actor_head: ActorHead::tanh(),
        critic_action: CriticAction::Movement,
        ..Config::default()
    };
    assert!(Maddpg::new(&[4], &[Algorithm::Maddpg], c, 0).is_err());
    let c = Config {
        buffer_capacity: 100,
        ..Config::default()
    };
    let e = Maddpg::new(&[4], &[Algorithm::Maddpg], c, 0).unwrap_err();
    assert!(e.to_string().contains("exceeds buffer_capacity"), "{e}");
    let c = Config {
        gamma: 1.5,
        ..Config::default()
    };
    assert!(Maddpg::new(&[4], &[Algorithm::Maddpg], c, 0).is_err());
}

#[test]
fn critic_inputs_follow_algorithm() {
    let m = small(
        &[4, 6, 5],
        &[Algorithm::Maddpg, Algorithm::Ddpg, Algorithm::Maddpg],
        0,
    );
    assert_eq!(m.critic_input_dim(0).unwrap(), 15 + 3 * 2);
    assert_eq!(m.critic_input_dim(1).unwrap(), 6 + 2);
    assert_eq!(
        m.network(1, NetKind::Critic).unwrap().sizes(),
        &[8, 8, 8, 1]
    );
    assert_eq!(m.network(2, NetKind::Actor).unwrap().sizes(), &[5, 8, 8, 5]);
    assert!(m.network(3, NetKind::Actor).is_err());
    let rows = m.rows(2, Algorithm::Maddpg);
    assert_eq!(
        (rows.obs(2), rows.act(0), rows.act(2)),
        (Some(10), Some(15), Some(19))
    );
}

#[test]
fn update_is_gated_by_warmup_and_period() {
    let cfg = Config {
        update_every: 4,
        ..small_config()
    };
    let mut m = Maddpg::new(&[3, 2], &[Algorithm::Maddpg, Algorithm::Ddpg], cfg, 1).unwrap();
    fill(&mut m, 31, 0);
    assert!(!m.warmed_up());
    assert!(m.update(0).is_none());
    fill(&mut m, 1, 1);
    assert!(m.warmed_up());
    assert!(m.update(3).is_none());
    let before = m.network(0, NetKind::Critic).unwrap().clone();
    let stats = m.update(8).unwrap();
    assert_eq!(stats.agents.len(), 2);
    assert!(
        stats
            .agents
            .iter()
            .all(|s| s.q_loss.is_finite() && s.p_loss.is_finite())
    );
    assert_ne!(&before, m.network(0, NetKind::Critic).unwrap());
    assert_eq!(m.optimizers(1).unwrap().0.t(), 1);
}

#[test]
fn targets_move_by_exactly_one_polyak_step() {
    let mut m = small(&[3, 2], &[Algorithm::Maddpg, Algorithm::Maddpg], 2);
    fill(&mut m, 40, 0);
    let old: Vec<Mlp> = (0..2)
        .map(|i| m.network(i, NetKind::TargetActor).unwrap().clone())
        .collect();
    m.update(0).unwrap();
    for (i, old) in old.iter().enumerate() {
        let src = m.network(i, NetKind::Actor).unwrap().params();
        let tgt = m.network(i, NetKind::TargetActor).unwrap().params();
        for ((&o, &s), &t) in old.params().iter().zip(src).zip(tgt) {
            assert!((0.99 * o + 0.01 * s - t).abs() < 1e-6);
        }
    }
}

#[test]
fn fixed_seed_reproduces_exactly() {
    let run = |seed: u64| {
        let mut m = small(&[4, 3], &[Algorithm::Maddpg, Algorithm::Maddpg], seed);
        fill(&mut m, 40, 5);
        let mut last = None;
        for t in 0..3 {
            last = m.update(t);
        }
        (m.network(1, NetKind::Actor).unwrap().clone(), last.unwrap())
    };
    let (a, sa) = run(7);
    let (b, sb) = run(7);
    assert_eq!(a, b);
    assert_eq!(sa, sb);
    assert_ne!(a, run(8).0);
}

#[test]
fn checkpoint_round_trips_and_rejects_wrong_shapes() {
    let mut m = small(&[4, 3], &[Algorithm::Maddpg, Algorithm::Ddpg], 3);
    fill(&mut m, 40, 5);
    m.update(0).unwrap();
    let json = serde_json::to_string(&m).unwrap();
    let mut back: Maddpg = serde_json::from_str(&json).unwrap();
    for i in 0..2 {
        for k in [
            NetKind::Actor,
            NetKind::Critic,
            NetKind::TargetActor,
            NetKind::TargetCritic,
        ] {
            assert_eq!(m.network(i, k).unwrap(), back.network(i, k).unwrap());
        }
        assert_eq!(m.optimizers(i).unwrap(), back.optimizers(i).unwrap());
    }
    assert!(back.replay().is_empty());
    // The RNG streams continue where they were.
    let obs = [0.1f32, 0.2, 0.3, 0.4];
    for _ in 0..3 {
        assert_eq!(
            m.act(0, &obs, true).unwrap(),
            back.act(0, &obs, true).unwrap()
        );
    }
    // And training continues identically once both see the same data.
    let mut m2 = m.clone();
    m2.replay = ReplayBuffer::new(m.replay().layout().clone(), 1000).unwrap();
    fill(&mut m2, 40, 9);
    fill(&mut back, 40, 9);
    assert_eq!(m2.update(0), back.update(0));

    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    v["obs_dims"][0] = serde_json::json!(5);
    let e = serde_json::from_value::<Maddpg>(v).unwrap_err().to_string();
    assert!(
        e.contains("[4, 8, 8, 5]") && e.contains("[5, 8, 8, 5]"),
        "{e}"
    );
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    v["agents"][0]["critic"]["params"]
        .as_array_mut()
        .unwrap()
        .pop();
    assert!(serde_json::from_value::<Maddpg>(v).is_err());
}

#[test]
fn policy_serialises_and_loads_weights() {
    let m = small(&[4], &[Algorithm::Maddpg], 0);
    let p = m.policy(0).unwrap().clone();
    let json = serde_json::to_string(&p).unwrap();
    let mut q: Policy = serde_json::from_str(&json).unwrap();
    assert_eq!(p, q);
    let mut r = rng(0);
    let a = q.act(&[0.0, 1.0, 0.0, 1.0], false, &mut r).unwrap();
    let mv = a.movement().unwrap();
    assert!((mv.iter().sum::<f32>() - 1.0).abs() < 1e-6);
    assert_eq!(a.control(), gumbel::control(mv));
    assert_eq!(a.critic_input().unwrap(), &a.control());
    let e = q.act(&[0.0; 3], false, &mut r).unwrap_err();
    assert!(e.to_string().contains("takes 4"), "{e}");
    assert!(q.act(&[f32::NAN, 0.0, 0.0, 0.0], false, &mut r).is_err());
    let wrong = Mlp::zeros(&[5, 8, 8, 5]).unwrap();
    assert!(q.load_weights(&wrong).is_err());
    q.load_weights(&Mlp::zeros(&[4, 8, 8, 5]).unwrap()).unwrap();
    let a = q.act(&[0.0, 1.0, 0.0, 1.0], false, &mut r).unwrap();
    assert_eq!(a.movement().unwrap(), &[0.2; 5]);
    // Batched acting agrees with single acting.
    let obs = [0.1f32, 0.2, 0.3, 0.4, -0.1, -0.2, -0.3, -0.4];
    let batch = p
        .act_batch(MatRef::dense(&obs, 4, 2).unwrap(), false, &mut r)
        .unwrap();
    let mut p2 = p.clone();
    assert_eq!(batch[1], p2.act(&obs[4..], false, &mut r).unwrap());
}

#[test]
fn store_rejects_actions_of_the_wrong_kind() {
    let cfg = Config {
        critic_action: CriticAction::Movement,
        ..small_config()
    };
    let mut m = Maddpg::new(&[2], &[Algorithm::Maddpg], cfg, 0).unwrap();
    let e = m
        .store(
            &[&[0.0, 0.0]],
            &[Action::from_control([0.0, 0.0])],
            &[0.0],
            &[&[0.0, 0.0]],
            false,
        )
        .unwrap_err();
    assert!(e.to_string().contains("Movement"), "{e}");
    let good = Action::from_movement([0.2; 5], CriticAction::Movement);
    m.store(&[&[0.0, 0.0]], &[good], &[1.0], &[&[0.0, 0.0]], true)
        .unwrap();
    assert_eq!(m.replay().get(0, Field::Act(0)).unwrap(), &[0.2; 5]);
    assert_eq!(m.replay().get(0, Field::Done).unwrap(), &[1.0]);
}

/// One-step bandit (done every step, so y = r): reward peaks at control (0.5, -0.3).
fn bandit(head: ActorHead, steps: u64) -> (f32, f32, Maddpg) {
    let cfg = Config {
        batch_size: 64,
        max_episode_len: 1,
        update_every: 1,
        hidden: vec![32, 32],
        buffer_capacity: 5000,
        actor_head: head,
        ..Config::default()
    };
    let mut m = Maddpg::new(&[2], &[Algorithm::Maddpg], cfg, 4).unwrap();
    let obs = [1.0f32, -1.0];
    let reward = |u: [f32; 2]| -((u[0] - 0.5).powi(2) + (u[1] + 0.3).powi(2));
    let (mut early, mut late) = (0.0, 0.0);
    for t in 0..steps {
        let a = m.act(0, &obs, true).unwrap();
        let r = reward(a.control());
        if t < 100 {
            early += r / 100.0;
        }
        if t >= steps - 100 {
            late += r / 100.0;
        }
        m.store(&[&obs], &[a], &[r], &[&obs], true).unwrap();
        m.update(t);
    }
    (early, late, m)
}

/// The bandit trained `steps` times with `head` gains more than `gain` in mean reward and
/// then plays the best control, (0.5, -0.3), within `tol`.
fn assert_bandit_learns(head: ActorHead, steps: u64, gain: f32, tol: f32) {
    let (early, late, mut m) = bandit(head, steps);
    assert!(late > early + gain, "mean reward {early} -> {late}");
    let u = m.act(0, &[1.0, -1.0], false).unwrap().control();
    assert!(
        (u[0] - 0.5).abs() < tol && (u[1] + 0.3).abs() < tol,
        "{u:?}"
    );
}

#[test]
fn gumbel_bandit_learns() {
    assert_bandit_learns(ActorHead::Gumbel, 1500, 0.1, 0.25);
}

#[test]
fn tanh_bandit_learns() {
    assert_bandit_learns(ActorHead::tanh(), 1000, 0.0, 0.1);
}

#[test]
fn critic_fits_a_known_function() {
    let mut r = rng(6);
    let mut critic = Mlp::new(&[3, 32, 32, 1], &mut r).unwrap();
    let mut opt = Adam::new(AdamConfig::default(), critic.num_params());
    let n = 128;
    let mut ws = MlpWorkspace::new(&critic, n);
    let mut grads = vec![0.0; critic.num_params()];
    let target = |x: &[f32]| (2.0 * x[0]).sin() + x[1] * x[2];
    let mut first = None;
    let mut last = 0.0;
    for _ in 0..600 {
        let x = rand_vec(&mut r, 3 * n, 1.0);
        let y: Vec<f32> = x.chunks(3).map(target).collect();
        let (sq, _) = critic_loss_and_grads(
            &critic,
            MatRef::dense(&x, 3, n).unwrap(),
            &y,
            n,
            &mut ws,
            &mut grads,
        );
        let loss = sq / n as f64;
        sum_and_clip_tensors(&mut grads, None, critic.tensor_ranges(), 0.5);
        opt.step(critic.params_mut(), &grads).unwrap();
        first.get_or_insert(loss);
        last = loss;
    }
    let first = first.unwrap();
    assert!(last < first / 10.0 && last < 0.02, "loss {first} -> {last}");
}

/// Learner state after a few rounds: every network, optimiser and stream
/// (the checkpoint, less the thread count), and the stats.
fn trained(
    cfg: Config,
    algorithms: &[Algorithm],
    rounds: u64,
) -> (serde_json::Value, Vec<UpdateStats>) {
    let mut m = Maddpg::new(&[4, 3, 5], algorithms, cfg, 9).unwrap();
    fill(&mut m, 60, 3);
    let stats = (0..rounds).map(|t| m.update(t).unwrap()).collect();
    let mut state = serde_json::to_value(&m).unwrap();
    state["config"]
        .as_object_mut()
        .unwrap()
        .remove("update_threads");
    (state, stats)
}

// The thread count changes nothing but the speed: same halves, same
// reduction order, same noise, so bit-identical networks, Adam moments,
// RNG streams and statistics; for both heads, mixed algorithms and an odd
// batch (halves of 8 and 7).
#[test]
fn one_and_two_threads_give_identical_results() {
    let algorithms = [Algorithm::Maddpg, Algorithm::Ddpg, Algorithm::Maddpg];
    for (head, critic_action) in [
        (ActorHead::Gumbel, CriticAction::Control),
        (ActorHead::Gumbel, CriticAction::Movement),
        (ActorHead::tanh(), CriticAction::Control),
    ] {
        let cfg = |threads| Config {
            batch_size: 15,
            actor_head: head,
            critic_action,
            update_threads: threads,
            ..small_config()
        };
        let one = trained(cfg(1), &algorithms, 4);
        let two = trained(cfg(2), &algorithms, 4);
        assert!(one == two, "{head:?} {critic_action:?}");
        // And a second run with two threads repeats it exactly.
        assert!(two == trained(cfg(2), &algorithms, 4));
    }
    let e = Maddpg::new(
        &[4],
        &[Algorithm::Maddpg],
        Config {
            update_threads: 3,
            ..small_config()
        },
        0,
    )
    .unwrap_err();
    assert!(e.to_string().contains("update_threads"), "{e}");
}

// A batch of one leaves the second half empty: it is skipped, not summed.
#[test]
fn batch_of_one_updates() {
    for threads in [1, 2] {
        let cfg = Config {
            batch_size: 1,
            update_threads: threads,
            ..small_config()
        };
        let (_, stats) = trained(cfg, &[Algorithm::Maddpg; 3], 2);
        assert!(
            stats
                .iter()
                .flat_map(|s| &s.agents)
                .all(|a| { a.q_loss.is_finite() && a.p_loss.is_finite() && a.std_target_q == 0.0 })
        );
    }
}

// Each half draws its own columns' noise at a computed stream position:
// together they are exactly one sequential pass over the batch, block by
// block, and the stream ends where that pass would have left it.
#[test]
fn noise_plan_splits_one_sequential_pass() {
    let b = 13;
    let mut seq = rng(5);
    for _ in 0..b {
        seq.random_range(0..1000u64);
    }
    let plan = NoisePlan {
        start: seq.get_word_pos(),
        batch: b,
        targets: 3,
        gumbel: true,
    };
    let base = seq.clone();
    let mut blocks = vec![vec![0.0; MOVEMENT_DIM * b]; plan.targets + 1];
    for blk in &mut blocks {
        gumbel::fill_noise(blk, &mut seq);
    }
    for (off, len) in halves(b) {
        for (k, blk) in blocks.iter().enumerate() {
            let mut r = base.clone();
            r.set_word_pos(if k < plan.targets {
                plan.target(k, off)
            } else {
                plan.actor(off)
            });
            let mut got = vec![0.0; MOVEMENT_DIM * len];
            gumbel::fill_noise(&mut got, &mut r);
            assert_eq!(got, blk[MOVEMENT_DIM * off..MOVEMENT_DIM * (off + len)]);
        }
    }
    let mut end = base.clone();
    end.set_word_pos(plan.end());
    assert_eq!(end, seq);
    assert_eq!(end.random::<u64>(), seq.random::<u64>());
}

// The helper thread runs its closure alongside the caller's, hands back
// what it wrote, and a panic on either side reaches the caller without
// leaving the pair stuck.
#[test]
fn pair_join_runs_both_and_propagates_panics() {
    let mut pair = pool::Pair::default();
    let (mut a, mut b) = (0u64, 0u64);
    for k in 0..50u64 {
        pair.join(|| a += k, || b += 2 * k);
    }
    assert_eq!((a, b), (1225, 2450));
    for side in 0..2 {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pair.join(
                || assert!(side != 0, "caller side"),
                || assert!(side != 1, "helper side"),
            )
        }));
        assert!(r.is_err());
        let mut c = 0;
        pair.join(|| c += 1, || {});
        assert_eq!(c, 1);
    }
    let copy = pair.clone();
    drop(pair);
    drop(copy);
}

/// [`fill`] for a learner with scripted agents: their stored next control is `next(step)`.
fn fill_scripted(m: &mut Maddpg, steps: usize, seed: u64, next: impl Fn(usize) -> [f32; 2]) {
    let mut r = rng(seed);
    let dims = m.obs_dims().to_vec();
    let k = m.replay().layout().next_actions();
    for s in 0..steps {
        let obs: Vec<Vec<f32>> = dims.iter().map(|&d| rand_vec(&mut r, d, 1.0)).collect();
        let nx: Vec<Vec<f32>> = dims.iter().map(|&d| rand_vec(&mut r, d, 1.0)).collect();
        let acts: Vec<Action> = (0..dims.len())
            .map(|_| {
                let u = rand_vec(&mut r, 2, 1.0);
                Action::from_control([u[0], u[1]])
            })
            .collect();
        let rew = rand_vec(&mut r, dims.len(), 1.0);
        let o: Vec<&[f32]> = obs.iter().map(|v| &v[..]).collect();
        let n: Vec<&[f32]> = nx.iter().map(|v| &v[..]).collect();
        let scripted = vec![next(s); k];
        m.store_with_scripted(&o, &acts, &rew, &n, false, &scripted)
            .unwrap();
    }
}

#[test]
fn scripted_agents_are_not_trained_and_feed_the_targets_their_stored_control() {
    let algs = [Algorithm::Scripted, Algorithm::Maddpg, Algorithm::Maddpg];
    let learner = || small(&[3, 4, 2], &algs, 4);
    let mut m = learner();
    assert!(m.is_scripted(0).unwrap() && !m.is_scripted(1).unwrap());
    assert_eq!(m.replay().layout().next_actions(), 1);
    fill_scripted(&mut m, 40, 1, |s| [0.5, -(s as f32) / 40.0]);
    let row = m.replay().get(3, Field::NextAct(0)).unwrap().to_vec();
    assert_eq!(row, [0.5, -3.0 / 40.0]);
    let frozen: Vec<Mlp> = [NetKind::Actor, NetKind::Critic, NetKind::TargetActor]
        .iter()
        .map(|&k| m.network(0, k).unwrap().clone())
        .collect();
    let learned = m.network(1, NetKind::Critic).unwrap().clone();
    let stats = m.update(0).unwrap();
    assert_eq!(stats.agents[0], AgentStats::default());
    assert!(stats.agents[1].q_loss > 0.0);
    for (k, before) in [NetKind::Actor, NetKind::Critic, NetKind::TargetActor]
        .iter()
        .zip(&frozen)
    {
        assert_eq!(m.network(0, *k).unwrap(), before, "{k:?}");
    }
    assert_ne!(m.network(1, NetKind::Critic).unwrap(), &learned);

    // The targets read the script's stored control, never the scripted agent's
    // (untrained) target actor: scrambling that actor changes nothing...
    let filled = |next: [f32; 2]| {
        let mut m = learner();
        fill_scripted(&mut m, 40, 1, |_| next);
        m
    };
    let (mut a, mut b) = (filled([0.5, 0.5]), filled([0.5, 0.5]));
    for v in b.network_mut(0, NetKind::TargetActor).unwrap().params_mut() {
        *v = -*v + 0.25;
    }
    let sa = a.update(0).unwrap();
    assert_eq!(sa, b.update(0).unwrap());
    // ...while another stored control changes the learners' targets.
    let sc = filled([-0.5, 0.25]).update(0).unwrap();
    for i in [1, 2] {
        assert_ne!(
            sa.agents[i].mean_target_q_next,
            sc.agents[i].mean_target_q_next
        );
    }
}

#[test]
fn scripted_learners_are_refused_where_they_cannot_work() {
    let e = Maddpg::new(&[3, 2], &[Algorithm::Scripted; 2], small_config(), 0).unwrap_err();
    assert!(e.to_string().contains("nothing to learn"), "{e}");
    let c = Config {
        critic_action: CriticAction::Movement,
        ..small_config()
    };
    let e = Maddpg::new(&[3, 2], &[Algorithm::Scripted, Algorithm::Maddpg], c, 0).unwrap_err();
    assert!(e.to_string().contains("critic_action control"), "{e}");
    let mut m = small(&[3, 2], &[Algorithm::Scripted, Algorithm::Maddpg], 0);
    let (o, n): (&[&[f32]], &[&[f32]]) = (&[&[0.0; 3], &[0.0; 2]], &[&[0.0; 3], &[0.0; 2]]);
    let acts = [
        Action::from_control([0.0, 0.0]),
        Action::from_control([0.0, 0.0]),
    ];
    let e = m.store(o, &acts, &[0.0, 0.0], n, false).unwrap_err();
    assert!(e.to_string().contains("0 scripted agents"), "{e}");
    let e = m
        .store_with_scripted(o, &acts, &[0.0, 0.0], n, false, &[[f32::NAN, 0.0]])
        .unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
    assert!(m.replay().is_empty());
}

#[test]
fn checkpoint_keeps_scripted_agents_and_their_stored_controls_layout() {
    let mut m = small(&[3, 2], &[Algorithm::Maddpg, Algorithm::Scripted], 5);
    fill_scripted(&mut m, 40, 2, |_| [0.1, 0.2]);
    m.update(0).unwrap();
    let back: Maddpg = serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
    assert!(back.is_scripted(1).unwrap());
    assert_eq!(back.replay().layout(), m.replay().layout());
}

// Mirrored replay keeps the thread count out of the results, changes the updates, and
// leaves the original's streams alone when off.
#[test]
fn mirrored_replay_is_deterministic_and_needs_the_control_action() {
    let mirror: maddpg_world::symmetry::MirrorObservation =
        |s, obs| obs.chunks_exact_mut(2).for_each(|v| s.apply_in_place(v));
    let algorithms = [Algorithm::Maddpg, Algorithm::Ddpg, Algorithm::Scripted];
    let run = |threads, mirrored: bool| {
        let mut m = Maddpg::new(
            &[4, 3, 5],
            &algorithms,
            Config {
                batch_size: 15,
                actor_head: ActorHead::tanh(),
                update_threads: threads,
                ..small_config()
            },
            9,
        )
        .unwrap();
        m.replay_mirrored(mirrored.then_some(mirror)).unwrap();
        assert_eq!(m.replays_mirrored(), mirrored);
        fill_scripted(&mut m, 60, 3, |s| [0.5, -(s as f32) / 60.0]);
        for t in 0..4 {
            m.update(t).unwrap();
        }
        let mut state = serde_json::to_value(&m).unwrap();
        state["config"]
            .as_object_mut()
            .unwrap()
            .remove("update_threads");
        state
    };
    assert!(run(1, true) == run(2, true));
    assert!(run(2, true) != run(2, false));
    assert!(run(1, false) == run(2, false));

    let mut movement = Maddpg::new(
        &[4],
        &[Algorithm::Maddpg],
        Config {
            critic_action: CriticAction::Movement,
            ..small_config()
        },
        0,
    )
    .unwrap();
    let e = movement.replay_mirrored(Some(mirror)).unwrap_err();
    assert!(e.to_string().contains("critic_action control"), "{e}");
}
