"""Checks a run folder's ONNX actors (run by tests/onnx.rs) with tools we did not write.

usage: python check_models.py RUN MADDPG_BINARY EXPECTED

EXPECTED is JSON: {"agents": [...], "head": "gumbel" or "tanh", "speeds": {agent: m/s}},
what the run was trained with and the world's command speeds. RUN/policy holds exactly
a model per agent; for each, onnx.checker (full check) accepts it; its metadata names
the game, agent, layout, the trained head and units; onnxruntime runs it on seeded random
observations with batches of 1, 8 and 1024 (the batch dimension is dynamic), and its
`control` equals `maddpg act`'s for the same observation within 1e-5, and `velocity` is
`control` times the world's command speed. Prints one JSON line:
{"results": [[name, ok, detail]...], "timings": {...}}; exits 1 if a result failed.
Runs no DDS.
"""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort

run, binary, expected = Path(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3])
results = []
timings = {}


def add(name, ok, detail=""):
    results.append([name, bool(ok), str(detail)[:400]])


models = sorted((run / "policy").glob("*.onnx"))
add("policy/ holds exactly a model per agent", sorted(m.stem for m in models) == sorted(expected["agents"]), [m.name for m in models])
for path in models:
    agent = path.stem
    model = onnx.load(path)
    try:
        onnx.checker.check_model(model, full_check=True)
        add(f"{agent}: onnx.checker accepts it", True)
    except onnx.checker.ValidationError as e:
        add(f"{agent}: onnx.checker accepts it", False, e)
    meta = {p.key: p.value for p in model.metadata_props}
    want = ["game", "agent", "agent_id", "obs_dim", "observation_layout", "actor_head", "command_speed", "units"]
    add(f"{agent}: metadata says {', '.join(want)}", all(meta.get(k) for k in want) and meta["agent"] == agent, meta)
    add(f"{agent}: the trained head ({expected['head']})", meta.get("actor_head") == expected["head"], meta.get("actor_head"))
    opset = [o.version for o in model.opset_import if o.domain in ("", "ai.onnx")]
    add(f"{agent}: a fixed opset (17)", opset == [17], opset)
    dims = [d.dim_param or d.dim_value for d in model.graph.input[0].type.tensor_type.shape.dim]
    n = int(meta.get("obs_dim", 0))
    add(f"{agent}: input obs [batch, {n}] with a dynamic batch", model.graph.input[0].name == "obs" and dims == ["batch", n], dims)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(12345)
    worst, worst_velocity = 0.0, 0.0
    speed = expected["speeds"][agent]
    for batch in (1, 8, 1024):
        obs = rng.normal(size=(batch, n)).astype(np.float32)
        control, velocity = session.run(["control", "velocity"], {"obs": obs})
        add(f"{agent}: a batch of {batch} gives [{batch}, 2] controls and velocities", control.shape == (batch, 2) and velocity.shape == (batch, 2), (control.shape, velocity.shape))
        worst_velocity = max(worst_velocity, float(np.max(np.abs(velocity - control * np.float32(speed)))))
        if batch == 8:
            for k in range(batch):
                out = subprocess.run(
                    [binary, "act", "--policy", str(run), "--agent", agent, "--obs", ",".join(repr(float(x)) for x in obs[k])],
                    capture_output=True, text=True, check=True,
                )
                u = np.array(json.loads(out.stdout)["control"], dtype=np.float64)
                worst = max(worst, float(np.max(np.abs(u - control[k]))))
    add(f"{agent}: onnxruntime's control equals maddpg act's within 1e-5", worst <= 1e-5, f"largest difference {worst:.3g}")
    add(f"{agent}: velocity is control times the world's command speed ({speed:.4g} m/s)", worst_velocity <= 1e-6, f"largest difference {worst_velocity:.3g}")
    # One inference per batch size, timed over repeats (not asserted: a figure for the note).
    for batch in (1, 1024):
        obs = rng.normal(size=(batch, n)).astype(np.float32)
        session.run(["control"], {"obs": obs})
        repeats = 2000 if batch == 1 else 200
        start = time.perf_counter()
        for _ in range(repeats):
            session.run(["control"], {"obs": obs})
        timings[f"{agent} onnxruntime batch {batch} (us)"] = round((time.perf_counter() - start) / repeats * 1e6, 2)
    start = time.perf_counter()
    subprocess.run([binary, "act", "--policy", str(run), "--agent", agent, "--obs", ",".join(["0"] * n)], capture_output=True, check=True)
    timings[f"{agent} maddpg act, one process (us)"] = round((time.perf_counter() - start) * 1e6, 1)
    timings[f"{agent} file bytes"] = path.stat().st_size

print(json.dumps({"results": results, "timings": timings}), flush=True)
sys.exit(0 if all(ok for _, ok, _ in results) else 1)
