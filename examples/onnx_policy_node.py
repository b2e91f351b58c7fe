"""A drop-in policy node without Rust: rclpy drives one agent with its exported ONNX actor.

usage: python examples/onnx_policy_node.py RUN/policy/<agent>.onnx [--ros-args ...]

The agent, game and observation layout come from the model's metadata. The node
subscribes to `<agent>/observation` (`maddpg_msgs/msg/AgentObservation`, relative to its
namespace, as the simulator publishes it) and answers each one on `<agent>/cmd_vel` with
a `geometry_msgs/msg/TwistStamped` carrying the observation's stamp and frame and the
model's `velocity` (m/s, world frame): what our Rust policy node does with
`-p explore:=false`. Needs rclpy and `maddpg_msgs` (built from `msgs/`), numpy and
onnxruntime. `tests/interop.rs` runs it as the UAV of a lock-step episode and checks
every command against the Rust policy's for the same observation.
"""

import sys

import numpy as np
import onnxruntime as ort
import rclpy
import rclpy.executors
import rclpy.utilities
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from maddpg_msgs.msg import AgentObservation


AGENTS = {"ranger_poacher_uav": 3, "simple": 1}
ANIMALS = {"ranger_poacher_uav": 8, "simple": 1}


def network_input(obs, game, agent_id, n):
    """The network input of an observation message, in the model's `observation_layout`
    (`GameObservation::encode` in crates/world): a ValueError for a message this agent's
    model cannot take (another agent's, another game's, wrong counts, values not finite)."""
    if obs.scenario != game or obs.agent_id != agent_id:
        raise ValueError(f"an observation of {obs.scenario} agent {obs.agent_id}; this node drives {game} agent {agent_id}")
    if len(obs.animals) != ANIMALS[game]:
        raise ValueError(f"{len(obs.animals)} animals; {game} has {ANIMALS[game]}")
    x = np.zeros(n, dtype=np.float64)
    p, v = obs.position, obs.velocity
    if game == "simple":
        landmark = obs.animals[0]
        x[:] = [v.x, v.y, landmark.x - p.x, landmark.y - p.y]
    else:
        x[:4] = [p.x, p.y, v.x, v.y]
        # The others' slots are in id order, skipping the observer, whatever the message's order.
        slots = [j for j in range(AGENTS[game]) if j != agent_id]
        if sorted(o.id for o in obs.others) != slots:
            raise ValueError(f"others {[o.id for o in obs.others]}; expected each of {slots} once")
        for other in obs.others:
            if other.visible:
                slot = 4 + 7 * slots.index(other.id)
                x[slot:slot + 4] = [other.position.x - p.x, other.position.y - p.y, other.velocity.x, other.velocity.y]
                x[slot + 4 + other.id] = 1.0
        base = 4 + 7 * len(slots)
        for k, a in enumerate(obs.animals):
            x[base + 2 * k:base + 2 * k + 2] = [a.x - p.x, a.y - p.y]
    x = x.astype(np.float32)
    if not np.all(np.isfinite(x)):
        raise ValueError("a value that is not finite as float32")
    return x


class OnnxPolicy(Node):
    def __init__(self, model_path):
        session = ort.InferenceSession(model_path, providers=["CPUExecutionProvider"])
        meta = session.get_modelmeta().custom_metadata_map
        self.agent, self.game, self.n = meta["agent"], meta["game"], int(meta["obs_dim"])
        self.agent_id = int(meta["agent_id"])
        self.refused = 0
        super().__init__("policy", namespace=None)
        self.session = session
        # As our policy node: observations best effort (the lock-step simulator sends an
        # unanswered one again), commands reliable.
        best_effort = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.cmd_vel = self.create_publisher(TwistStamped, f"{self.agent}/cmd_vel", 10)
        self.create_subscription(AgentObservation, f"{self.agent}/observation", self.answer, best_effort)
        self.get_logger().info(f"driving {self.agent} of {self.game} with {model_path}")

    def answer(self, obs):
        # A message that cannot be acted on is refused (told at the 1st, 2nd, 4th, ...),
        # never the end of the node.
        try:
            x = network_input(obs, self.game, self.agent_id, self.n)[None, :]
        except ValueError as e:
            self.refused += 1
            if self.refused & (self.refused - 1) == 0:
                self.get_logger().warning(f"refused an observation: {e} ({self.refused} so far)")
            return
        (velocity,) = self.session.run(["velocity"], {"obs": x})
        cmd = TwistStamped()
        cmd.header = obs.header
        cmd.twist.linear.x, cmd.twist.linear.y = float(velocity[0, 0]), float(velocity[0, 1])
        self.cmd_vel.publish(cmd)


def main():
    args = rclpy.utilities.remove_ros_args(sys.argv)
    if len(args) != 2:
        sys.exit(__doc__.strip().splitlines()[2])
    rclpy.init()
    node = OnnxPolicy(args[1])
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
