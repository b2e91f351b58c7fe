//! The products of one update round, kernel by kernel.
//!
//! 1. `small/*`: each product with a dimension of 8 or less, our
//!    register-blocked kernel against nalgebra's `gemm` on dense matrices
//!    (its per-column gemv fallback when a dimension is <= 5, sgemm above),
//!    at batch 1024. This is what chose `FEW_INPUTS`.
//! 2. A printed table: every product of one update round for the `simple`
//!    and ranger_poacher_uav shapes, timed one by one through the crate's
//!    own dispatch, giving the round's GEMM floor (the sgemm products alone)
//!    and its total product time (`maddpg_experiments::speed`, which `maddpg
//!    benchmark` also prints beside the round's own time).

use std::time::Duration;

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, BenchmarkId, Criterion, criterion_group};
use maddpg_experiments::speed;
use maddpg_experiments::speed::{mmut, mref, rand_mat};
use maddpg_learn::Config;
use maddpg_nn::linalg;
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const B: usize = 1024;

/// The shapes `(outputs, inputs)` a product is benched at: the heads' few outputs (5 and
/// 1) of a 64-unit layer, then a 64-unit layer of each of `inputs`.
fn shapes(inputs: &[usize]) -> Vec<(usize, usize)> {
    [(5, 64), (1, 64)]
        .into_iter()
        .chain(inputs.iter().map(|&k| (64, k)))
        .collect()
}

/// The ways of computing one product.
#[derive(Clone, Copy)]
enum Kernel {
    /// Ours for 8 outputs or fewer.
    FewOutputs,
    /// Ours for 16 inputs or fewer.
    FewInputs,
    /// nalgebra's `gemm` on dense matrices.
    Gemm,
}

/// Benches the `product` of shape `(m outputs, k inputs)` as `run` computes it with each
/// kernel that takes the shape (`<product>/<kernel>`, parameter `mxk`).
fn bench_product(
    g: &mut BenchmarkGroup<'_, WallTime>,
    product: &str,
    (m, k): (usize, usize),
    mut run: impl FnMut(Kernel),
) {
    let id = format!("{m}x{k}");
    for (kernel, name, takes) in [
        (Kernel::FewOutputs, "ours_few_outputs", m <= 8),
        (Kernel::FewInputs, "ours_few_inputs", k <= 16),
        (Kernel::Gemm, "nalgebra_gemm", true),
    ] {
        if takes {
            let id = BenchmarkId::new(format!("{product}/{name}"), &id);
            g.bench_function(id, |b| b.iter(|| run(kernel)));
        }
    }
}

fn small(c: &mut Criterion) {
    let mut r = ChaCha8Rng::seed_from_u64(0);
    let mut g = c.benchmark_group("small");
    g.sample_size(30)
        .measurement_time(Duration::from_secs(1))
        .warm_up_time(Duration::from_millis(300));

    // Forward out = W x + b: (m outputs, k inputs).
    for (m, k) in shapes(&[4, 6, 8, 12, 16]) {
        let w = rand_mat(&mut r, m, k);
        let x = rand_mat(&mut r, k, B);
        let bias = vec![0.1f32; m];
        let mut out = DMatrix::<f32>::zeros(m, B);
        let mut scratch = vec![0.0f32; m * k];
        bench_product(&mut g, "forward", (m, k), |kernel| match kernel {
            Kernel::FewOutputs => {
                linalg::affine_few_outputs(mref(&w), &bias, mref(&x), mmut(&mut out), &mut scratch)
            }
            Kernel::FewInputs => {
                linalg::affine_few_inputs(mref(&w), &bias, mref(&x), mmut(&mut out))
            }
            Kernel::Gemm => out.gemm(1.0, &w, &x, 0.0),
        });
    }

    // Weight gradient dW = dz xᵀ: dz is m x B, x is k x B.
    for (m, k) in shapes(&[4, 6, 8, 12, 16]) {
        let dz = rand_mat(&mut r, m, B);
        let x = rand_mat(&mut r, k, B);
        let xt = x.transpose();
        let mut dw = DMatrix::<f32>::zeros(m, k);
        let mut scratch = vec![0.0f32; m * k];
        bench_product(&mut g, "grad_weights", (m, k), |kernel| match kernel {
            Kernel::FewOutputs => {
                linalg::grad_weights_few_outputs(mref(&dz), mref(&x), mmut(&mut dw), &mut scratch)
            }
            Kernel::FewInputs => {
                linalg::grad_weights_few_inputs(mref(&dz), mref(&x), mmut(&mut dw))
            }
            // nalgebra given the transpose already materialised: its best case.
            Kernel::Gemm => dw.gemm(1.0, &dz, &xt, 0.0),
        });
    }

    // Input gradient dx = Wᵀ dz: W is m x k (dx has k rows).
    for (m, k) in shapes(&[2, 5, 8, 12, 16]) {
        let w = rand_mat(&mut r, m, k);
        let wt = w.transpose();
        let dz = rand_mat(&mut r, m, B);
        let mut dx = DMatrix::<f32>::zeros(k, B);
        let mut scratch = vec![0.0f32; m * k];
        bench_product(&mut g, "grad_input", (m, k), |kernel| match kernel {
            Kernel::FewOutputs => {
                linalg::grad_input_few_outputs(mref(&w), mref(&dz), mmut(&mut dx), &mut scratch)
            }
            Kernel::FewInputs => linalg::grad_input_few_inputs(mref(&w), mref(&dz), mmut(&mut dx)),
            Kernel::Gemm => dx.gemm(1.0, &wt, &dz, 0.0),
        });
    }
    g.finish();
}

/// Every product of one update round for both games' shapes, timed one by one through the
/// crate's own dispatch by `maddpg_experiments::speed` (what `maddpg benchmark` prints too).
fn floor_table() {
    eprintln!("this machine: {}", speed::machine());
    let config = Config::default();
    for (name, obs) in [
        ("simple (1 agent, obs 4)", vec![4usize]),
        ("ranger_poacher_uav (3 agents, obs 34)", vec![34, 34, 34]),
    ] {
        let products = speed::config_round_products(&obs, &config);
        let floor = speed::Floor::measure(&products, B, speed::Effort::FULL.product_reps);
        if std::env::var_os("KERNELS_VERBOSE").is_some() {
            for p in &floor.products {
                let (m, k) = (p.product.outputs, p.product.inputs);
                eprintln!(
                    "  {} {m}x{k}: {:.4} ms, {:.1} GFLOP/s{}",
                    p.product.kind.label(),
                    p.seconds * 1e3,
                    p.product.flop(B) / p.seconds / 1e9,
                    if p.product.takes_sgemm(B) {
                        " sgemm"
                    } else {
                        ""
                    }
                );
            }
        }
        eprintln!(
            "{name}: {} products per round; sgemm products {:.3} ms ({:.1} GFLOP/s), small-dimension kernels {:.3} ms, all products {:.3} ms",
            products.len(),
            floor.sgemm_seconds() * 1e3,
            floor.sgemm_gflops(),
            floor.small_seconds() * 1e3,
            floor.all_seconds() * 1e3
        );
    }
}

criterion_group!(benches, small);

fn main() {
    floor_table();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
