"""ROS tools first: does a graph that starts beside a running rclpy process reach it?

usage (inside ../shared/tools/isolated-net, with the Jazzy venv's python):
  python tools_first.py run MADDPG_BIN WORK_DIR N_TRAIN N_DEPLOY N_GRAPH_FIRST
  python tools_first.py probe MODE          (what `run` starts; MODE: train or deploy)

`run` makes N launches of each kind and prints one JSON line per launch and a summary:
- tools first, training (5 nodes) and deployment (4 nodes): the probe (an rclpy node
  subscribed to every agent's cmd_vel and odom and to /rosout, holding a parameter
  client for every node) is up before `maddpg launch` starts;
- graph first (training, then deployment, alternately): the probe starts once the
  launch says its agents are connected.
A launch passes when, within 5 s of the graph being up (the simulator's "agents
connected" line), the probe has had a message on every cmd_vel and odom topic, a /rosout
line from every node and an answer to list_parameters from every node (called once, as
soon as the service is ready, never again: as `ros2 param list` does). Graph first,
the 5 s count from the probe being ready instead. Times are
CLOCK_MONOTONIC, which the probe and the harness share.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

AGENTS = ["poacher", "ranger", "uav"]
# Seconds after the graph is up: 5 for the measurement; CI gives a loaded machine more
# (TOOLS_FIRST_LIMIT), since what it checks is that nothing is lost for good.
LIMIT = float(os.environ.get("TOOLS_FIRST_LIMIT", "5"))


def nodes(mode):
    policies = [f"/{a}/policy" for a in AGENTS]
    return ["/simulator"] + (["/trainer"] if mode == "train" else []) + policies


def probe(mode):
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from nav_msgs.msg import Odometry
    from rcl_interfaces.msg import Log
    from rcl_interfaces.srv import ListParameters
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = Node("tools_probe")
    seen = {}

    def mark(key):
        seen.setdefault(key, time.monotonic())

    subs = []
    for a in AGENTS:
        subs.append(node.create_subscription(
            TwistStamped, f"/{a}/cmd_vel", lambda m, a=a: mark(f"topic /{a}/cmd_vel"), 10))
        subs.append(node.create_subscription(
            Odometry, f"/{a}/odom", lambda m, a=a: mark(f"topic /{a}/odom"), 10))
    rosout_qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1000,
        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    loggers = {n.strip("/").replace("/", "."): n for n in nodes(mode)}

    def on_log(m):
        if m.name in loggers:
            mark(f"rosout {loggers[m.name]}")

    subs.append(node.create_subscription(Log, "/rosout", on_log, rosout_qos))
    clients = {n: node.create_client(ListParameters, f"{n}/list_parameters") for n in nodes(mode)}
    wanted = [f"topic /{a}/{t}" for a in AGENTS for t in ("cmd_vel", "odom")]
    wanted += [f"rosout {n}" for n in nodes(mode)] + [f"params {n}" for n in nodes(mode)]
    print("ready", flush=True)
    try:
        watch(node, clients, seen, wanted, mark)
    finally:
        # Whatever happened, the harness gets what was seen.
        print(json.dumps({"seen": seen, "wanted": wanted}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


def watch(node, clients, seen, wanted, mark):
    import rclpy
    from rcl_interfaces.srv import ListParameters

    pending = {}
    deadline = time.monotonic() + float(os.environ.get("PROBE_SECONDS", "25"))
    while time.monotonic() < deadline and not all(k in seen for k in wanted):
        for n, c in clients.items():
            key = f"params {n}"
            if key in seen:
                continue
            # One call per node once its service is ready, never repeated: what
            # `ros2 param list` does, so a reply that is lost is never answered.
            f = pending.get(n)
            if f is not None and f.done():
                if f.result() is not None and len(f.result().result.names) > 0:
                    mark(key)
            elif f is None and c.service_is_ready():
                pending[n] = c.call_async(ListParameters.Request())
        rclpy.spin_once(node, timeout_sec=0.05)


def start_probe(mode, stderr_path):
    p = subprocess.Popen(
        [sys.executable, __file__, "probe", mode],
        stdout=subprocess.PIPE, stderr=open(stderr_path, "w"), text=True)
    line = p.stdout.readline()
    assert line.strip() == "ready", f"probe said {line!r}"
    return p


def start_launch(binary, work, mode, k):
    out = work / f"launch-{k}"
    if mode == "train":
        # One world: the per-robot topics (cmd_vel, odometry of each agent) the tools hold.
        args = ["launch", "--worlds", "1", "--episodes", "100000", "--out", str(out / "run"),
                "--set", "max_episode_len:=25"]
    else:
        args = ["launch", "deploy", "--weights", str(work / "weights"), "--episodes", "1000"]
    out.mkdir(parents=True, exist_ok=True)
    log = open(out / "launch.log", "w")
    p = subprocess.Popen([binary] + args, stdout=log, stderr=subprocess.STDOUT,
                         start_new_session=True)
    return p, out / "launch.log"


def wait_up(log_path, launch, timeout=120.0):
    """The time the simulator says its agents are connected."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if "agents connected" in log_path.read_text(errors="replace"):
            return time.monotonic()
        if launch.poll() is not None:
            raise RuntimeError(f"launch exited {launch.returncode}: {log_path}")
        time.sleep(0.01)
    raise RuntimeError(f"no 'agents connected' in {timeout} s: {log_path}")


