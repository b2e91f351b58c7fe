//! One full update round (every agent: targets, critic step, actor step,
//! soft updates) at batch 1024 for the `simple` and ranger_poacher_uav
//! shapes, with the round's two batch halves on one thread and on two.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};
use maddpg_learn::{Algorithm, Config, Maddpg};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn warmed_learner(obs_dims: &[usize], update_threads: usize) -> Maddpg {
    let config = Config {
        update_threads,
        ..Config::default()
    };
    let algorithms = vec![Algorithm::Maddpg; obs_dims.len()];
    let mut m = Maddpg::new(obs_dims, &algorithms, config, 0).expect("valid shapes");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut obs: Vec<Vec<f32>> = obs_dims.iter().map(|&d| vec![0.0; d]).collect();
    let mut next = obs.clone();
    while !m.warmed_up() {
        for v in obs.iter_mut().chain(next.iter_mut()) {
            v.iter_mut().for_each(|x| *x = rng.random_range(-1.0..1.0));
        }
        let acts: Vec<_> = (0..obs_dims.len())
            .map(|i| m.act(i, &obs[i], true).unwrap())
            .collect();
        let rew: Vec<f32> = (0..obs_dims.len())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let o: Vec<&[f32]> = obs.iter().map(|v| &v[..]).collect();
        let nx: Vec<&[f32]> = next.iter().map(|v| &v[..]).collect();
        m.store(&o, &acts, &rew, &nx, false).unwrap();
    }
    m
}

fn bench_updates(c: &mut Criterion) {
    let mut group = c.benchmark_group("update_round");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(2));
    for (shape, dims) in [
        ("simple_1x4", vec![4]),
        ("ranger_poacher_uav_3x34", vec![34, 34, 34]),
    ] {
        for threads in [1, 2] {
            bench_one(
                &mut group,
                &format!("{shape}/threads_{threads}"),
                &dims,
                threads,
            );
        }
    }
    group.finish();
}

fn bench_one(group: &mut BenchmarkGroup<'_, WallTime>, name: &str, dims: &[usize], threads: usize) {
    let mut m = warmed_learner(dims, threads);
    let mut step = 0u64;
    // A plain timing as well, so the number is printed even under `--bench` filters.
    let rounds = 30;
    let t0 = Instant::now();
    for _ in 0..rounds {
        step += 100;
        black_box(m.update(step).expect("warmed up"));
    }
    eprintln!(
        "{name}: {:.3} ms per update round (mean of {rounds})",
        t0.elapsed().as_secs_f64() * 1e3 / rounds as f64
    );
    group.bench_function(name, |b| {
        b.iter(|| {
            step += 100;
            black_box(m.update(step).expect("warmed up"))
        })
    });
}

criterion_group!(benches, bench_updates);
criterion_main!(benches);
