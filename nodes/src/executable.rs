//! A node run from a command line: `ros2 run maddpg_nodes <kind> [--list-params]
//! [--ros-args ...]` (the executables of the colcon package, `src/bin/`) and
//! `maddpg node <kind> ...` both come here, so the two start, stop and fail alike.

use std::error::Error;
use std::ffi::OsString;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::NodeKind;
use crate::dds::NodeError;

/// Set on Ctrl-C or SIGTERM: every node polls it and ends its run cleanly (a trainer
/// writes its checkpoint). `ros2 launch` stops a node with SIGINT, then SIGTERM.
static STOP: AtomicBool = AtomicBool::new(false);

/// The flag a node (or a launcher) stops on, set by Ctrl-C or SIGTERM from now on.
pub fn stop_on_signal() -> Result<&'static AtomicBool, ctrlc::Error> {
    ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst))?;
    Ok(&STOP)
}

/// Runs the node until it is done or stopped; with `list_params`, prints every
/// parameter with the value it would run with (a commented ROS 2 parameter file)
/// instead, opening no DDS.
pub fn run(kind: NodeKind, list_params: bool, ros_args: Vec<OsString>) -> Result<(), NodeError> {
    let env = crate::RosEnv::from_env().map_err(crate::StartupError::from)?;
    if list_params {
        print!("{}", kind.parameter_reference(ros_args, env)?);
        return Ok(());
    }
    let stop = stop_on_signal().map_err(|e| NodeError::Run(format!("cannot catch Ctrl-C: {e}")))?;
    kind.run(ros_args, stop)
}

/// Makes a reader that goes away (`simulator --list-params | head -1`) end the program
/// as it ends any Unix tool, instead of a panic in `println!`: Rust ignores SIGPIPE
/// unless told not to. Call first in `main`, before any thread starts.
pub fn end_on_closed_pipe() {
    // SAFETY: setting a signal's disposition to its default, before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// The exit status for a node's error, as `maddpg` gives it: 1 for a failure while
/// running (DDS, a timeout, the disk), 2 for input that cannot be used.
pub fn exit_status(e: &NodeError) -> u8 {
    if e.is_runtime_failure() { 1 } else { 2 }
}

/// The error and its causes on one line, leaving out a cause whose text the message
/// before it already holds.
pub fn error_chain(e: &(dyn Error + 'static)) -> String {
    let mut text = String::new();
    let mut cause = Some(e);
    while let Some(c) = cause {
        let part = c.to_string();
        if !text.contains(&part) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&part);
        }
        cause = c.source();
    }
    text
}

fn usage(kind: NodeKind) -> String {
    let name = kind.default_name();
    format!(
        "The maddpg {name} node (ROS 2).\n\n\
         Usage: {name} [--list-params] [--ros-args -p NAME:=VALUE --params-file FILE -r __ns:=/NS -r __node:=NAME ...]\n\n\
         --list-params  print every parameter with the value it would run with, and exit\n\
         -h, --help     print this\n\n\
         The README's parameter tables list every parameter; ROS_DOMAIN_ID and\n\
         ROS_AUTOMATIC_DISCOVERY_RANGE choose the DDS domain and reach.\n"
    )
}

/// `main` of a node executable: reads the process's arguments, runs, and on an error
/// prints it and returns its exit status.
pub fn main(kind: NodeKind) -> ExitCode {
    end_on_closed_pipe();
    let mut args: Vec<OsString> = std::env::args_os().skip(1).collect();
    // Only before --ros-args: after it every word is a ROS argument.
    let ours = args
        .iter()
        .position(|a| a == "--ros-args")
        .unwrap_or(args.len());
    if args[..ours].iter().any(|a| a == "--help" || a == "-h") {
        print!("{}", usage(kind));
        return ExitCode::SUCCESS;
    }
    let list_params = match args[..ours].iter().position(|a| a == "--list-params") {
        Some(i) => {
            args.remove(i);
            true
        }
        None => false,
    };
    match run(kind, list_params, args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{}: error: {}", kind.default_name(), error_chain(&e));
            ExitCode::from(exit_status(&e))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("reading params.yaml: {0}")]
    struct Outer(#[source] std::io::Error);

    #[test]
    fn the_chain_leaves_out_a_cause_already_said() {
        let inner = std::io::Error::other("no such file");
        assert_eq!(
            error_chain(&Outer(inner)),
            "reading params.yaml: no such file"
        );
        #[derive(Debug, thiserror::Error)]
        #[error("cannot start")]
        struct Bare(#[source] std::io::Error);
        let e = Bare(std::io::Error::other("disk full"));
        assert_eq!(error_chain(&e), "cannot start: disk full");
    }

    #[test]
    fn input_errors_exit_2_and_running_ones_1() {
        assert_eq!(exit_status(&NodeError::Timeout("no simulator".into())), 1);
        let bad = NodeError::Param {
            name: "rate".into(),
            message: "must be positive".into(),
        };
        assert_eq!(exit_status(&bad), 2);
    }
}
