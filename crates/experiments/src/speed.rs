//! Timings of the learner on the machine it runs on: one update round, and the GEMM floor
//! of the same round (the time sgemm alone takes for the round's large products).
//!
//! `maddpg benchmark`, `benches/update.rs` and `benches/kernels.rs` all measure through
//! these functions, so the figures a user prints are made the same way as the README's.
//! Absolute times depend on the machine and its load; the ratio of a round to its floor,
//! both measured here in one run, is what carries from one machine to another.

use std::hint::black_box;
use std::time::Instant;

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use maddpg_learn::{Action, Algorithm, Config, LearnError, Maddpg};
use maddpg_nn::gumbel::MOVEMENT_DIM;
use maddpg_nn::linalg::{self, MatMut, MatRef};

/// Which of a dense layer's three products.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProductKind {
    /// `out = W x + b`.
    Forward,
    /// `dW = dz xᵀ` (and the bias gradient).
    GradWeights,
    /// `dx = Wᵀ dz`.
    GradInput,
}

impl ProductKind {
    /// Short name for tables.
    pub fn label(self) -> &'static str {
        match self {
            ProductKind::Forward => "fwd",
            ProductKind::GradWeights => "dW",
            ProductKind::GradInput => "dX",
        }
    }
}

/// One product of an update round: a layer of `outputs x inputs` weights over the batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Product {
    /// Which product.
    pub kind: ProductKind,
    /// Rows of the weight matrix (the layer's outputs).
    pub outputs: usize,
    /// Columns of the weight matrix (the layer's inputs, or those the gradient is taken for).
    pub inputs: usize,
}

impl Product {
    /// Whether the crate's dispatch sends it to sgemm at `batch` columns.
    pub fn takes_sgemm(&self, batch: usize) -> bool {
        linalg::takes_sgemm(self.outputs, self.inputs, batch)
    }

    /// Floating-point operations at `batch` columns (a multiply and an add per term).
    pub fn flop(&self, batch: usize) -> f64 {
        2.0 * (self.outputs * self.inputs * batch) as f64
    }
}

/// Every product of one MADDPG update round, in the order `Maddpg::update` runs them: per
/// agent, every target actor and the target critic forward, the critic forward and
/// backward, the actor forward, the critic forward and backward to the action, the actor
/// backward. Every agent is taken as MADDPG (critic on all observations and actions).
pub fn round_products(
    obs_dims: &[usize],
    action_dim: usize,
    head_dim: usize,
    hidden: &[usize],
) -> Vec<Product> {
    let sizes = |i: usize, o: usize| {
        let mut s = vec![i];
        s.extend_from_slice(hidden);
        s.push(o);
        s
    };
    // (outputs, inputs) of each layer.
    let layers = |s: &[usize]| s.windows(2).map(|w| (w[1], w[0])).collect::<Vec<_>>();
    let p = |kind, outputs, inputs| Product {
        kind,
        outputs,
        inputs,
    };
    let critic_in = obs_dims.iter().sum::<usize>() + obs_dims.len() * action_dim;
    let critic = layers(&sizes(critic_in, 1));
    let mut ps = Vec::new();
    let forward = |ps: &mut Vec<Product>, net: &[(usize, usize)]| {
        ps.extend(net.iter().map(|&(m, k)| p(ProductKind::Forward, m, k)))
    };
    for &oi in obs_dims {
        let actor = layers(&sizes(oi, head_dim));
        for &oj in obs_dims {
            forward(&mut ps, &layers(&sizes(oj, head_dim)));
        }
        forward(&mut ps, &critic); // target critic
        forward(&mut ps, &critic); // critic step
        for (l, &(m, k)) in critic.iter().enumerate() {
            ps.push(p(ProductKind::GradWeights, m, k));
            if l > 0 {
                ps.push(p(ProductKind::GradInput, m, k));
            }
        }
        forward(&mut ps, &actor);
        forward(&mut ps, &critic);
        // Back to the agent's own action only: the first layer's gradient has `action_dim` rows.
        for (l, &(m, k)) in critic.iter().enumerate() {
            ps.push(p(
                ProductKind::GradInput,
                m,
                if l > 0 { k } else { action_dim },
            ));
        }
        for (l, &(m, k)) in actor.iter().enumerate() {
            ps.push(p(ProductKind::GradWeights, m, k));
            if l > 0 {
                ps.push(p(ProductKind::GradInput, m, k));
            }
        }
    }
    ps
}

