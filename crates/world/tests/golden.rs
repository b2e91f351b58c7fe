//! Replays every trajectory recorded from the original Python code and matches it.
//!
//! The vectors live in `tests/golden/` (copied from the project's shared folder);
//! `GOLDEN_DIR` points the test elsewhere. A missing or empty folder is a failure.

use std::path::{Path, PathBuf};

use maddpg_world::games::ranger_poacher_uav::{N_ANIMALS, RangerPoacherUav};
use maddpg_world::{AgentId, Control, Game, GameName, Vec2};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn golden_dir() -> PathBuf {
    match std::env::var_os("GOLDEN_DIR") {
        Some(d) => PathBuf::from(d),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden"),
    }
}

fn golden_files() -> Vec<PathBuf> {
    let dir = golden_dir();
    let entries = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("golden folder {} cannot be read: {e}", dir.display()));
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    assert!(
        !files.is_empty(),
        "golden folder {} holds no .json files",
        dir.display()
    );
    files
}

fn load(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn vec2(v: &Value) -> Vec2 {
    Vec2::new(f(&v[0]), f(&v[1]))
}

/// The recorded list `v`, each item read by `item`.
fn list<T>(v: &Value, item: impl Fn(&Value) -> T) -> Vec<T> {
    v.as_array().expect("array").iter().map(item).collect()
}

fn floats(v: &Value) -> Vec<f64> {
    list(v, f)
}

fn bools(v: &Value) -> Vec<bool> {
    list(v, |b| b.as_bool().unwrap())
}

/// The capture counters (`landmark_poacher_collision_time`) of a recorded state.
fn counters(state: &Value) -> Vec<u32> {
    list(&state["landmark_poacher_collision_time"], |c| {
        c.as_u64().unwrap() as u32
    })
}

/// A recorded state's bodies in the world's order: the agents, then the landmarks.
fn recorded_bodies(state: &Value) -> impl Iterator<Item = &Value> {
    state["agents"]
        .as_array()
        .unwrap()
        .iter()
        .chain(state["landmarks"].as_array().unwrap())
}

fn close(what: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= TOL,
        "{what}: got {got:e}, recorded {want:e} (diff {:e})",
        (got - want).abs()
    );
}

fn apply_bodies(world: &mut maddpg_world::World, state: &Value) {
    let recorded = recorded_bodies(state);
    let n = world.bodies.len();
    let mut count = 0;
    for (body, rec) in world.bodies.iter_mut().zip(recorded) {
        assert_eq!(body.name, rec["name"].as_str().unwrap(), "entity order");
        body.pos = vec2(&rec["p_pos"]);
        body.vel = vec2(&rec["p_vel"]);
        count += 1;
    }
    assert_eq!(count, n, "recorded entity count");
}

fn check_bodies(case: &str, world: &maddpg_world::World, state: &Value) {
    let recorded = recorded_bodies(state);
    for (body, rec) in world.bodies.iter().zip(recorded) {
        let (p, v) = (vec2(&rec["p_pos"]), vec2(&rec["p_vel"]));
        for k in 0..2 {
            close(
                &format!("{case} {} p_pos[{k}]", body.name),
                body.pos[k],
                p[k],
            );
            close(
                &format!("{case} {} p_vel[{k}]", body.name),
                body.vel[k],
                v[k],
            );
        }
    }
}

fn check_obs(case: &str, game: &dyn Game, obs: &Value) {
    let obs = obs.as_array().expect("obs list");
    assert_eq!(obs.len(), game.n_agents(), "{case}: observation count");
    for (i, want) in obs.iter().enumerate() {
        let want = floats(want);
        let mut got = vec![0.0; game.obs_dims()[i]];
        game.observe(AgentId(i), &mut got);
        assert_eq!(
            got.len(),
            want.len(),
            "{case}: agent {i} observation length"
        );
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            close(&format!("{case}: agent {i} obs[{k}]"), *g, *w);
        }
    }
}

fn check_progress(case: &str, game: &RangerPoacherUav, state: &Value) {
    assert_eq!(
        counters(state),
        game.capture_steps,
        "{case}: capture counters"
    );
    assert_eq!(
        bools(&state["landmark_caught"]),
        game.captured,
        "{case}: animals captured"
    );
    assert_eq!(
        state["poacher_caught_flag"].as_bool(),
        Some(game.poacher_caught),
        "{case}: poacher_caught_flag"
    );
    assert_eq!(
        state["was_poacher_caught"].as_bool(),
        Some(game.poacher_caught),
        "{case}: was_poacher_caught"
    );
    assert_eq!(
        state["was_animal_caught"].as_bool(),
        Some(game.captured.iter().any(|&c| c)),
        "{case}: was_animal_caught"
    );
}

