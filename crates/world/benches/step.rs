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

/// The original's measured cost per environment step (numpy), in microseconds, of the
/// games it has.
const ORIGINAL_US: [(GameName, f64); 2] = [
    (GameName::Simple, 25.0),
    (GameName::RangerPoacherUav, 2100.0),
];

fn original_us(game: GameName) -> Option<f64> {
    ORIGINAL_US
        .iter()
        .find(|(g, _)| *g == game)
        .map(|(_, us)| *us)
}

/// Controls that change every step so nothing is constant-folded.
fn controls(t: usize, n: usize, out: &mut [Control]) {
    for (i, c) in out.iter_mut().enumerate().take(n) {
        let a = (t * 7 + i * 13) as f64 * 0.37;
        *c = Control(Vec2::new(a.sin(), a.cos()));
    }
}

/// One step of `env` (the `t`-th, counted here) under [`controls`] written to `u`; a new
/// episode when one ends.
fn advance(env: &mut Env, t: &mut usize, u: &mut [Control]) {
    *t += 1;
    controls(*t, u.len(), u);
    if env.step(black_box(&*u)).episode_over {
        env.reset();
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
    group.bench_function("step", |b| b.iter(|| advance(&mut env, &mut t, &mut u)));
    group.bench_function("step+observe_all", |b| {
        b.iter(|| {
            advance(&mut env, &mut t, &mut u);
            for (i, o) in obs.iter_mut().enumerate() {
                env.observe(AgentId(i), o);
            }
            black_box(&obs);
        })
    });
    group.finish();
    if let Some(us) = original_us(game) {
        eprintln!("{game}: the original (numpy) cost {us} us per step, {ORIGINAL_PROVENANCE}");
    }
}

fn benches(c: &mut Criterion) {
    for game in GameName::ALL {
        bench_game(c, game, game.spec().defaults.max_episode_len);
    }
}

criterion_group!(step, benches);
criterion_main!(step);
