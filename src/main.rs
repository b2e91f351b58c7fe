//! `maddpg`: the one command-line program. Subcommands only; the work is in the crates.

mod act_cmd;
mod benchmark_cmd;
mod eval_cmd;
mod exit;
mod export_cmd;
mod graph_cmd;
mod render_cmd;
mod reproduce_cmd;
mod security_cmd;
mod train_cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "maddpg",
    version,
    about = "MADDPG for the particle-world games: train, evaluate, render"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train MADDPG in process (game and learner in one loop) and write a run folder.
    Train(train_cmd::TrainArgs),
    /// Play episodes with trained or built-in teams: outcome rates and returns with 95% intervals.
    Eval(eval_cmd::EvalArgs),
    /// Play episodes with built-in policies and write them as an animated GIF.
    Render(render_cmd::RenderArgs),
    /// The learning benchmark: both games over several seeds, curves, times, and
    /// ranger_poacher_uav against the scripted baselines.
    Benchmark(benchmark_cmd::BenchmarkArgs),
    /// The whole assignment: every experiment over several seeds, plots, GIFs and report.md.
    Reproduce(reproduce_cmd::ReproduceArgs),
    /// One agent's deterministic control for one observation, from a policy file (JSON).
    Act(act_cmd::ActArgs),
    /// Write a run's actors as ONNX models, policy/<agent>.onnx (training writes them too).
    Export(export_cmd::ExportArgs),
    /// Train (or deploy) through the ROS 2 graph: trainer, simulator and one policy node per
    /// agent as separate processes on the local DDS domain, from a preset in params/.
    Launch(graph_cmd::LaunchArgs),
    /// Run one ROS 2 node (simulator, policy or trainer), e.g. from your own launch file.
    Node(graph_cmd::NodeArgs),
    /// SROS2 keystores and enclaves (DDS Security) for the graph, without the Python tools.
    Security(security_cmd::SecurityArgs),
}

fn main() -> ExitCode {
    maddpg_nodes::executable::end_on_closed_pipe();
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(args) => render_cmd::render(args),
        Command::Train(args) => train_cmd::train(args),
        Command::Eval(args) => eval_cmd::eval(args),
        Command::Benchmark(args) => benchmark_cmd::benchmark(args),
        Command::Reproduce(args) => reproduce_cmd::run(args),
        Command::Act(args) => act_cmd::act(args),
        Command::Export(args) => export_cmd::export(args),
        Command::Launch(args) => graph_cmd::launch(args),
        Command::Node(args) => graph_cmd::node(args),
        Command::Security(args) => security_cmd::security(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!(
                "error: {}",
                maddpg_nodes::executable::error_chain(e.as_ref())
            );
            ExitCode::from(exit::status_of(&e))
        }
    }
}
