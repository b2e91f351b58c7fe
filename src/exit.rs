//! The exit status of a failed command, as command-line tools give it: 2 for input from
//! outside that cannot be used (arguments, parameter files, checkpoints and policy files
//! of the wrong kind), 1 for a failure while running (the disk, DDS, a node that never
//! appeared).

use maddpg_experiments::reproduce::ReproduceError;
use maddpg_learn::policy_file::PolicyFileError;
use maddpg_learn::run::RunError;
use maddpg_nodes::dds::NodeError;
use maddpg_nodes::launch::LaunchError;

/// Exit status for input that cannot be used.
pub(crate) const BAD_INPUT: u8 = 2;
/// Exit status for a failure while running.
pub(crate) const RUNTIME_FAILURE: u8 = 1;

/// The first cause in the error's chain that says which it is decides: a run folder,
/// plot or policy file that could not be written, a DDS or run failure of a node, a node
/// of a launch that failed, or an I/O error the crates pass on as it is (a GIF that
/// cannot be created) give 1; every other error the crates raise refuses input, 2.
pub(crate) fn status_of(e: &anyhow::Error) -> u8 {
    for cause in e.chain() {
        let runtime = if let Some(r) = cause.downcast_ref::<RunError>() {
            r.is_write_failure()
        } else if let Some(p) = cause.downcast_ref::<PolicyFileError>() {
            p.is_write_failure()
        } else if let Some(n) = cause.downcast_ref::<NodeError>() {
            n.is_runtime_failure()
        } else if let Some(l) = cause.downcast_ref::<LaunchError>() {
            // A node that failed or was stopped while the graph ran; a plan refused
            // before any node started is input.
            matches!(l, LaunchError::Child(_))
        } else if let Some(r) = cause.downcast_ref::<ReproduceError>() {
            match r {
                ReproduceError::Plot(_) | ReproduceError::Reference { .. } => true,
                // The others say which they are further down the chain, or are input.
                _ => continue,
            }
        } else if cause.downcast_ref::<std::io::Error>().is_some() {
            true
        } else {
            continue;
        };
        return if runtime { RUNTIME_FAILURE } else { BAD_INPUT };
    }
    BAD_INPUT
}
