//! A curriculum in one run: `warm_start` naming a trainer parameter file trains that stage
//! first, inside the run's folder, with the run's seed, and starts from it.

use std::path::{Path, PathBuf};

use maddpg_learn::maddpg::{Algorithm, NetKind};
use maddpg_learn::run::{FIRST_STAGE_DIR, execute, params_yaml, read_checkpoint};
use maddpg_learn::settings::TrainParams;
use maddpg_world::GameName;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("curriculum-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Why `execute` refuses `run` in `dir`.
fn refusal(run: &TrainParams, dir: &Path) -> String {
    execute(run, dir, None, &mut ())
        .map(|_| ())
        .unwrap_err()
        .to_string()
}

fn tiny() -> TrainParams {
    TrainParams {
        episodes: 6,
        max_episode_len: 5,
        save_rate: 3,
        batch_size: 4,
        update_every: 5,
        hidden: vec![4, 4],
        ..TrainParams::for_game(GameName::RangerPoacherUav)
    }
}

#[test]
fn a_stage_file_is_trained_first_with_the_runs_seed_and_reused_when_done() {
    let dir = scratch("stages");
    // Stage 1: self-play, written as a parameter file (its seed is not the run's).
    let stage_file = dir.join("selfplay.yaml");
    std::fs::write(&stage_file, params_yaml(&tiny()).unwrap()).unwrap();
    // Stage 2: against the scripted poacher, from stage 1.
    let run = TrainParams {
        seed: 7,
        adv_policy: Algorithm::Scripted,
        warm_start: stage_file.display().to_string(),
        ..tiny()
    };
    let out = dir.join("run");
    std::fs::create_dir_all(&out).unwrap();
    execute(&run, &out, None, &mut ()).unwrap();

    let stage = read_checkpoint(&out.join(FIRST_STAGE_DIR)).unwrap();
    assert_eq!(stage.params.seed, 7, "the stage plays with the run's seed");
    assert_eq!(stage.params.adv_policy, Algorithm::Maddpg);
    assert_eq!(stage.log.episodes_done(), 6);
    let finished = read_checkpoint(&out).unwrap();
    assert_eq!(
        finished.params.warm_start, run.warm_start,
        "the run records the file it was asked for"
    );
    // The team started from stage 1's networks, not from fresh ones: a fresh run of the
    // same parameters without the warm start ends elsewhere.
    let fresh_dir = dir.join("fresh");
    std::fs::create_dir_all(&fresh_dir).unwrap();
    let fresh = TrainParams {
        warm_start: String::new(),
        ..run.clone()
    };
    execute(&fresh, &fresh_dir, None, &mut ()).unwrap();
    let fresh = read_checkpoint(&fresh_dir).unwrap();
    let actor =
        |ck: &maddpg_learn::run::Checkpoint| ck.learner.network(1, NetKind::Actor).unwrap().clone();
    assert_ne!(actor(&finished), actor(&fresh));

    // Run again into the same folder: the finished stage is reused as it is.
    let before = std::fs::read(out.join(FIRST_STAGE_DIR).join("checkpoint.json")).unwrap();
    execute(&run, &out, None, &mut ()).unwrap();
    let after = std::fs::read(out.join(FIRST_STAGE_DIR).join("checkpoint.json")).unwrap();
    assert_eq!(before, after);
    assert_eq!(
        actor(&read_checkpoint(&out).unwrap()),
        actor(&finished),
        "the same stage and seed give the same run"
    );
}

#[test]
fn a_stage_file_that_names_itself_is_refused() {
    let dir = scratch("loop");
    let file = dir.join("loop.yaml");
    let looping = TrainParams {
        warm_start: file.display().to_string(),
        ..tiny()
    };
    std::fs::write(&file, params_yaml(&looping).unwrap()).unwrap();
    let e = refusal(&looping, &dir);
    assert!(e.contains("already a stage of this run"), "{e}");
    assert!(
        !dir.join("warm_start").join("warm_start").exists(),
        "refused before nesting"
    );
}

#[test]
fn a_missing_stage_file_is_named() {
    let dir = scratch("missing");
    let run = TrainParams {
        warm_start: dir.join("nowhere.yaml").display().to_string(),
        ..tiny()
    };
    let e = refusal(&run, &dir);
    assert!(e.contains("nowhere.yaml"), "{e}");
}

#[test]
fn a_stage_that_cannot_start_the_run_is_refused_before_it_trains_and_another_is_not_overwritten() {
    let dir = scratch("unfit");
    // The stage plays the poacher's script, but the run trains the poacher.
    let stage_file = dir.join("scripted.yaml");
    let scripted = TrainParams {
        adv_policy: Algorithm::Scripted,
        ..tiny()
    };
    std::fs::write(&stage_file, params_yaml(&scripted).unwrap()).unwrap();
    let run = TrainParams {
        warm_start: stage_file.display().to_string(),
        ..tiny()
    };
    let e = refusal(&run, &dir);
    assert!(e.contains("agent 0") && e.contains("scripted.yaml"), "{e}");
    assert!(!dir.join(FIRST_STAGE_DIR).exists(), "nothing trained");

    // A stage folder that holds another stage's run is named, not trained over.
    let other_file = dir.join("other.yaml");
    std::fs::write(&other_file, params_yaml(&tiny()).unwrap()).unwrap();
    let first = TrainParams {
        warm_start: other_file.display().to_string(),
        adv_policy: Algorithm::Scripted,
        ..tiny()
    };
    execute(&first, &dir, None, &mut ()).unwrap();
    let longer = TrainParams {
        episodes: 9,
        ..tiny()
    };
    std::fs::write(&other_file, params_yaml(&longer).unwrap()).unwrap();
    let e = refusal(&first, &dir);
    assert!(
        e.contains("other parameters") && e.contains("move or delete"),
        "{e}"
    );
}
