//! One full update round (every agent: targets, critic step, actor step,
//! soft updates) at batch 1024 for the `simple` and ranger_poacher_uav
//! shapes, with the round's two batch halves on one thread and on two, and
//! beside it the round's GEMM floor measured in the same run, the crate's and numpy's
//! BLAS's (`maddpg_experiments::speed`, what `maddpg benchmark` prints too).

use std::hint::black_box;
use std::time::Duration;

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};
use maddpg_experiments::speed::{self, Effort, RoundSpeed};
use maddpg_learn::settings::TrainParams;
use maddpg_learn::{Config, Maddpg};
use maddpg_world::GameName;

fn bench_updates(c: &mut Criterion) {
    eprintln!("this machine: {}", speed::machine());
    let mut group = c.benchmark_group("update_round");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(2));
    for game in GameName::ALL {
        let config = TrainParams::for_game(game).learner_config();
        let dims = game.obs_dims();
        let shape = format!("{game}_{}x{}", dims.len(), dims[0]);
        // A plain timing as well, so the numbers are printed even under `--bench` filters.
        let s = RoundSpeed::measure(dims, &config, Effort::FULL).expect("valid shapes");
        eprintln!(
            "{shape}: {:.3} ms per update round on 1 thread, {} on 2 (mean of {}); sgemm floor of its products {:.3} ms on 1 thread (all products {:.3} ms); round / floor {:.2}",
            s.one_thread * 1e3,
            s.two_threads
                .map_or("-".into(), |t| format!("{:.3} ms", t * 1e3)),
            Effort::FULL.rounds,
            s.floor.sgemm_seconds() * 1e3,
            s.floor.all_seconds() * 1e3,
            s.over_floor().unwrap_or(f64::NAN)
        );
        eprintln!(
            "{shape}: {}",
            speed::blas_floor_line(dims, &config, Effort::FULL.product_reps, &s)
        );
        for threads in [1, 2] {
            let config = Config {
                update_threads: threads,
                ..config.clone()
            };
            let m = speed::warmed_learner(dims, config).expect("valid shapes");
            bench_one(&mut group, &format!("{shape}/threads_{threads}"), m);
        }
    }
    group.finish();
}

fn bench_one(group: &mut BenchmarkGroup<'_, WallTime>, name: &str, mut m: Maddpg) {
    let every = m.config().update_every;
    let mut step = 0u64;
    group.bench_function(name, |b| {
        b.iter(|| {
            step += every;
            black_box(m.update(step).expect("warmed up"))
        })
    });
}

criterion_group!(benches, bench_updates);
criterion_main!(benches);