def stop(launch):
    try:
        os.killpg(launch.pid, signal.SIGINT)
        launch.wait(timeout=15)
    except subprocess.TimeoutExpired:
        os.killpg(launch.pid, signal.SIGKILL)
        launch.wait()
    except ProcessLookupError:
        pass


def one(binary, work, kind, mode, k):
    if kind == "tools_first":
        probe_p = start_probe(mode, work / f"probe-{k}.log")
        launch, log = start_launch(binary, work, mode, k)
        up = wait_up(log, launch)
        start = up
    else:
        launch, log = start_launch(binary, work, mode, k)
        up = wait_up(log, launch)
        probe_p = start_probe(mode, work / f"probe-{k}.log")
        start = time.monotonic()
    out, _ = probe_p.communicate(timeout=120)
    stop(launch)
    lines = out.strip().splitlines()
    if probe_p.returncode != 0 or not lines:
        tail = (work / f"probe-{k}.log").read_text(errors="replace")[-2000:]
        return {"kind": kind, "mode": mode, "launch": k, "ok": False,
                "missing_or_late": [f"the probe failed ({probe_p.returncode}): {tail}"],
                "worst_s": None, "slow": {}, "log": str(log)}
    report = json.loads(lines[-1])
    late = {w: (round(report["seen"][w] - start, 3) if w in report["seen"] else None)
            for w in report["wanted"]}
    missing = [w for w, t in late.items() if t is None or t > LIMIT]
    worst = max((t for t in late.values() if t is not None), default=None)
    slow = {w: t for w, t in late.items() if t is not None and t > 1.0}
    return {"kind": kind, "mode": mode, "launch": k, "ok": not missing,
            "missing_or_late": missing, "worst_s": worst, "slow": slow, "log": str(log)}


def run(binary, work, n_train, n_deploy, n_graph_first):
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    if n_deploy or n_graph_first:
        subprocess.run([binary, "train", "--out", str(work / "weights"), "--episodes", "20",
                        "--max-episode-len", "10", "--batch-size", "16", "--save-rate", "10"],
                       check=True, stdout=subprocess.DEVNULL)
    plan = [("tools_first", "train")] * n_train + [("tools_first", "deploy")] * n_deploy
    plan += [("graph_first", "train" if i % 2 == 0 else "deploy") for i in range(n_graph_first)]
    results = []
    for k, (kind, mode) in enumerate(plan):
        r = one(binary, work, kind, mode, k)
        results.append(r)
        print(json.dumps(r), flush=True)
    summary = {}
    for r in results:
        s = summary.setdefault(f"{r['kind']} {r['mode']}", {"ok": 0, "of": 0, "worst_s": 0.0})
        s["of"] += 1
        s["ok"] += r["ok"]
        if r["worst_s"] is not None:
            s["worst_s"] = max(s["worst_s"], r["worst_s"])
    print(json.dumps({"summary": summary}), flush=True)
    return 0 if all(r["ok"] for r in results) else 1


if __name__ == "__main__":
    if sys.argv[1] == "probe":
        probe(sys.argv[2])
    else:
        sys.exit(run(sys.argv[2], sys.argv[3], *map(int, sys.argv[4:7])))
