//! `ros2 run maddpg_nodes simulator`: the simulator node, which steps the game and publishes every agent's observation and odometry
//! (the same node as `maddpg node simulator`).

fn main() -> std::process::ExitCode {
    maddpg_nodes::executable::main(maddpg_nodes::NodeKind::Simulator)
}