/// The products of one update round of a learner with `config` and these observation sizes.
pub fn config_round_products(obs_dims: &[usize], config: &Config) -> Vec<Product> {
    round_products(
        obs_dims,
        config.critic_action.dim(),
        config.actor_head.output_dim(),
        &config.hidden,
    )
}

/// A `rows x cols` matrix of uniform values in [-1, 1), the operands every timing uses.
pub fn rand_mat(r: &mut ChaCha8Rng, rows: usize, cols: usize) -> DMatrix<f32> {
    DMatrix::from_fn(rows, cols, |_, _| r.random_range(-1.0..1.0))
}

/// The crate's view of a dense matrix.
pub fn mref(m: &DMatrix<f32>) -> MatRef<'_> {
    MatRef::dense(m.as_slice(), m.nrows(), m.ncols()).expect("a DMatrix is dense")
}

/// The crate's mutable view of a dense matrix.
pub fn mmut(m: &mut DMatrix<f32>) -> MatMut<'_> {
    let (r, c) = m.shape();
    MatMut::dense(m.as_mut_slice(), r, c).expect("a DMatrix is dense")
}

/// Seconds one call of `product` takes at `batch` columns through the crate's own
/// dispatch, on this thread: the mean of `reps` calls after `reps / 10 + 1` to warm up.
pub fn time_product(product: Product, batch: usize, reps: u32) -> f64 {
    let (m, k) = (product.outputs, product.inputs);
    let mut r = ChaCha8Rng::seed_from_u64(1);
    let w = rand_mat(&mut r, m, k);
    let x = rand_mat(&mut r, k, batch);
    let dz = rand_mat(&mut r, m, batch);
    let bias = vec![0.0f32; m];
    let mut out = DMatrix::<f32>::zeros(m, batch);
    let mut dw = DMatrix::<f32>::zeros(m, k);
    let mut db = vec![0.0f32; m];
    let mut dx = DMatrix::<f32>::zeros(k, batch);
    let mut scratch = vec![0.0f32; linalg::scratch_len(m, k)];
    let mut run = || match product.kind {
        ProductKind::Forward => {
            linalg::affine(mref(&w), &bias, mref(&x), mmut(&mut out), &mut scratch)
        }
        ProductKind::GradWeights => {
            linalg::grad_weights(mref(&dz), mref(&x), mmut(&mut dw), &mut db, &mut scratch)
        }
        ProductKind::GradInput => {
            linalg::grad_input(mref(&w), mref(&dz), mmut(&mut dx), &mut scratch)
        }
    };
    for _ in 0..reps / 10 + 1 {
        run();
    }
    let reps = reps.max(1);
    let t = Instant::now();
    for _ in 0..reps {
        run();
    }
    black_box((&out, &dw, &dx));
    t.elapsed().as_secs_f64() / f64::from(reps)
}

/// One product and the seconds it took.
#[derive(Clone, Copy, Debug)]
pub struct ProductTime {
    /// The product.
    pub product: Product,
    /// Seconds per call.
    pub seconds: f64,
}

/// Every product of a round timed one by one on one thread: the round's GEMM floor.
#[derive(Clone, Debug)]
pub struct Floor {
    /// Columns of every product (the round's batch).
    pub batch: usize,
    /// Each product with its time.
    pub products: Vec<ProductTime>,
}

impl Floor {
    /// Times every product of `products` at `batch` columns, `reps` calls each.
    pub fn measure(products: &[Product], batch: usize, reps: u32) -> Self {
        Self {
            batch,
            products: products
                .iter()
                .map(|&product| ProductTime {
                    product,
                    seconds: time_product(product, batch, reps),
                })
                .collect(),
        }
    }

    fn sum(&self, sgemm: bool) -> (f64, f64) {
        self.products
            .iter()
            .filter(|p| p.product.takes_sgemm(self.batch) == sgemm)
            .fold((0.0, 0.0), |(s, f), p| {
                (s + p.seconds, f + p.product.flop(self.batch))
            })
    }

    /// Seconds of the products that go to sgemm: no round can take less on one core.
    pub fn sgemm_seconds(&self) -> f64 {
        self.sum(true).0
    }

    /// The sgemm products' rate in GFLOP/s.
    pub fn sgemm_gflops(&self) -> f64 {
        let (s, f) = self.sum(true);
        if s > 0.0 { f / s / 1e9 } else { 0.0 }
    }

    /// Seconds of the products with a dimension too small for sgemm (the crate's own loops).
    pub fn small_seconds(&self) -> f64 {
        self.sum(false).0
    }

