"""The ONNX example node's encoder against the Rust one (run by tests/onnx.rs).

usage: python encode_check.py CASES.json

CASES.json lists {"game", "observation" (serde's JSON of an AgentObservation), "input"
(Rust's network input, float32)} entries. Each observation, as a real maddpg_msgs
message, must encode in examples/onnx_policy_node.py exactly as in Rust. Prints one JSON
line {"results": [[name, ok, detail]...]}; exits 1 if a result failed. Runs no DDS.
"""

import json
import sys
from pathlib import Path

import numpy as np

root = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(root / "examples"), str(root / "msgs" / "tests")]
from cdr_check import from_plain  # noqa: E402
from onnx_policy_node import network_input  # noqa: E402

from maddpg_msgs.msg import AgentObservation  # noqa: E402

cases = json.loads(Path(sys.argv[1]).read_text())
results = []
for game in sorted({c["game"] for c in cases}):
    mine = [c for c in cases if c["game"] == game]
    worst, hidden = 0.0, 0
    for c in mine:
        msg = from_plain(AgentObservation, c["observation"])
        want = np.array(c["input"], dtype=np.float32)
        got = network_input(msg, game, msg.agent_id, len(want))
        worst = max(worst, float(np.max(np.abs(got - want))))
        hidden += sum(not o.visible for o in msg.others)
    results.append([f"{game}: the example encodes {len(mine)} observations as Rust does", worst == 0.0, f"largest difference {worst}; {hidden} others not seen"])
try:
    msg = from_plain(AgentObservation, cases[0]["observation"])
    network_input(msg, cases[0]["game"], msg.agent_id + 1, len(cases[0]["input"]))
    results.append(["another agent's observation is refused", False, "accepted"])
except ValueError as e:
    results.append(["another agent's observation is refused", True, str(e)])
print(json.dumps({"results": results}), flush=True)
sys.exit(0 if all(ok for _, ok, _ in results) else 1)
