//! `ros2 run maddpg_nodes trainer`: the trainer node, which learns from the simulators' transitions and publishes the weights
//! (the same node as `maddpg node trainer`).

fn main() -> std::process::ExitCode {
    maddpg_nodes::executable::main(maddpg_nodes::NodeKind::Trainer)
}