    /// Seconds of every product of the round.
    pub fn all_seconds(&self) -> f64 {
        self.sgemm_seconds() + self.small_seconds()
    }
}

/// Why numpy's BLAS could not time the products.
#[derive(Debug, thiserror::Error)]
pub enum BlasFloorError {
    /// The Python could not be started.
    #[error("cannot start {python}: {source}")]
    Start {
        /// The program.
        python: String,
        /// Why.
        source: std::io::Error,
    },
    /// It ran and failed, or printed something else than the timings.
    #[error("{python} failed to time the products with numpy: {message}")]
    Failed {
        /// The program.
        python: String,
        /// Its error output, or what was wrong with its answer.
        message: String,
    },
}

/// A Python that imports numpy, to time the round's products with numpy's BLAS:
/// `$JAZZY_VENV/bin/python` (the test venv, `scripts/jazzy-venv`), else `python3`.
pub fn numpy_python() -> Option<std::path::PathBuf> {
    let venv =
        std::env::var_os("JAZZY_VENV").map(|v| std::path::PathBuf::from(v).join("bin/python"));
    venv.into_iter()
        .chain([std::path::PathBuf::from("python3")])
        .find(|p| {
            std::process::Command::new(p)
                .args(["-c", "import numpy"])
                .output()
                .is_ok_and(|o| o.status.success())
        })
}

/// The round's sgemm products (those the crate sends to sgemm) timed one by one by
/// numpy's BLAS on one thread, the same shapes, layout and repetitions as [`Floor`]:
/// the floor of the best BLAS on the machine (numpy's wheels carry OpenBLAS, tuned per CPU).
#[derive(Clone, Debug)]
pub struct BlasFloor {
    /// The BLAS and its version, as numpy reports them.
    pub library: String,
    /// Each sgemm product with numpy's time for it.
    pub floor: Floor,
}

impl BlasFloor {
    /// Times the sgemm products of `products` at `batch` columns with `python`'s numpy,
    /// `reps` calls each, BLAS held to one thread.
    pub fn measure(
        python: &std::path::Path,
        products: &[Product],
        batch: usize,
        reps: u32,
    ) -> Result<Self, BlasFloorError> {
        use std::io::Write;
        let name = python.display().to_string();
        let large: Vec<Product> = products
            .iter()
            .copied()
            .filter(|p| p.takes_sgemm(batch))
            .collect();
        let request = serde_json::json!({
            "batch": batch,
            "reps": reps,
            "products": large
                .iter()
                .map(|p| serde_json::json!([p.kind.label(), p.outputs, p.inputs]))
                .collect::<Vec<_>>(),
        });
        let mut child = std::process::Command::new(python)
            .args(["-c", include_str!("blas_floor.py")])
            .env("OPENBLAS_NUM_THREADS", "1")
            .env("OMP_NUM_THREADS", "1")
            .env("MKL_NUM_THREADS", "1")
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .map_err(|source| BlasFloorError::Start {
                python: name.clone(),
                source,
            })?;
        let failed = |message: String| BlasFloorError::Failed {
            python: name.clone(),
            message,
        };
        child
            .stdin
            .take()
            .expect("piped")
            .write_all(request.to_string().as_bytes())
            .map_err(|e| failed(format!("writing the request: {e}")))?;
        let out = child
            .wait_with_output()
            .map_err(|e| failed(format!("waiting for it: {e}")))?;
        if !out.status.success() {
            return Err(failed(
                String::from_utf8_lossy(&out.stderr).trim().to_string(),
            ));
        }
        #[derive(serde::Deserialize)]
        struct Answer {
            library: String,
            seconds: Vec<f64>,
        }
        let answer: Answer = serde_json::from_slice(&out.stdout)
            .map_err(|e| failed(format!("its answer is not the timings: {e}")))?;
        if answer.seconds.len() != large.len() {
            return Err(failed(format!(
                "{} timings for {} products",
                answer.seconds.len(),
                large.len()
            )));
        }
        Ok(Self {
            library: answer.library,
            floor: Floor {
                batch,
                products: large
                    .into_iter()
                    .zip(answer.seconds)
                    .map(|(product, seconds)| ProductTime { product, seconds })
                    .collect(),
            },
        })
    }

