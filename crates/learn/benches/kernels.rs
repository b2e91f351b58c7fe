//! The products of one update round, kernel by kernel.
//!
//! 1. `small/*`: each product with a dimension of 8 or less, our
//!    register-blocked kernel against nalgebra's `gemm` on dense matrices
//!    (its per-column gemv fallback when a dimension is <= 5, sgemm above),
//!    at batch 1024. This is what chose `FEW_INPUTS`.
//! 2. A printed table: every product of one update round for the `simple`
//!    and ranger_poacher_uav shapes, timed one by one through the crate's
//!    own dispatch, giving the round's GEMM floor (the sgemm products alone)
//!    and its total product time.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, criterion_group};
use maddpg_learn::linalg::{self, MatMut, MatRef};
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const B: usize = 1024;

fn rand_mat(r: &mut ChaCha8Rng, rows: usize, cols: usize) -> DMatrix<f32> {
    DMatrix::from_fn(rows, cols, |_, _| r.random_range(-1.0..1.0))
}

fn mref(m: &DMatrix<f32>) -> MatRef<'_> {
    MatRef::dense(m.as_slice(), m.nrows(), m.ncols()).expect("dense")
}

fn mmut(m: &mut DMatrix<f32>) -> MatMut<'_> {
    let (r, c) = m.shape();
    MatMut::dense(m.as_mut_slice(), r, c).expect("dense")
}

fn small(c: &mut Criterion) {
    let mut r = ChaCha8Rng::seed_from_u64(0);
    let mut g = c.benchmark_group("small");
    g.sample_size(30)
        .measurement_time(Duration::from_secs(1))
        .warm_up_time(Duration::from_millis(300));

    // Forward out = W x + b: (m outputs, k inputs).
    for (m, k) in [
        (5, 64),
        (1, 64),
        (64, 4),
        (64, 6),
        (64, 8),
        (64, 12),
        (64, 16),
    ] {
        let w = rand_mat(&mut r, m, k);
        let x = rand_mat(&mut r, k, B);
        let bias = vec![0.1f32; m];
        let mut out = DMatrix::<f32>::zeros(m, B);
        let mut scratch = vec![0.0f32; m * k];
        let id = format!("{m}x{k}");
        if m <= 8 {
            g.bench_function(BenchmarkId::new("forward/ours_few_outputs", &id), |b| {
                b.iter(|| {
                    linalg::affine_few_outputs(
                        mref(&w),
                        &bias,
                        mref(&x),
                        mmut(&mut out),
                        &mut scratch,
                    )
                })
            });
        }
        if k <= 16 {
            g.bench_function(BenchmarkId::new("forward/ours_few_inputs", &id), |b| {
                b.iter(|| linalg::affine_few_inputs(mref(&w), &bias, mref(&x), mmut(&mut out)))
            });
        }
        g.bench_function(BenchmarkId::new("forward/nalgebra_gemm", &id), |b| {
            b.iter(|| out.gemm(1.0, &w, &x, 0.0))
        });
    }

    // Weight gradient dW = dz xᵀ: dz is m x B, x is k x B.
    for (m, k) in [
        (5, 64),
        (1, 64),
        (64, 4),
        (64, 6),
        (64, 8),
        (64, 12),
        (64, 16),
    ] {
        let dz = rand_mat(&mut r, m, B);
        let x = rand_mat(&mut r, k, B);
        let xt = x.transpose();
        let mut dw = DMatrix::<f32>::zeros(m, k);
        let mut scratch = vec![0.0f32; m * k];
        let id = format!("{m}x{k}");
        if m <= 8 {
            g.bench_function(
                BenchmarkId::new("grad_weights/ours_few_outputs", &id),
                |b| {
                    b.iter(|| {
                        linalg::grad_weights_few_outputs(
                            mref(&dz),
                            mref(&x),
                            mmut(&mut dw),
                            &mut scratch,
                        )
                    })
                },
            );
        }
        if k <= 16 {
            g.bench_function(BenchmarkId::new("grad_weights/ours_few_inputs", &id), |b| {
                b.iter(|| linalg::grad_weights_few_inputs(mref(&dz), mref(&x), mmut(&mut dw)))
            });
        }
        // nalgebra given the transpose already materialised: its best case.
        g.bench_function(BenchmarkId::new("grad_weights/nalgebra_gemm", &id), |b| {
            b.iter(|| dw.gemm(1.0, &dz, &xt, 0.0))
        });
    }

    // Input gradient dx = Wᵀ dz: W is m x k (dx has k rows).
    for (m, k) in [
        (5, 64),
        (1, 64),
        (64, 2),
        (64, 5),
        (64, 8),
        (64, 12),
        (64, 16),
    ] {
        let w = rand_mat(&mut r, m, k);
        let wt = w.transpose();
        let dz = rand_mat(&mut r, m, B);
        let mut dx = DMatrix::<f32>::zeros(k, B);
        let mut scratch = vec![0.0f32; m * k];
        let id = format!("{m}x{k}");
        if m <= 8 {
            g.bench_function(BenchmarkId::new("grad_input/ours_few_outputs", &id), |b| {
                b.iter(|| {
                    linalg::grad_input_few_outputs(mref(&w), mref(&dz), mmut(&mut dx), &mut scratch)
                })
            });
        }
        if k <= 16 {
            g.bench_function(BenchmarkId::new("grad_input/ours_few_inputs", &id), |b| {
                b.iter(|| linalg::grad_input_few_inputs(mref(&w), mref(&dz), mmut(&mut dx)))
            });
        }
        g.bench_function(BenchmarkId::new("grad_input/nalgebra_gemm", &id), |b| {
            b.iter(|| dx.gemm(1.0, &wt, &dz, 0.0))
        });
    }
    g.finish();
}