enum Replay {
    Simple(Box<dyn Game>),
    Rpu(RangerPoacherUav),
}

impl Replay {
    fn game(&mut self) -> &mut dyn Game {
        match self {
            Replay::Simple(g) => g.as_mut(),
            Replay::Rpu(g) => g,
        }
    }
}

fn replay(path: &Path) -> usize {
    let case = path.file_name().unwrap().to_string_lossy().into_owned();
    let data = load(path);
    let name: GameName = data["scenario"].as_str().unwrap().parse().unwrap();
    let mut replay = match name {
        GameName::RangerPoacherUav => Replay::Rpu(RangerPoacherUav::new()),
        other => Replay::Simple(other.build()),
    };
    let initial = &data["initial"];
    apply_bodies(replay.game().world_mut(), initial);
    if let Replay::Rpu(g) = &mut replay {
        let mut c = [0u32; N_ANIMALS];
        c.copy_from_slice(&counters(initial));
        g.set_progress(c, initial["poacher_caught_flag"].as_bool().unwrap());
        check_progress(&format!("{case} initial"), g, initial);
    }
    check_obs(&format!("{case} initial"), replay.game(), &initial["obs"]);

    let steps = data["steps"].as_array().unwrap();
    assert!(!steps.is_empty(), "{case}: no steps");
    let n = replay.game().n_agents();
    let mut rewards = vec![0.0; n];
    for step in steps {
        let t = step["t"].as_u64().unwrap();
        let at = format!("{case} t={t}");
        let controls: Vec<Control> = list(&step["action"], |a| {
            Control::from_movement(&floats(a).try_into().expect("5-vector action"))
        });
        let game = replay.game();
        for (i, (u, want)) in controls
            .iter()
            .zip(step["u_force"].as_array().unwrap())
            .enumerate()
        {
            let got = game.world().control_force(i, *u);
            let want = vec2(want);
            close(&format!("{at} agent {i} u_force x"), got.x, want.x);
            close(&format!("{at} agent {i} u_force y"), got.y, want.y);
        }
        let report = game.step(&controls, &mut rewards);
        check_bodies(&at, game.world(), step);
        check_obs(&at, game, &step["obs"]);
        assert_eq!(rewards, floats(&step["reward"]), "{at}: rewards");
        assert_eq!(bools(&step["done"]), vec![report.done; n], "{at}: done");
        if let Replay::Rpu(g) = &replay {
            check_progress(&at, g, step);
        }
    }
    steps.len()
}

#[test]
fn golden_trajectories_match_the_original_step_for_step() {
    let files = golden_files();
    let mut steps = 0;
    for path in &files {
        steps += replay(path);
    }
    eprintln!("replayed {} golden files, {steps} steps", files.len());
}

#[test]
fn golden_reset_formula_matches_recorded_uniform_draws() {
    for path in golden_files() {
        let case = path.file_name().unwrap().to_string_lossy().into_owned();
        let data = load(&path);
        let name: GameName = data["scenario"].as_str().unwrap().parse().unwrap();
        let draws = floats(&data["reset_uniform_draws_after_seed"]);
        let mut game = name.build();
        let mut it = draws.iter().copied();
        let mut used = 0;
        game.reset(&mut || {
            used += 1;
            it.next()
                .unwrap_or_else(|| panic!("{case}: reset wanted more draws than recorded"))
        });
        assert_eq!(
            used,
            draws.len(),
            "{case}: reset used {used} draws, recorded {}",
            draws.len()
        );
        let initial = &data["initial"];
        let recorded = initial["agents"]
            .as_array()
            .unwrap()
            .iter()
            .chain(initial["landmarks"].as_array().unwrap());
        for (body, rec) in game.world().bodies.iter().zip(recorded) {
            assert_eq!(
                body.pos,
                vec2(&rec["p_pos"]),
                "{case}: {} reset position",
                body.name
            );
            assert_eq!(
                body.vel,
                vec2(&rec["p_vel"]),
                "{case}: {} reset velocity",
                body.name
            );
        }
        check_obs(&format!("{case} reset"), game.as_ref(), &initial["obs"]);
    }
}