    /// One line for `round`, measured in the same run: this floor, the crate's sgemm
    /// floor over it (how much faster the BLAS's kernels are on these shapes), and the
    /// one-thread round over it.
    pub fn compare(&self, round: &RoundSpeed) -> String {
        let ours = round.floor.sgemm_seconds();
        let theirs = self.floor.sgemm_seconds();
        let ratio = |a: f64| {
            if theirs > 0.0 {
                format!("{:.2}", a / theirs)
            } else {
                "-".into()
            }
        };
        format!(
            "{} on 1 thread: sgemm floor {:.3} ms ({:.1} GFLOP/s); the crate's sgemm floor / this {}; round on 1 thread / this {}",
            self.library,
            theirs * 1e3,
            self.floor.sgemm_gflops(),
            ratio(ours),
            ratio(round.one_thread)
        )
    }
}

/// What `maddpg benchmark` and the update bench print for numpy's BLAS beside `round`
/// (a learner with `config` and these observation sizes): [`BlasFloor::compare`], or why
/// it was not measured.
pub fn blas_floor_line(
    obs_dims: &[usize],
    config: &Config,
    reps: u32,
    round: &RoundSpeed,
) -> String {
    let Some(python) = numpy_python() else {
        return "numpy's BLAS: not measured: no Python with numpy (set JAZZY_VENV, scripts/jazzy-venv)"
            .into();
    };
    match BlasFloor::measure(
        &python,
        &config_round_products(obs_dims, config),
        config.batch_size,
        reps,
    ) {
        Ok(blas) => format!("numpy's BLAS, {}", blas.compare(round)),
        Err(e) => format!("numpy's BLAS: not measured: {e}"),
    }
}

/// How long each measurement runs: more repetitions give steadier figures.
#[derive(Clone, Copy, Debug)]
pub struct Effort {
    /// Update rounds timed per thread count.
    pub rounds: u32,
    /// Calls timed per product of the floor.
    pub product_reps: u32,
}

impl Effort {
    /// The benches' and `maddpg benchmark`'s: about 2-5 s per game on 2 cores.
    pub const FULL: Effort = Effort {
        rounds: 30,
        product_reps: 200,
    };
    /// For smoke tests: a fraction of a second, figures only roughly right.
    pub const QUICK: Effort = Effort {
        rounds: 5,
        product_reps: 20,
    };
}

/// A learner with `config` whose replay buffer holds just enough random transitions for
/// update rounds to run (`batch_size * max_episode_len`), every agent MADDPG.
pub fn warmed_learner(obs_dims: &[usize], config: Config) -> Result<Maddpg, LearnError> {
    let algorithms = vec![Algorithm::Maddpg; obs_dims.len()];
    let critic = config.critic_action;
    let mut m = Maddpg::new(obs_dims, &algorithms, config, 0)?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut obs: Vec<Vec<f32>> = obs_dims.iter().map(|&d| vec![0.0; d]).collect();
    let mut next = obs.clone();
    while !m.warmed_up() {
        for v in obs.iter_mut().chain(next.iter_mut()) {
            v.iter_mut().for_each(|x| *x = rng.random_range(-1.0..1.0));
        }
        // What the values are does not change the round's cost; their shapes do.
        let acts: Vec<Action> = (0..obs_dims.len())
            .map(|_| {
                let mut a = [0.0f32; MOVEMENT_DIM];
                a.iter_mut().for_each(|x| *x = rng.random_range(0.0..1.0));
                Action::from_movement(a, critic)
            })
            .collect();
        let rew: Vec<f32> = (0..obs_dims.len())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let o: Vec<&[f32]> = obs.iter().map(|v| &v[..]).collect();
        let nx: Vec<&[f32]> = next.iter().map(|v| &v[..]).collect();
        m.store(&o, &acts, &rew, &nx, false)?;
    }
    Ok(m)
}

/// Seconds per update round of `learner` (warmed up), the mean of `rounds` rounds after one
/// untimed round (which builds the workspace). `step` is the train step of the last round
/// run, advanced by `update_every` per round.
pub fn time_rounds(learner: &mut Maddpg, step: &mut u64, rounds: u32) -> Result<f64, LearnError> {
    let every = learner.config().update_every.max(1);
    let mut one = |step: &mut u64| {
        *step += every;
        learner.update(*step).map(black_box).ok_or_else(|| {
            LearnError::Input(
                "the learner ran no update round: its replay buffer is not warmed up".into(),
            )
        })
    };
    one(step)?;
    let rounds = rounds.max(1);
    let t = Instant::now();
    for _ in 0..rounds {
        one(step)?;
    }
    Ok(t.elapsed().as_secs_f64() / f64::from(rounds))
}

/// An update round measured beside its GEMM floor, in one run on this machine.
#[derive(Clone, Debug)]
pub struct RoundSpeed {
    /// Seconds per round with its two batch halves one after the other on one thread.
    pub one_thread: f64,
    /// Seconds per round with the halves on two threads at once, if measured.
    pub two_threads: Option<f64>,
    /// The round's products timed one by one on one thread.
    pub floor: Floor,
}