#[derive(Clone, Copy)]
enum Op {
    Fwd,
    GradW,
    GradX,
}

/// Every product of one update round, (op, m outputs, k inputs), mirroring `Maddpg::update`.
fn round_products(
    obs: &[usize],
    act: usize,
    head: usize,
    hidden: &[usize],
) -> Vec<(Op, usize, usize)> {
    let sizes = |i: usize, o: usize| {
        let mut s = vec![i];
        s.extend_from_slice(hidden);
        s.push(o);
        s
    };
    let layers = |s: &[usize]| s.windows(2).map(|w| (w[1], w[0])).collect::<Vec<_>>();
    let cin = obs.iter().sum::<usize>() + obs.len() * act;
    let mut ps = Vec::new();
    for &oi in obs {
        let actor = layers(&sizes(oi, head));
        let critic = layers(&sizes(cin, 1));
        let fwd = |ps: &mut Vec<_>, net: &[(usize, usize)]| {
            ps.extend(net.iter().map(|&(m, k)| (Op::Fwd, m, k)))
        };
        for &oj in obs {
            fwd(&mut ps, &layers(&sizes(oj, head)));
        }
        fwd(&mut ps, &critic); // target critic
        fwd(&mut ps, &critic); // critic step
        for (l, &(m, k)) in critic.iter().enumerate() {
            ps.push((Op::GradW, m, k));
            if l > 0 {
                ps.push((Op::GradX, m, k));
            }
        }
        fwd(&mut ps, &actor);
        fwd(&mut ps, &critic);
        for (l, &(m, k)) in critic.iter().enumerate() {
            ps.push((Op::GradX, m, if l > 0 { k } else { act }));
        }
        for (l, &(m, k)) in actor.iter().enumerate() {
            ps.push((Op::GradW, m, k));
            if l > 0 {
                ps.push((Op::GradX, m, k));
            }
        }
    }
    ps
}

fn time_product(op: Op, m: usize, k: usize) -> f64 {
    let mut r = ChaCha8Rng::seed_from_u64(1);
    let w = rand_mat(&mut r, m, k);
    let x = rand_mat(&mut r, k, B);
    let dz = rand_mat(&mut r, m, B);
    let bias = vec![0.0f32; m];
    let mut out = DMatrix::<f32>::zeros(m, B);
    let mut dw = DMatrix::<f32>::zeros(m, k);
    let mut db = vec![0.0f32; m];
    let mut dx = DMatrix::<f32>::zeros(k, B);
    let mut scratch = vec![0.0f32; linalg::scratch_len(m, k)];
    let mut run = || match op {
        Op::Fwd => linalg::affine(mref(&w), &bias, mref(&x), mmut(&mut out), &mut scratch),
        Op::GradW => {
            linalg::grad_weights(mref(&dz), mref(&x), mmut(&mut dw), &mut db, &mut scratch)
        }
        Op::GradX => linalg::grad_input(mref(&w), mref(&dz), mmut(&mut dx), &mut scratch),
    };
    for _ in 0..20 {
        run();
    }
    let reps = 200;
    let t = Instant::now();
    for _ in 0..reps {
        run();
    }
    black_box((&out, &dw, &dx));
    t.elapsed().as_secs_f64() * 1e3 / f64::from(reps)
}

fn floor_table() {
    for (name, obs) in [
        ("simple (1 agent, obs 4)", vec![4usize]),
        ("ranger_poacher_uav (3 agents, obs 34)", vec![34, 34, 34]),
    ] {
        let ps = round_products(&obs, 2, 5, &[64, 64]);
        let (mut gemm_ms, mut small_ms, mut gemm_flop) = (0.0, 0.0, 0.0);
        for &(op, m, k) in &ps {
            let ms = time_product(op, m, k);
            // The crate's dispatch: sgemm unless a side is few outputs or few inputs.
            let sgemm = m > linalg::FEW_OUTPUTS && k > linalg::FEW_INPUTS;
            if std::env::var_os("KERNELS_VERBOSE").is_some() {
                let kind = match op {
                    Op::Fwd => "fwd",
                    Op::GradW => "dW",
                    Op::GradX => "dX",
                };
                eprintln!(
                    "  {kind} {m}x{k}: {ms:.4} ms, {:.1} GFLOP/s{}",
                    2.0 * (m * k * B) as f64 / ms / 1e6,
                    if sgemm { " sgemm" } else { "" }
                );
            }
            if sgemm {
                gemm_ms += ms;
                gemm_flop += 2.0 * (m * k * B) as f64;
            } else {
                small_ms += ms;
            }
        }
        eprintln!(
            "{name}: {} products per round; sgemm products {gemm_ms:.3} ms ({:.1} GFLOP/s), small-dimension kernels {small_ms:.3} ms, all products {:.3} ms",
            ps.len(),
            gemm_flop / gemm_ms / 1e6,
            gemm_ms + small_ms
        );
    }
}

criterion_group!(benches, small);

fn main() {
    floor_table();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
