//! `ros2 run maddpg_nodes policy`: the policy node, which drives one agent: its observation in, its cmd_vel out
//! (the same node as `maddpg node policy`).

fn main() -> std::process::ExitCode {
    maddpg_nodes::executable::main(maddpg_nodes::NodeKind::Policy)
}