impl RoundSpeed {
    /// Measures an update round of a learner with `config` and these observation sizes on
    /// one thread and, if `config.update_threads` is 2, on two; then its floor.
    pub fn measure(
        obs_dims: &[usize],
        config: &Config,
        effort: Effort,
    ) -> Result<Self, LearnError> {
        let mut step = 0;
        let one = Config {
            update_threads: 1,
            ..config.clone()
        };
        let mut learner = warmed_learner(obs_dims, one)?;
        let one_thread = time_rounds(&mut learner, &mut step, effort.rounds)?;
        let two_threads = if config.update_threads >= 2 {
            let two = Config {
                update_threads: 2,
                ..config.clone()
            };
            let mut learner = warmed_learner(obs_dims, two)?;
            Some(time_rounds(&mut learner, &mut step, effort.rounds)?)
        } else {
            None
        };
        let floor = Floor::measure(
            &config_round_products(obs_dims, config),
            config.batch_size,
            effort.product_reps,
        );
        Ok(Self {
            one_thread,
            two_threads,
            floor,
        })
    }

    /// The one-thread round over its one-thread floor: how far the round is from sgemm alone.
    pub fn over_floor(&self) -> Option<f64> {
        let f = self.floor.sgemm_seconds();
        (f > 0.0).then(|| self.one_thread / f)
    }
}

/// The machine in a line: logical cores, CPU model and, where the system says, the load
/// average over the last minute (other work disturbs every timing).
pub fn machine() -> String {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "CPU model unknown".into());
    let load = load_average()
        .map(|l| format!(", load average {l}"))
        .unwrap_or_default();
    format!("{cores} cores, {model}{load}")
}

/// The system's load average over the last minute, where the system says it (Linux): how
/// many cores other work was taking while a figure was measured.
pub fn load_average() -> Option<String> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|t| t.split_whitespace().next().map(str::to_string))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_python_that_cannot_start_is_an_error_naming_it() {
        let products = round_products(&[4], 2, 5, &[64, 64]);
        let e = BlasFloor::measure(
            std::path::Path::new("/nonexistent/python"),
            &products,
            1024,
            1,
        )
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("cannot start /nonexistent/python: "), "{e}");
    }

    #[test]
    fn round_products_count_every_layer_of_every_network() {
        // simple: one agent, obs 4, critic input 4 + 2: per agent 3 target-actor, 3
        // target-critic, 3 critic forwards, 3 + 2 critic gradients, 3 actor, 3 critic
        // forwards, 3 critic input gradients, 3 + 2 actor gradients.
        let ps = round_products(&[4], 2, 5, &[64, 64]);
        assert_eq!(ps.len(), 3 + 3 + 3 + 5 + 3 + 3 + 3 + 5);
        // ranger_poacher_uav: each agent forwards all three target actors (9 + 25).
        assert_eq!(round_products(&[34, 34, 34], 2, 5, &[64, 64]).len(), 3 * 34);
        // The critic's first layer takes every observation and action.
        assert!(ps.contains(&Product {
            kind: ProductKind::GradWeights,
            outputs: 64,
            inputs: 6,
        }));
        let sgemm = ps.iter().filter(|p| p.takes_sgemm(1024)).count();
        assert!(sgemm > 0 && sgemm < ps.len(), "{sgemm} of {}", ps.len());
        assert!(ps.iter().all(|p| !p.takes_sgemm(4)));
    }

    #[test]
    fn a_round_and_its_floor_are_measured_in_one_call() {
        let config = Config {
            batch_size: 32,
            max_episode_len: 4,
            ..Config::default()
        };
        let s = RoundSpeed::measure(&[4], &config, Effort::QUICK).unwrap();
        assert!(s.one_thread > 0.0 && s.two_threads.is_some_and(|t| t > 0.0));
        assert_eq!(s.floor.products.len(), 28);
        assert!(s.floor.sgemm_seconds() > 0.0);
        assert!(s.floor.all_seconds() >= s.floor.sgemm_seconds());
        assert!(s.over_floor().is_some_and(|r| r > 0.0));
        let one = Config {
            update_threads: 1,
            ..config
        };
        assert!(
            RoundSpeed::measure(&[4], &one, Effort::QUICK)
                .unwrap()
                .two_threads
                .is_none()
        );
        assert!(machine().contains("cores"));
    }
}
