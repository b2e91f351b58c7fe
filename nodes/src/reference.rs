//! The parameter reference in the README, made from the declarations themselves
//! (`nodes/tests/readme.rs` checks that the README holds it as it is now).

use maddpg_learn::settings::TrainParams;
use maddpg_params::{Params, markdown_table};
use maddpg_world::GameName;

use crate::policy::PolicyParams;
use crate::simulator::SimulatorParams;
use crate::trainer::TrainerParams;

/// The README's parameter section: a table per node, training parameters with the
/// ranger_poacher_uav defaults (and simple's where they differ).
pub fn parameter_reference() -> String {
    let rpu = TrainParams::specs(GameName::DEFAULT);
    let simple = TrainParams::specs(GameName::Simple);
    let differ: Vec<String> = rpu
        .iter()
        .zip(&simple)
        .filter(|(r, s)| r.default != s.default && r.name != "scenario")
        .map(|(_, s)| format!("`{}` {}", s.name, s.default))
        .collect();
    let flags: Vec<String> = rpu
        .iter()
        .filter(|s| s.flag)
        .map(|s| format!("`--{}`", s.flag_name()))
        .collect();
    format!(
        "Training parameters (`maddpg train`, the trainer node, `launch --set`): defaults of \
         ranger_poacher_uav; simple has {}. Named flags of `maddpg train`: {} (every other: \
         `-p name=value`).\n\n{}\nThe trainer node's own:\n\n{}\nThe simulator node:\n\n{}\n\
         The policy node:\n\n{}",
        differ.join(", "),
        flags.join(", "),
        markdown_table(&rpu),
        markdown_table(&TrainerParams::specs(())),
        markdown_table(&SimulatorParams::specs(())),
        markdown_table(&PolicyParams::specs(())),
    )
}
