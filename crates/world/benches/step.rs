//! World steps per second for both games on one core, beside the original's cost per step.
//!
//! `cargo bench -p maddpg-world --bench step`. The original numpy code's cost per step
//! ([`original_us`]) is printed beside, with where it was measured ([`ORIGINAL_PROVENANCE`]):
//! not by this bench nor in the same run, so a ratio of it to this bench's figures holds
//! only on that machine.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use maddpg_world::{AgentId, Control, Env, GameName, Vec2};

/// Where and when [`original_us`] was measured.
const ORIGINAL_PROVENANCE: &str = "measured with the original code (numpy MPE) on the project's \
     2-core machine, where assets/reference/original-curves.csv was made, on an earlier \
     occasion (../shared/SCENARIO.md, 'Reference results measured here')";

/// The original's measured cost per environment step (numpy), in microseconds.
fn original_us(game: GameName) -> f64 {
    match game {
        GameName::Simple => 25.0,
        GameName::RangerPoacherUav => 2100.0,
    }
}

/// Controls that change every step so nothing is constant-folded.
fn controls(t: usize, n: usize, out: &mut [Control]) {
    for (i, c) in out.iter_mut().enumerate().take(n) {
        let a = (t * 7 + i * 13) as f64 * 0.37;
        *c = Control(Vec2::new(a.sin(), a.cos()));
    }
}

fn bench_game(c: &mut Criterion, game: GameName, max_len: u32) {
    let mut group = c.benchmark_group(game.as_str());
    group.throughput(Throughput::Elements(1));
    let mut env = Env::new(game, 0, max_len);
    let n = env.n_agents();
    let mut u = vec![Control::ZERO; n];
    let mut obs: Vec<Vec<f64>> = game.obs_dims().iter().map(|&d| vec![0.0; d]).collect();
    let mut t = 0usize;
    group.bench_function("step", |b| {
        b.iter(|| {
            t += 1;
            controls(t, n, &mut u);
            if env.step(black_box(&u)).episode_over {
                env.reset();
            }
        })
    });
    group.bench_function("step+observe_all", |b| {
        b.iter(|| {
            t += 1;
            controls(t, n, &mut u);
            if env.step(black_box(&u)).episode_over {
                env.reset();
            }
            for (i, o) in obs.iter_mut().enumerate() {
                env.observe(AgentId(i), o);
            }
            black_box(&obs);
        })
    });
    group.finish();
    eprintln!(
        "{}: the original (numpy) cost {} us per step, {ORIGINAL_PROVENANCE}",
        game,
        original_us(game)
    );
}

fn benches(c: &mut Criterion) {
    bench_game(c, GameName::Simple, 25);
    bench_game(c, GameName::RangerPoacherUav, 50);
}

criterion_group!(step, benches);
criterion_main!(step);
