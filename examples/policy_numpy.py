#!/usr/bin/env python3
"""Run a policy trained by `maddpg train` with numpy alone: no Rust, no ROS.

    python3 examples/policy_numpy.py runs/ranger_poacher_uav-001 ranger 0.1,0.2,...

Prints the agent's deterministic control u = (ux, uy) for one observation (the network
input: the 34 values of ranger_poacher_uav, the 4 of simple, in the order the world
crate's `Observation::encode` writes them). The file format is documented in the README:
per agent, `<agent>.fc<l>.weight` ([fan_in, fan_out], f32) and `<agent>.fc<l>.bias`;
hidden layers relu(x W + b), the last linear; metadata says the head.
"""

import json
import struct
import sys
from pathlib import Path

try:
    import numpy as np
except ImportError:
    # A stock Python has no numpy: say what to do instead of showing a traceback.
    print(
        "policy_numpy.py needs numpy, which this Python does not have; "
        "install it with: python3 -m pip install numpy",
        file=sys.stderr,
    )
    sys.exit(2)


def load(path):
    """The tensors and metadata of a safetensors file."""
    path = Path(path)
    if path.is_dir():
        path = path / "policy.safetensors"
    raw = path.read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    meta = header.pop("__metadata__", {})
    data = raw[8 + n :]
    tensors = {}
    for name, info in header.items():
        if info["dtype"] != "F32":
            raise ValueError(f"{path}: tensor {name} is {info['dtype']}, expected F32")
        start, end = info["data_offsets"]
        tensors[name] = np.frombuffer(data[start:end], dtype="<f4").reshape(info["shape"])
    return tensors, meta


def control(tensors, meta, agent, obs):
    """The deterministic control of `agent` for `obs`: a name from the metadata, or the
    same with '_' for ' ' (`agent_0` names the file's `agent 0`, as in `maddpg act`)."""
    agents = json.loads(meta["agents"])
    by_name = {a.replace(" ", "_"): a for a in agents}
    name = by_name.get(agent.replace(" ", "_"))
    if name is None:
        raise ValueError(f"unknown agent {agent!r}; the file's agents: {', '.join(by_name)}")
    agent = name
    x = np.asarray(obs, dtype=np.float32)
    layers = sum(1 for k in tensors if k.startswith(agent + ".") and k.endswith(".weight"))
    for l in range(layers):
        w = tensors[f"{agent}.fc{l}.weight"]
        b = tensors[f"{agent}.fc{l}.bias"]
        x = x @ w + b
        if l < layers - 1:
            x = np.maximum(x, 0.0)
    if meta["actor_head"] == "gumbel":
        e = np.exp(x - x.max())
        a = e / e.sum()
        return np.array([a[1] - a[2], a[3] - a[4]], dtype=np.float32)
    return np.tanh(x).astype(np.float32)


def main():
    if len(sys.argv) != 4:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        sys.exit(2)
    tensors, meta = load(sys.argv[1])
    obs = [float(v) for v in sys.argv[3].split(",")]
    try:
        u = control(tensors, meta, sys.argv[2], obs)
    except ValueError as e:
        print(f"policy_numpy.py: {e}", file=sys.stderr)
        sys.exit(2)
    print(json.dumps({"control": [float(v) for v in u]}))


if __name__ == "__main__":
    main()
