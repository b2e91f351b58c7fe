"""rclpy's side of the interop suite (tests/interop.rs starts the graph and this script).

usage: python rclpy_checks.py CHECK ARGS...   (run inside ../shared/tools/isolated-net)

Each CHECK makes a real rclpy node (Fast DDS, ROS 2 Jazzy from PyPI), talks to the
Rust graph and prints one JSON line: {"check": CHECK, "results": [[name, ok, detail]...]},
then exits 1 if any result failed. It prints "ready" (flushed) once its subscriptions
exist, so the harness starts the graph only then and nothing published is missed.
The domain comes from ROS_DOMAIN_ID; ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST keeps it on
loopback.
"""

import copy
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
import rclpy.parameter
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log, Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool, Trigger
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from maddpg_msgs.msg import (
    AgentObservation,
    AgentObservationBatch,
    CommandBatch,
    Episode,
    PolicyWeights,
    SimulatorStatus,
    TrainingStatus,
    Transition,
    TransitionBatch,
)
from maddpg_msgs.srv import Step

STEP_NS = 100_000_000  # the world's dt = 0.1 s
DT = 0.1
AGENTS = ["poacher", "ranger", "uav"]


def qos(depth=1000, reliable=True, latched=False):
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def yaw_of(q):
    return 2.0 * math.atan2(q.z, q.w)


def world_velocity(odom):
    """Odometry's twist (in base_link, REP 105) turned into the world frame by its pose."""
    yaw = yaw_of(odom.pose.pose.orientation)
    v = odom.twist.twist.linear
    c, s_ = math.cos(yaw), math.sin(yaw)
    return c * v.x - s_ * v.y, s_ * v.x + c * v.y


class Report:
    def __init__(self, check):
        self.check = check
        self.results = []

    def add(self, name, ok, detail=""):
        self.results.append([name, bool(ok), str(detail)[:600]])
        # Progress on stderr, which the harness shows when a check hangs or fails.
        print(f"{'PASS' if ok else 'FAIL'} {name}", file=sys.stderr, flush=True)

    def finish(self):
        print(json.dumps({"check": self.check, "results": self.results}), flush=True)
        sys.exit(0 if all(ok for _, ok, _ in self.results) else 1)


def check(node_name, namespace=lambda args: None):
    """Makes `fn(args, rep, node)` a CHECK run as `fn(args)`: with its Report and an rclpy
    node `node_name` (in the namespace `namespace(args)` gives), the report printed and the
    exit status set once the node is gone."""

    def wrap(fn):
        def run(args):
            rep = Report(fn.__name__)
            rclpy.init()
            node = Node(node_name, namespace=namespace(args))
            fn(args, rep, node)
            node.destroy_node()
            rclpy.shutdown()
            rep.finish()

        return run

    return wrap


def ready():
    print("ready", flush=True)


def spin_until(node, done, timeout):
    end = time.time() + timeout
    while time.time() < end and not done():
        rclpy.spin_once(node, timeout_sec=0.05)
    return done()


def unpause_once_seen(node, rep, seen, what):
    """The graph waits, paused, until `seen()` (rclpy has matched what it must see from
    the first step); then rclpy sets the simulator's `paused` false."""
    rep.add(what, spin_until(node, seen, 120))
    spin_until(node, lambda: False, 0.5)
    sim = Params(node, "/simulator")
    went = sim.wait() and sim.set("paused", False)
    rep.add("setting the simulator's paused to false is accepted", bool(went and went[0]), went)


def wait_for_service(node, client, timeout=20.0):
    end = time.time() + timeout
    while time.time() < end:
        if client.wait_for_service(timeout_sec=0.2):
            return True
        rclpy.spin_once(node, timeout_sec=0.0)
    return False


def call(node, client, request, timeout=1.0, attempts=20):
    # A service is listed once its request topic matches; the reply may still be lost
    # while the reply topic's endpoints are being matched (the known ROS 2 race that
    # ros2cli retries around too), so a call that gets no answer is sent again.
    for attempt in range(attempts):
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
        if future.done():
            if attempt:
                print(f"{client.srv_name}: answered on attempt {attempt + 1}", file=sys.stderr, flush=True)
            return future.result()
        client.remove_pending_request(future)
    return None


def value_of(pv):
    """A plain Python value of an rcl_interfaces ParameterValue."""
    return {
        ParameterType.PARAMETER_BOOL: pv.bool_value,
        ParameterType.PARAMETER_INTEGER: pv.integer_value,
        ParameterType.PARAMETER_DOUBLE: pv.double_value,
        ParameterType.PARAMETER_STRING: pv.string_value,
    }.get(pv.type, None)


def parameter(name, value):
    pv = ParameterValue()
    if isinstance(value, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
    else:
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, value
    return Parameter(name=name, value=pv)


class Params:
    """rclpy's parameter clients for one node of the graph."""

    def __init__(self, node, target):
        self.node = node
        self.target = target
        self.list = node.create_client(ListParameters, f"{target}/list_parameters")
        self.get_ = node.create_client(GetParameters, f"{target}/get_parameters")
        self.set_ = node.create_client(SetParameters, f"{target}/set_parameters")
        self.describe_ = node.create_client(DescribeParameters, f"{target}/describe_parameters")

    def wait(self):
        print(f"waiting for {self.target}'s parameter services", file=sys.stderr, flush=True)
        return all(wait_for_service(self.node, c) for c in (self.list, self.get_, self.set_, self.describe_))

    def names(self):
        r = call(self.node, self.list, ListParameters.Request())
        return None if r is None else list(r.result.names)

    def get(self, names):
        r = call(self.node, self.get_, GetParameters.Request(names=names))
        return None if r is None else [value_of(v) for v in r.values]

    def describe(self, names):
        """Each name's descriptor as the Rust side states it (see interop.rs)."""
        r = call(self.node, self.describe_, DescribeParameters.Request(names=names))
        if r is None:
            return None
        return {
            d.name: {
                "type": d.type,
                "description": d.description,
                "read_only": d.read_only,
                "float_range": [[x.from_value, x.to_value, x.step] for x in d.floating_point_range],
                "int_range": [[x.from_value, x.to_value, x.step] for x in d.integer_range],
                "additional_constraints": d.additional_constraints,
            }
            for d in r.descriptors
        }

    def set(self, name, value):
        r = call(self.node, self.set_, SetParameters.Request(parameters=[parameter(name, value)]))
        return None if r is None else (r.results[0].successful, r.results[0].reason)


# ---------------------------------------------------------------------------------------
# watch: a training run seen from rclpy, every topic checked against the others


@check("interop_watch")
def watch(args, rep, node):
    expect_nodes = [tuple(n.rsplit("/", 1)) for n in args["nodes"]]
    expect_nodes = [(a or "/", b) for a, b in expect_nodes]
    episodes_wanted = args["episodes"]
    got = {k: [] for k in ["clock", "markers", "rosout", "transitions", "episodes", "status"]}
    per = {a: {"obs": [], "cmd": [], "odom": [], "weights": []} for a in AGENTS}
    node.create_subscription(Clock, "/clock", lambda m: got["clock"].append(ns(m.clock)), qos(100, reliable=False))
    # The README's one line for /clock: the QoS of rclpy's own TimeSource reader.
    got["clock_as_readme"] = []
    node.create_subscription(
        Clock, "/clock", lambda m: got["clock_as_readme"].append(1), QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    node.create_subscription(MarkerArray, "/world/markers", lambda m: got["markers"].append(m), qos(100))
    node.create_subscription(Log, "/rosout", lambda m: got["rosout"].append((m.name, m.msg, m.level)), qos(latched=True))
    node.create_subscription(TransitionBatch, "/maddpg/transitions", lambda m: got["transitions"].append(m), qos())
    node.create_subscription(Episode, "/maddpg/episodes", lambda m: got["episodes"].append(m), qos())
    node.create_subscription(TrainingStatus, "/maddpg/training_status", lambda m: got["status"].append(m), qos(100))
    for a in AGENTS:
        node.create_subscription(AgentObservation, f"/{a}/observation", lambda m, a=a: per[a]["obs"].append(m), qos())
        node.create_subscription(TwistStamped, f"/{a}/cmd_vel", lambda m, a=a: per[a]["cmd"].append(m), qos())
        node.create_subscription(Odometry, f"/{a}/odom", lambda m, a=a: per[a]["odom"].append(m), qos())
        node.create_subscription(
            PolicyWeights, f"/{a}/policy_weights", lambda m, a=a: per[a]["weights"].append(m), qos(1, latched=True)
        )
    ready()

    # The graph waits, paused: once every node and observation publisher is seen, let it go.
    def graph_seen():
        listed = {(n_ns, n) for n, n_ns in node.get_node_names_and_namespaces()}
        return all(e in listed for e in expect_nodes) and all(
            node.count_publishers(f"/{a}/observation") > 0 for a in AGENTS
        )

    unpause_once_seen(node, rep, graph_seen, "the paused graph's nodes and publishers are seen")

    # The graph as ROS 2 tools list it, gathered while the run goes on (a short run may
    # end before discovery of every node has reached us at any single moment).
    names = set()
    topics = {}
    last_look = [0.0]

    def look():
        if time.time() - last_look[0] > 0.2:
            last_look[0] = time.time()
            names.update((n_ns, n) for n, n_ns in node.get_node_names_and_namespaces())
            for t, types in node.get_topic_names_and_types():
                topics.setdefault(t, set()).update(types)

    finished = lambda: any(s.state == "finished" for s in got["status"])
    spin_until(node, lambda: look() or finished(), args["timeout"])
    spin_until(node, lambda: look(), 1.0)  # the last messages in flight
    missing = [e for e in expect_nodes if e not in names]
    rep.add("every node listed with its namespace", not missing, f"missing {missing}; listed {sorted(names)}")
    expect_topics = {
        "/clock": "rosgraph_msgs/msg/Clock",
        "/world/markers": "visualization_msgs/msg/MarkerArray",
        "/maddpg/transitions": "maddpg_msgs/msg/TransitionBatch",
        "/maddpg/episodes": "maddpg_msgs/msg/Episode",
        "/maddpg/training_status": "maddpg_msgs/msg/TrainingStatus",
        "/maddpg/simulator_status": "maddpg_msgs/msg/SimulatorStatus",
        "/rosout": "rcl_interfaces/msg/Log",
        "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
        "/tf": "tf2_msgs/msg/TFMessage",
        "/tf_static": "tf2_msgs/msg/TFMessage",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    }
    for a in AGENTS:
        expect_topics[f"/{a}/observation"] = "maddpg_msgs/msg/AgentObservation"
        expect_topics[f"/{a}/cmd_vel"] = "geometry_msgs/msg/TwistStamped"
        expect_topics[f"/{a}/odom"] = "nav_msgs/msg/Odometry"
        expect_topics[f"/{a}/policy_weights"] = "maddpg_msgs/msg/PolicyWeights"
    wrong = {t: topics.get(t) for t, ty in expect_topics.items() if ty not in topics.get(t, [])}
    rep.add("every topic listed with its ROS type", not wrong, f"wrong or missing: {wrong}")

    rep.add("training status reached 'finished'", finished(), [s.state for s in got["status"]][-5:])

    # /clock: simulated time in whole steps, never going back.
    c = got["clock"]
    rep.add(
        "/clock received, whole 0.1 s steps, never decreasing",
        len(c) > 0 and all(t % STEP_NS == 0 for t in c) and all(b >= a for a, b in zip(c, c[1:])),
        f"{len(c)} ticks, first {c[:3]}",
    )
    rep.add("/clock received with the README's QoS line", len(got["clock_as_readme"]) > 0, len(got["clock_as_readme"]))

    for a in AGENTS:
        obs = {ns(m.header.stamp): m for m in per[a]["obs"]}
        cmds = per[a]["cmd"]
        # Observations published before rclpy's reader was matched are not ours to see.
        first = min(obs, default=0)
        unmatched = [ns(m.header.stamp) for m in cmds if ns(m.header.stamp) >= first and ns(m.header.stamp) not in obs]
        rep.add(
            f"{a}: every cmd_vel stamp is one of its observations' stamps",
            len(cmds) >= 50 and not unmatched,
            f"{len(cmds)} commands, {len(obs)} observations, unmatched {unmatched[:5]}",
        )
        frames = {m.header.frame_id for m in cmds}
        rep.add(f"{a}: cmd_vel in the world frame, planar", frames == {"world"} and all(m.twist.linear.z == 0 for m in cmds), frames)
        odom = {ns(m.header.stamp): m for m in per[a]["odom"]}
        same, differ = 0, []
        for t, m in odom.items():
            o = obs.get(t)
            if o is None or o.step == 0:  # after a reset the observation is the new episode's
                continue
            p = m.pose.pose.position
            vx, vy = world_velocity(m)
            if (p.x, p.y) == (o.position.x, o.position.y) and max(abs(vx - o.velocity.x), abs(vy - o.velocity.y)) < 1e-9:
                same += 1
            else:
                differ.append(t)
        rep.add(f"{a}: odometry equals the observation of the same stamp", same >= 50 and not differ, f"{same} equal, differ at {differ[:5]}")
        # The world moves a body by its new velocity: p(t+1) - p(t) = v(t+1) * dt.
        moved, bad = 0, []
        for t, m in odom.items():
            n1 = odom.get(t + STEP_NS)
            o0, o1 = obs.get(t), obs.get(t + STEP_NS)
            if n1 is None or o0 is None or o1 is None or o0.step < 1 or o1.step != o0.step + 1:
                continue
            p0, p1, (v1x, v1y) = m.pose.pose.position, n1.pose.pose.position, world_velocity(n1)
            err = max(abs(p1.x - p0.x - v1x * DT), abs(p1.y - p0.y - v1y * DT))
            moved += 1
            if err > 1e-9:
                bad.append((t, err))
        rep.add(f"{a}: odometry follows the physics (p' = p + v' dt)", moved >= 40 and not bad, f"{moved} steps, off {bad[:3]}")
        if args.get("every_step"):
            # Nothing lost on the way to us: a sample of every step from the first one seen
            # to the last (a composed launch's writers also hand theirs over in process).
            for what, stamps in [("observation", obs), ("odometry", odom), ("cmd_vel", {ns(m.header.stamp) for m in cmds})]:
                have = sorted(stamps)
                steps = (have[-1] - have[0]) // STEP_NS + 1 if have else 0
                rep.add(f"{a}: a {what} of every step", len(have) >= 50 and len(have) == steps, f"{len(have)} of {steps} steps")

    odom_at = {(a, ns(m.header.stamp)): m.pose.pose.position for a in AGENTS for m in per[a]["odom"]}
    checked, off = 0, []
    for arr in got["markers"]:
        if not arr.markers:
            continue
        t = ns(arr.markers[0].header.stamp)
        pts = [(mk.pose.position.x, mk.pose.position.y) for mk in arr.markers]
        for a in AGENTS:
            p = odom_at.get((a, t))
            if p is None:
                continue
            checked += 1
            if min(math.hypot(p.x - x, p.y - y) for x, y in pts) > 1e-9:
                off.append((a, t))
    rep.add("markers: each agent's disc is at its odometry", checked >= 30 and not off, f"{checked} checked, off {off[:5]}")

    loggers = {n for n, _, _ in got["rosout"]}
    want = {"simulator", "trainer", "poacher.policy", "ranger.policy", "uav.policy"}
    rep.add("/rosout carries every node's lines under its logger name", want <= loggers, f"loggers {sorted(loggers)}")
    rep.add(
        "/rosout has the trainer's final line",
        any(n == "trainer" and m.startswith("finished after") for n, m, _ in got["rosout"]),
        [m for n, m, _ in got["rosout"] if n == "trainer"][-2:],
    )

    # Transitions: shapes, continuity inside a batch, one episode per batch.
    trs = [t for b in got["transitions"] for t in b.transitions]
    shape_bad = [
        (t.episode, t.step)
        for t in trs
        if list(t.obs_dims) != [34, 34, 34] or len(t.obs) != 102 or len(t.next_obs) != 102
        or len(t.actions) != 6 or max(abs(x) for x in t.actions) > 1.0 or len(t.rewards) != 3
        or len(t.original_rewards) != 3
    ]
    rep.add("transitions: the game's shapes, actions in [-1, 1]", trs and not shape_bad, f"{len(trs)} steps, bad {shape_bad[:5]}")
    broken = []
    for b in got["transitions"]:
        ts = b.transitions
        if len({t.episode for t in ts}) != 1 or len(ts) > 25:
            broken.append(("spans", ts[0].episode))
        for x, y in zip(ts, ts[1:]):
            if y.step != x.step + 1 or not np.array_equal(np.asarray(y.obs), np.asarray(x.next_obs)):
                broken.append((x.episode, x.step))
    rep.add("transitions: a batch is one episode's consecutive steps (obs = previous next_obs)", not broken, broken[:5])
    final = [s for s in got["status"] if s.state == "finished"]
    rep.add(
        "transitions: every step the trainer learned from was seen",
        final and len(trs) == final[-1].train_step,
        f"{len(trs)} seen, trainer {final[-1].train_step if final else None}; last episodes seen {sorted({t.episode for t in trs})[-3:]}",
    )

    # Episodes against the transitions: returns are the sums of the original rewards.
    by_ep = {}
    for t in trs:
        by_ep.setdefault((t.stream_id, t.episode), []).append(t)
    ep_bad = []
    for e in got["episodes"]:
        steps = by_ep.get((e.stream_id, e.episode), [])
        sums = np.sum([t.original_rewards for t in steps], axis=0) if steps else np.zeros(3)
        if e.steps != len(steps) or not steps[-1].episode_over or np.max(np.abs(sums - np.asarray(e.returns))) > 1e-4:
            ep_bad.append((e.episode, e.steps, len(steps), list(e.returns), list(sums)))
        if steps and steps[-1].done != (e.outcome != Episode.TIMEOUT):
            ep_bad.append((e.episode, "done flag vs outcome", e.outcome))
    rep.add(
        "episodes: steps and returns agree with the transitions",
        len(got["episodes"]) >= episodes_wanted and not ep_bad,
        f"{len(got['episodes'])} episodes, disagree {ep_bad[:3]}",
    )

    for a in AGENTS:
        ws = per[a]["weights"]
        bad = []
        for w in ws:
            sizes = list(w.layer_sizes)
            n = sum(i * o + o for i, o in zip(sizes, sizes[1:]))
            if w.agent_name != a or sizes[0] != 34 or len(w.params) != n or not np.all(np.isfinite(w.params)):
                bad.append((w.version, sizes, len(w.params)))
        versions = [w.version for w in ws]
        rep.add(
            f"{a}: weights messages well-formed, versions increasing",
            len(ws) >= 2 and not bad and versions == sorted(versions),
            f"{len(ws)} messages, versions {versions[:3]}..{versions[-2:]}, bad {bad[:2]}",
        )
    st = got["status"]
    rep.add(
        "training status: episodes never decrease, states known",
        st and all(b.episodes >= a.episodes for a, b in zip(st, st[1:]))
        and {s.state for s in st} <= {"waiting", "warming_up", "training", "finished"},
        [(s.state, s.episodes) for s in st][-3:],
    )


# ---------------------------------------------------------------------------------------
# params: list, get and set the parameters of every node; a set takes effect


@check("interop_params")
def params(args, rep, node):
    obs = []
    node.create_subscription(AgentObservation, "/poacher/observation", lambda m: obs.append(time.time()), qos(100))
    # Made before the Rust nodes are discovered (see world()).
    clients = {n: Params(node, n) for n in args["nodes"]}
    ready()
    for n, c in clients.items():
        ok = c.wait()
        names = c.names() if ok else None
        rep.add(f"{n}: parameters listed", names and all(k in names for k in args["expect"][n]), f"{names}")
        want = args["describe"][n]
        got = c.describe(sorted(want)) if ok else None
        wrong = {k: (got or {}).get(k) for k, v in want.items() if (got or {}).get(k) != v}
        rep.add(f"{n}: every parameter described (description, range, read-only)", got is not None and not wrong, f"{wrong}")
    sim = clients["/simulator"]
    got = sim.get(["mode", "rate", "scenario"])
    rep.add("/simulator: parameters read", got == ["realtime", 20.0, "ranger_poacher_uav"], got)

    def rate_over(seconds):
        spin_until(node, lambda: False, 0.5)  # let the new rate settle
        start = len(obs)
        t0 = time.time()
        spin_until(node, lambda: False, seconds)
        return (len(obs) - start) / (time.time() - t0)

    before = rate_over(2.0)
    res = sim.set("rate", 60.0)
    after = rate_over(2.0)
    rep.add("/simulator: set rate 20 -> 60 accepted", res and res[0], res)
    # A ratio, with room on both sides: a loaded machine slows rclpy's reading of both
    # windows alike, and the point is that the set changed the rate threefold.
    rep.add(
        "/simulator: the new rate takes effect",
        10 <= before <= 30 and 2.0 <= after / max(before, 1e-9) <= 4.5,
        f"{before:.1f} -> {after:.1f} observations/s",
    )
    rep.add("/simulator: parameter read back", sim.get(["rate"]) == [60.0], sim.get(["rate"]))
    res = sim.set("scenario", "simple")
    rep.add("/simulator: a read-only parameter is refused", res and not res[0] and res[1], res)
    res = sim.set("rate", -5.0)
    rep.add("/simulator: an out-of-range value is refused", res and not res[0] and res[1], res)
    res = sim.set("rate", "fast")
    rep.add("/simulator: a value of the wrong type is refused", res and not res[0], res)
    rep.add("/simulator: refused sets leave the value", sim.get(["rate", "scenario"]) == [60.0, "ranger_poacher_uav"], sim.get(["rate", "scenario"]))
    pol = clients["/poacher/policy"]
    rep.add("/poacher/policy: explore read", pol.get(["explore"]) == [True], pol.get(["explore"]))
    res = pol.set("explore", False)
    rep.add("/poacher/policy: explore set to false", res and res[0] and pol.get(["explore"]) == [False], res)


# ---------------------------------------------------------------------------------------
# policy: an rclpy node drives one agent of the Rust simulator


@check("policy", namespace=lambda args: f"/{args['agent']}")
def policy(args, rep, node):
    agent, vx, vy = args["agent"], args["velocity"][0], args["velocity"][1]
    pub = node.create_publisher(TwistStamped, f"/{agent}/cmd_vel", qos(10))
    answered = []
    odom = []

    def answer(o):
        cmd = TwistStamped()
        cmd.header.stamp = o.header.stamp
        cmd.header.frame_id = "world"
        cmd.twist.linear.x, cmd.twist.linear.y = vx, vy
        pub.publish(cmd)
        answered.append((o.episode, o.step, o.velocity.x, o.velocity.y))

    node.create_subscription(AgentObservation, f"/{agent}/observation", answer, qos(10))
    node.create_subscription(Odometry, f"/{agent}/odom", lambda m: odom.append(m), qos(1000))
    sim_status = []
    node.create_subscription(SimulatorStatus, "/maddpg/simulator_status", lambda m: sim_status.append(m.state), qos(100))
    ready()
    # Until the simulator says it finished (its last status), not until a quiet spell: a
    # loaded machine may pause the lock-step game for longer than any spell we could pick.
    spin_until(node, lambda: "finished" in sim_status, args["timeout"])
    rep.add("the simulator's status says it finished", "finished" in sim_status, sim_status[-3:])
    rep.add(f"rclpy answered {agent}'s observations", len(answered) >= 20 * args["episodes"], f"{len(answered)} answers")
    # A held command v: the agent's velocity settles at v (the documented mapping), seen in
    # the observations late in each episode. Every body collides in this game (the UAV too,
    # with the animals), so a contact may push it off for a step: most steps must be at v.
    late = [(x, y) for e, s, x, y in answered if s >= 20]
    errors = sorted(math.hypot(x - vx, y - vy) / math.hypot(vx, vy) for x, y in late)
    within = sum(e < 0.01 for e in errors)
    rep.add(
        f"{agent}'s velocity settles at the commanded {vx:.3f}, {vy:.3f} m/s",
        late and within >= 0.8 * len(late),
        f"{within} of {len(late)} late steps within 1%; median error {errors[len(errors) // 2] if errors else None}",
    )


# ---------------------------------------------------------------------------------------
# world: rclpy publishes observations, the Rust policy answers each for the same stamp


@check("interop_world")
def world(args, rep, node):
    root = Path(__file__).resolve().parents[2]
    sys.path[:0] = [str(root / "examples"), str(root / "msgs" / "tests")]
    from cdr_check import from_plain  # fills a message from serde's JSON of the Rust struct
    from policy_numpy import control, load  # the README's numpy example

    agent = args["agent"]
    obs_msg = from_plain(AgentObservation, args["observation"])
    pub = node.create_publisher(AgentObservation, f"/{agent}/observation", qos(10))
    cmds = {}
    node.create_subscription(TwistStamped, f"/{agent}/cmd_vel", lambda m: cmds.setdefault(ns(m.header.stamp), m), qos(100))
    # Service clients made before the Rust node is discovered: made after, their replies
    # are sometimes never matched (seen with ros2-client 0.12.1 / RustDDS 0.15.1 against
    # Fast DDS; README, "For ROS 2 users").
    p = Params(node, f"/{agent}/policy")
    ready()
    spin_until(node, lambda: pub.get_subscription_count() > 0, 30)

    def ask(step):
        obs_msg.header.stamp.sec, obs_msg.header.stamp.nanosec = divmod(step * STEP_NS, 1_000_000_000)
        t = step * STEP_NS
        for _ in range(40):  # best effort: ask again until answered
            pub.publish(obs_msg)
            if spin_until(node, lambda: t in cmds, 0.25):
                break
        return cmds.get(t)

    exploring = [ask(k) for k in range(1, 6)]
    rep.add("the Rust policy answers every observation with a command of its stamp", all(exploring), [c is not None for c in exploring])
    vs = [(c.twist.linear.x, c.twist.linear.y) for c in exploring if c]
    rep.add("exploring: the same observation gets different commands", len(set(vs)) == len(vs) == 5, vs)
    res = p.set("explore", False) if p.wait() else None
    rep.add("explore set to false from rclpy", res and res[0], res)
    spin_until(node, lambda: False, 0.3)
    det = [ask(k) for k in range(10, 14)]
    dv = [(c.twist.linear.x, c.twist.linear.y) for c in det if c]
    rep.add("deterministic: the same command every time", len(dv) == 4 and len(set(dv)) == 1, dv)
    if dv:
        tensors, meta = load(args["weights"])
        u = control(tensors, meta, agent, args["network_input"])
        expect = [float(x) * args["command_speed"] for x in u]
        err = max(abs(dv[0][0] - expect[0]), abs(dv[0][1] - expect[1]))
        rep.add("the command is numpy's action of the run's weights times the command speed", err < 1e-5, f"{dv[0]} vs {expect}: {err:.2e}")


# ---------------------------------------------------------------------------------------
# hostile: a foreign publisher sends bad commands and replays transitions during training


@check("intruder")
def hostile(args, rep, node):
    nan_pub = node.create_publisher(TwistStamped, "/uav/cmd_vel", qos(10))
    fast_pub = node.create_publisher(TwistStamped, "/ranger/cmd_vel", qos(10))
    replay = node.create_publisher(TransitionBatch, "/maddpg/transitions", qos(100))
    bad_weights = node.create_publisher(PolicyWeights, "/uav/policy_weights", qos(1, latched=True))
    sent = {"nan": 0, "fast": 0, "replayed": 0, "huge": 0, "nan_weights": 0}
    warnings = []
    status = []

    def on_obs(o, pub, value, key):
        cmd = TwistStamped()
        cmd.header.stamp = o.header.stamp
        cmd.header.frame_id = "world"
        cmd.twist.linear.x = value
        pub.publish(cmd)
        sent[key] += 1

    held = []

    def on_batch(b):
        # The same batch again, as a second recorder or a replayed bag would send it: once
        # the trainer has taken the simulator's own batches as the stream's (a training
        # status with steps learned). Sent before that, a copy could reach the trainer
        # ahead of the original on a loaded machine and take the stream over (first heard,
        # first owner, see README "Errors"), which is a race this check is not about.
        held.append(b)
        if any(s.train_step > 0 for s in status):
            while held and sent["replayed"] < 200:
                replay.publish(held.pop(0))
                sent["replayed"] += 1
        # A stream of its own with a finite but absurd observation: no publisher owns
        # it, so only the range check stands between it and the replay buffer.
        if sent["huge"] < 50:
            forged = copy.deepcopy(b)
            for t in forged.transitions:
                t.stream_id = "/forged"
                t.obs[0] = 1.0e30
            replay.publish(forged)
            sent["huge"] += 1
        # Weights for the UAV of the right shape, all NaN, with a version far ahead.
        if sent["nan_weights"] < 20:
            w = PolicyWeights()
            w.agent_id, w.agent_name, w.version, w.train_step = 2, "uav", 10**9, 0
            w.layer_sizes, w.actor_head = [34, 4, 2], "tanh"
            w.params = [float("nan")] * (34 * 4 + 4 + 4 * 2 + 2)
            bad_weights.publish(w)
            sent["nan_weights"] += 1

    node.create_subscription(AgentObservation, "/uav/observation", lambda o: on_obs(o, nan_pub, float("nan"), "nan"), qos(10))
    node.create_subscription(AgentObservation, "/ranger/observation", lambda o: on_obs(o, fast_pub, 1.0e9, "fast"), qos(10))
    node.create_subscription(TransitionBatch, "/maddpg/transitions", on_batch, qos(100))
    node.create_subscription(Log, "/rosout", lambda m: warnings.append((m.name, m.level, m.msg)) if m.level >= Log.WARN else None, qos(latched=True))
    node.create_subscription(TrainingStatus, "/maddpg/training_status", lambda m: status.append(m), qos(100))
    sim_status = []
    node.create_subscription(SimulatorStatus, "/maddpg/simulator_status", lambda m: sim_status.append(m), qos(100))
    ready()
    # The graph waits, paused, until the intruder is in: its commands, replays and weights
    # reach their readers, and the simulator's status (a first report while paused) has
    # come. Only then does the run go on, so nothing here depends on how fast it runs.
    def intruder_in():
        return (
            all(p.get_subscription_count() > 0 for p in (nan_pub, fast_pub, replay, bad_weights))
            and all(node.count_publishers(f"/{a}/observation") > 0 for a in ("uav", "ranger"))
            and any(s.state == "paused" for s in sim_status)
        )

    rep.add("the paused graph's readers, publishers and status are seen", spin_until(node, intruder_in, 60))
    sim = Params(node, "/simulator")
    went = sim.wait() and sim.set("paused", False)
    rep.add("setting the simulator's paused to false is accepted", bool(went and went[0]), went)
    spin_until(node, lambda: any(s.state == "finished" for s in status), args["timeout"])
    spin_until(node, lambda: any(s.state != "running" for s in sim_status), 10)
    spin_until(node, lambda: False, 0.5)
    rep.add("sent NaN commands, too-fast commands, replayed and out-of-range transitions and NaN weights", all(v > 0 for v in sent.values()), sent)
    sim_warn = [m for n, _, m in warnings if n == "simulator"]
    rep.add("the simulator warned on /rosout about NaN commands", any("NaN" in m for m in sim_warn), sim_warn[:3])
    rep.add("the simulator warned on /rosout about too-fast commands", any("faster" in m for m in sim_warn), sim_warn[:3])
    rep.add("the trainer warned on /rosout about replayed transitions", any(n == "trainer" and "second publisher" in m for n, _, m in warnings), [m for n, _, m in warnings if n == "trainer"][:2])
    rep.add("the trainer warned on /rosout about out-of-range transitions", any(n == "trainer" and "/forged" in m and "lie within" in m for n, _, m in warnings), [m for n, _, m in warnings if n == "trainer"][:3])
    rep.add("the UAV's policy warned on /rosout about the NaN weights", any(n == "uav.policy" and "refused weights" in m for n, _, m in warnings), [m for n, _, m in warnings if n == "uav.policy"][:2])
    final = [s for s in status if s.state == "finished"]
    rep.add("the training status counts the refused transitions", final and final[-1].rejected_messages > 0, [s.rejected_messages for s in final])
    # The simulator's own status: counts that only grow, from the report while paused (the
    # run waited for it) to the last one when it stops.
    counts = [(s.steps, s.refused_commands, s.clamped_commands) for s in sim_status]
    states = [s.state for s in sim_status]
    rep.add(
        "the simulator status came while paused and at the end, and its counts never decrease",
        "paused" in states and states[-1] == "finished"
        and all(a <= b for x, y in zip(counts, counts[1:]) for a, b in zip(x, y)),
        (states[:1] + states[-2:], counts[-3:]),
    )
    last = sim_status[-1] if sim_status else None
    rep.add("its last report says the simulator finished", last is not None and last.state == "finished", last and last.state)
    # A command answering the last observations may come after the simulator stopped.
    rep.add("it counts the NaN commands as refused", last is not None and sent["nan"] - 5 <= last.refused_commands <= sent["nan"], (last and last.refused_commands, sent["nan"]))
    rep.add("it counts the too-fast commands as clamped", last is not None and sent["fast"] - 5 <= last.clamped_commands <= sent["fast"], (last and last.clamped_commands, sent["fast"]))
    if last is not None:
        fields = ["steps", "episodes", "missed_commands", "stale_commands", "refused_commands", "clamped_commands"]
        Path(args["status_out"]).write_text(json.dumps({f: getattr(last, f) for f in fields}))


# ---------------------------------------------------------------------------------------
# hung: a tool that subscribes reliably, then stops answering (the harness SIGSTOPs it)


@check("hung_tool")
def hung(args, rep, node):
    seen = set()
    for a in AGENTS:
        for kind, msg in (("cmd_vel", TwistStamped), ("odom", Odometry), ("observation", AgentObservation)):
            topic = f"/{a}/{kind}"
            node.create_subscription(msg, topic, lambda m, t=topic: seen.add(t), qos(10))
    ready()
    want = {f"/{a}/{k}" for a in AGENTS for k in ("cmd_vel", "odom", "observation")}
    rep.add("every high-rate topic reached the tool before it hung", spin_until(node, lambda: want <= seen, args["timeout"]), sorted(want - seen))
    print("seen", flush=True)
    # Stopped here by the harness; once it is let go again it has nothing more to check.
    spin_until(node, lambda: False, args["linger"])


# ---------------------------------------------------------------------------------------
# conventions: a training run seen as a ROS 2 system sees it: /tf and /tf_static,
# /diagnostics from every node, everything in simulated time


def diag_values(status):
    return {kv.key: kv.value for kv in status.values}


def level_of(status):
    """A DiagnosticStatus level as a number (rclpy gives a `byte` field as bytes)."""
    return status.level[0] if isinstance(status.level, bytes) else status.level


@check("interop_conventions")
def conventions(args, rep, node):
    agents = args.get("agents", AGENTS)
    got = {k: [] for k in ["tf", "tf_static", "diag", "sim_status", "train_status", "clock"]}
    odom = {a: [] for a in agents}
    node.create_subscription(TFMessage, "/tf", lambda m: got["tf"].append(m), qos(1000))
    node.create_subscription(Clock, "/clock", lambda m: got["clock"].append(ns(m.clock)), qos(100, reliable=False))
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: got["diag"].append(m), qos(1000))
    node.create_subscription(SimulatorStatus, "/maddpg/simulator_status", lambda m: got["sim_status"].append(m), qos(100))
    node.create_subscription(TrainingStatus, "/maddpg/training_status", lambda m: got["train_status"].append(m), qos(100))
    for a in agents:
        node.create_subscription(Odometry, f"/{a}/odom", lambda m, a=a: odom[a].append(m), qos(1000))
    # A node of the user's on simulated time: its clock follows our /clock.
    follower = rclpy.create_node("sim_time_follower", parameter_overrides=[rclpy.parameter.Parameter("use_sim_time", value=True)])
    follower_now = []
    follower.create_timer(0.05, lambda: follower_now.append(follower.get_clock().now().nanoseconds))
    # rclpy.spin_once(node), which every helper here calls, spins the global executor:
    # with the follower in it, the follower's clock is kept too.
    rclpy.get_global_executor().add_node(follower)
    ready()

    def spin(done, timeout):
        return spin_until(node, done, timeout)

    # The simulator feeds a trainer: a reset would cut an episode short, and is refused.
    reset = node.create_client(Trigger, "/simulator/reset")
    answer = wait_for_service(node, reset, 60) and call(node, reset, Trigger.Request(), timeout=30.0, attempts=1)
    rep.add(
        "/simulator/reset is refused, with the reason, while a trainer takes the transitions",
        bool(answer) and not answer.success and "trainer" in answer.message,
        answer and answer.message,
    )
    # /tf_static: latched, so a reader that joins after the start still gets the tree's
    # fixed part (tf2's static listener's QoS: transient local, the last 100).
    node.create_subscription(TFMessage, "/tf_static", lambda m: got["tf_static"].append(m), qos(100, latched=True))
    finished = lambda: any(s.state == "finished" for s in got["train_status"]) and any(s.state == "finished" for s in got["sim_status"])
    spin(finished, args["timeout"])
    rep.add("the run finished (training and simulator status)", finished(), [s.state for s in got["sim_status"]][-3:])

    def last_report(who):
        return next((st for m in reversed(got["diag"]) for st in m.status if st.hardware_id == who), None)

    # Each node's last report follows its last status: wait for it, however loaded.
    said_finished = lambda who: (r := last_report(who)) is not None and diag_values(r).get("state") == "finished"
    spin(lambda: said_finished("/simulator") and said_finished("/trainer"), 60)

    static = {(t.header.frame_id, t.child_frame_id): t.transform for m in got["tf_static"] for t in m.transforms}
    world = args["world_frame"]
    want = {(world, f"{a}/odom") for a in agents}
    identity = all(
        (t.translation.x, t.translation.y, t.translation.z, t.rotation.w) == (0, 0, 0, 1) for t in static.values()
    )
    rep.add(f"/tf_static, joined late: {world} -> <agent>/odom for every agent, the identity", want <= set(static) and identity, sorted(static))

    # /tf: every agent's odom -> base_link at every step, equal to the odometry of that stamp.
    tf_at = {(t.child_frame_id, ns(t.header.stamp)): t for m in got["tf"] for t in m.transforms}
    for a in agents:
        checked, off = 0, []
        for o in odom[a]:
            t = tf_at.get((o.child_frame_id, ns(o.header.stamp)))
            if t is None:
                continue
            checked += 1
            p, q = o.pose.pose.position, o.pose.pose.orientation
            tr, rot = t.transform.translation, t.transform.rotation
            if (
                t.header.frame_id != o.header.frame_id
                or (p.x, p.y, p.z) != (tr.x, tr.y, tr.z)
                or (q.x, q.y, q.z, q.w) != (rot.x, rot.y, rot.z, rot.w)
            ):
                off.append(ns(o.header.stamp))
        frames = {(o.header.frame_id, o.child_frame_id) for o in odom[a]}
        rep.add(f"{a}: odometry's frames are {a}/odom and {a}/base_link", frames == {(f"{a}/odom", f"{a}/base_link")}, frames)
        rep.add(
            f"{a}: every /tf transform equals the odometry of the same stamp",
            checked >= 100 and checked >= 0.9 * len(odom[a]) and not off,
            f"{checked} of {len(odom[a])} odometry messages matched, differ at {off[:5]}",
        )
        # base_link's x is the heading of the velocity: the twist in it is (speed, 0).
        moving = [o for o in odom[a] if math.hypot(o.twist.twist.linear.x, o.twist.twist.linear.y) > 1e-3]
        sideways = [o.twist.twist.linear.y for o in moving if abs(o.twist.twist.linear.y) > 1e-9 or o.twist.twist.linear.x < 0]
        rep.add(f"{a}: its twist in base_link is forward only (base_link x along the velocity)", moving and not sideways, f"{len(moving)} moving, sideways {sideways[:3]}")

    # Simulated time: every stamp is a whole step of the simulator's clock, never the wall clock.
    wall = time.time_ns()
    stamps = {
        "/tf": [ns(t.header.stamp) for m in got["tf"] for t in m.transforms],
        "odometry": [ns(o.header.stamp) for a in agents for o in odom[a]],
    }
    by_node = {}
    for m in got["diag"]:
        for st in m.status:
            by_node.setdefault(st.hardware_id, []).append((ns(m.header.stamp), st))
    for who, reports in by_node.items():
        stamps[f"/diagnostics of {who}"] = [t for t, _ in reports if t > 0]
    last_clock = max(got["clock"], default=0)
    for what, ts in stamps.items():
        rep.add(
            f"{what}: stamped in simulated time",
            ts and all(t % STEP_NS == 0 and t <= last_clock + STEP_NS for t in ts) and max(ts) < wall // 2,
            f"{len(ts)} stamps, last {ts[-3:]}, last /clock {last_clock}",
        )
    ticks = [t for t in follower_now if t > 0]
    rep.add(
        "an rclpy node with use_sim_time:=true follows our /clock",
        ticks and all(t % STEP_NS == 0 for t in ticks) and max(ticks) < wall // 2,
        f"{len(ticks)} readings, last {ticks[-3:]}",
    )

    # /diagnostics: a status from every node, and the counts those of its status topic.
    expect = ["/simulator", "/trainer"] + [f"/{a}/policy" for a in agents]
    missing = [n for n in expect if n not in by_node]
    rep.add("/diagnostics: a status from every node", not missing, f"missing {missing}; got {sorted(by_node)}")
    for who in [f"/{a}/policy" for a in agents]:
        last = by_node.get(who, [(0, None)])[-1][1]
        v = diag_values(last) if last else {}
        rep.add(
            f"{who}: its last report is OK with a weights version and refusals",
            last is not None and level_of(last) == 0 and v.get("weights version", "none") != "none" and "refused messages" in v,
            last and (level_of(last), last.message, v),
        )
    def same_counts(who, statuses, fields, worked):
        """Whether `who`'s last report has the counts of its last finished status."""
        final = [st for st in statuses if st.state == "finished"]
        report = last_report(who)
        if not final or report is None:
            rep.add(f"{who}: its last diagnostics counts equal its last status", False, "no final status or report")
            return None
        v = diag_values(report)
        pairs = {key: getattr(final[-1], field) for key, field in fields.items()}
        differ = {k: (v.get(k), str(x)) for k, x in pairs.items() if v.get(k) != str(x)}
        rep.add(f"{who}: its last diagnostics counts equal its last status", not differ and getattr(final[-1], worked) > 0, differ or pairs)
        return final[-1]

    s = same_counts("/simulator", got["sim_status"], {
        "steps": "steps", "episodes": "episodes", "missed commands": "missed_commands",
        "stale commands": "stale_commands", "refused commands": "refused_commands",
        "clamped commands": "clamped_commands", "transitions unconfirmed": "transitions_unconfirmed",
    }, "steps")
    if s is not None:
        # The policies answer in the frame the observations name (world_frame), so none
        # of their commands is refused or missed.
        rep.add(
            f"every policy command was taken in world_frame {world}: none refused, stale or missed",
            (s.refused_commands, s.stale_commands, s.missed_commands) == (0, 0, 0),
            (s.refused_commands, s.stale_commands, s.missed_commands),
        )
    same_counts("/trainer", got["train_status"], {
        "episodes": "episodes", "train steps": "train_step", "updates": "updates",
        "replay size": "buffer_len", "rejected messages": "rejected_messages",
    }, "updates")
    follower.destroy_node()


# ---------------------------------------------------------------------------------------
# control: rclpy plays every agent of a lock-step simulator with the commands robots
# speak, and drives the simulation with its services


def settled(late, vx, vy):
    """Whether most late steps' velocities are at (vx, vy): every body collides in this
    game, so a contact may push one off for a step."""
    errors = sorted(math.hypot(x - vx, y - vy) / math.hypot(vx, vy) for x, y in late)
    within = sum(e < 0.01 for e in errors)
    median = errors[len(errors) // 2] if errors else None
    return bool(late) and within >= 0.8 * len(late), f"{within} of {len(late)} late steps within 1%; median error {median}; worst {errors[-3:]}"


@check("interop_control")
def control(args, rep, node):
    """args: sim (its namespace, "" for the root), plain (Twist, else TwistStamped),
    commands {agent: [frame, vx, vy]} (m/s; frame: the TwistStamped frame_id, "" for
    none), default_frame (the simulator's command_frame), sim_time (whether its stamps
    are simulated), services (whether to call them), timeout."""
    sim, plain, speed = args["sim"], args["plain"], 1.0
    prefix = sim.strip("/") + "/" if sim.strip("/") else ""
    commands = args["commands"]
    odom = {a: [] for a in commands}
    obs = {a: [] for a in commands}
    status = []
    tf = []
    diags = []
    pubs = {a: node.create_publisher(Twist if plain else TwistStamped, f"{sim}/{a}/cmd_vel", qos(10)) for a in commands}

    def answer(o, a):
        obs[a].append(o)
        frame, vx, vy = commands[a]
        twist = Twist()
        twist.linear.x, twist.linear.y = vx * speed, vy * speed
        if plain:
            pubs[a].publish(twist)
        else:
            cmd = TwistStamped()
            cmd.header.stamp = o.header.stamp
            cmd.header.frame_id = frame
            cmd.twist = twist
            pubs[a].publish(cmd)

    for a in commands:
        node.create_subscription(AgentObservation, f"{sim}/{a}/observation", lambda m, a=a: answer(m, a), qos(10))
        # Lock-step: the odometry after a step comes before the next step's observation,
        # so the last observation seen says which step of its episode this state ends.
        node.create_subscription(
            Odometry, f"{sim}/{a}/odom", lambda m, a=a: odom[a].append((m, obs[a][-1].step + 1 if obs[a] else -1)), qos(1000)
        )
    node.create_subscription(SimulatorStatus, "/maddpg/simulator_status", lambda m: status.append(m), qos(100))
    node.create_subscription(TFMessage, "/tf", lambda m: tf.append(m), qos(1000))
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.append(m), qos(1000))
    statics = []
    # tf2's static listener's QoS: transient local, the last 100 (one per broadcaster here).
    node.create_subscription(TFMessage, "/tf_static", lambda m: statics.append(m), qos(100, latched=True))
    ready()
    stream = f"{sim}/simulator"
    mine = lambda: [s for s in status if s.stream_id == stream]
    pause = node.create_client(SetBool, f"{sim}/simulator/pause")
    step = node.create_client(Step, f"{sim}/simulator/step")
    reset = node.create_client(Trigger, f"{sim}/simulator/reset")
    services = all(wait_for_service(node, c, 60) for c in (pause, step, reset))
    rep.add(f"{sim}/simulator serves pause, step and reset", services)
    want = {
        f"{stream}/pause": "std_srvs/srv/SetBool",
        f"{stream}/reset": "std_srvs/srv/Trigger",
        f"{stream}/step": "maddpg_msgs/srv/Step",
    }
    listed = dict(node.get_service_names_and_types())
    wrong = {n: listed.get(n) for n, t in want.items() if t not in listed.get(n, [])}
    rep.add("the services are listed with their types", not wrong, wrong or want)
    # A service call changes the simulation, so it is made once (with a long wait), never
    # repeated as the parameter checks' calls are.
    once = lambda client, request: call(node, client, request, timeout=30.0, attempts=1)
    if args["services"]:
        # Started paused: exactly N steps on ~/step, answered once they are taken.
        r = once(step, Step.Request(steps=3))
        rep.add("~/step 3 while paused takes exactly 3 steps", bool(r) and r.success and r.sim_step == 3, r and (r.success, r.message, r.sim_step))
        r = once(step, Step.Request(steps=2))
        rep.add("~/step 2 more ends at step 5", bool(r) and r.success and r.sim_step == 5, r and (r.message, r.sim_step))
        r = once(step, Step.Request(steps=0))
        rep.add("~/step 0 is refused with a reason", bool(r) and not r.success and "at least 1" in r.message, r and r.message)
        spin_until(node, lambda: any(s.state == "paused" and s.steps == 5 for s in mine()), 60)
        rep.add("the simulator's status says paused after 5 steps", any(s.state == "paused" and s.steps == 5 for s in mine()), [(s.state, s.steps) for s in mine()][-3:])
        stepped = sorted({(o.episode, o.step) for a in commands for o in obs[a]})
        rep.add("each of the 5 steps observed once per agent, episode 0 steps 0-4", stepped == [(0, k) for k in range(5)] and all(len(obs[a]) >= 5 for a in commands), stepped)
        # Reset while paused at step 5: the first episode is cut at 5 of its 50 steps.
        r = once(reset, Trigger.Request())
        rep.add("~/reset answers with success, naming the episode and the step", bool(r) and r.success and "episode 1 reset at step 5" in r.message, r and r.message)
        r = once(pause, SetBool.Request(data=False))
        rep.add("~/pause false lets it run", bool(r) and r.success, r and r.message)
        r = once(step, Step.Request(steps=2))
        rep.add("~/step while running is refused with a reason", bool(r) and not r.success and "pause it first" in r.message, r and r.message)
        spin_until(node, lambda: all(any(ns(o.header.stamp) == 5 * STEP_NS for o in obs[a]) for a in commands), 60)
        after = [(o.episode, o.step) for a in commands for o in obs[a] if ns(o.header.stamp) == 5 * STEP_NS]
        first_episode = max((o.step for a in commands for o in obs[a] if o.episode == 0), default=None)
        rep.add(
            "after ~/reset the next step is step 0 of episode 1; episode 0 ended at its 5th step",
            after and all(e == (1, 0) for e in after) and first_episode == 4,
            (after, first_episode),
        )
    # Every agent's velocity settles at its command late in an episode.
    late = lambda a: [o for o, step in odom[a] if step >= 20]
    spin_until(node, lambda: all(len(late(a)) >= 40 for a in commands), args["timeout"])
    for a, (frame, vx, vy) in commands.items():
        late_world = [world_velocity(o) for o in late(a)]
        late_base = [(o.twist.twist.linear.x, o.twist.twist.linear.y) for o in late(a)]
        base = frame.endswith("base_link") or (frame == "" and args["default_frame"] == "base_link")
        kind = f"{'Twist' if plain else 'TwistStamped'} in {'base_link' if base else 'world'}"
        if base:
            ok, detail = settled(late_base, vx * speed, vy * speed)
            frames = {(o.header.frame_id, o.child_frame_id) for o in late(a)}
            rep.add(f"{a}: odometry in {prefix}{a}/odom, twist in {prefix}{a}/base_link", frames == {(f"{prefix}{a}/odom", f"{prefix}{a}/base_link")}, frames)
            rep.add(f"{a}: a {kind} command ({vx * speed:.3f}, {vy * speed:.3f}) is its odometry's twist in base_link", ok, detail)
        else:
            ok, detail = settled(late_world, vx * speed, vy * speed)
            rep.add(f"{a}: a {kind} command ({vx * speed:.3f}, {vy * speed:.3f}) is its velocity in the world", ok, detail)
    if args["services"]:
        # A bad command makes the simulator's health a warning, counted as its status counts it.
        bad = TwistStamped()
        bad.header.stamp = obs["uav"][-1].header.stamp
        bad.twist.linear.x = float("nan")
        seen = len(diags)
        pubs["uav"].publish(bad)

        def warned():
            for m in diags[seen:]:
                for st in m.status:
                    if st.hardware_id == stream and level_of(st) == 1 and "refused" in st.message:
                        return st
            return None

        spin_until(node, lambda: warned() is not None, 60)
        st = warned()
        # The status comes at its own rate, so the warning may come first: wait for a
        # status that has counted the command too.
        agrees = lambda: st is not None and [s.refused_commands for s in mine()][-1:] == [int(diag_values(st)["refused commands"])]
        spin_until(node, agrees, 30)
        counted = agrees()
        rep.add("a NaN cmd_vel turns the simulator's /diagnostics to WARN, counted as its status counts it", st is not None and counted, st and (st.message, diag_values(st).get("refused commands"), [s.refused_commands for s in mine()][-1:]))
        # A policy node that has no weights cannot do its job: ERROR, saying why.
        idle = args["idle_policy"]
        error = lambda: next((st for m in diags for st in m.status if st.hardware_id == idle and level_of(st) == 2), None)
        spin_until(node, lambda: error() is not None, 60)
        rep.add(f"{idle} without weights reports ERROR on /diagnostics, saying why", error() is not None and "no weights" in error().message, error() and error().message)
        r = once(pause, SetBool.Request(data=True))
        rep.add("~/pause true answers with success", bool(r) and r.success and "paused at step" in r.message, r and r.message)
        held = lambda: any(s.state == "paused" for s in mine()[-1:])
        spin_until(node, held, 60)
        counted = sum(len(odom[a]) for a in commands)
        spin_until(node, lambda: False, 1.0)
        rep.add("~/pause true holds it: status paused, no odometry for a second", held() and sum(len(odom[a]) for a in commands) == counted, (mine()[-1].state if mine() else None, counted))
    # Frames under the simulator's namespace.
    spin_until(node, lambda: False, 1.0)
    static = {(t.header.frame_id, t.child_frame_id) for m in statics for t in m.transforms}
    want = {("world", f"{prefix}{a}/odom") for a in commands}
    rep.add(f"/tf_static names {prefix}<agent>/odom", want <= static, sorted(static))
    parents = {f"{prefix}{a}/odom" for a in commands}
    children = {t.child_frame_id for m in tf for t in m.transforms if t.header.frame_id in parents}
    rep.add(f"/tf names {prefix}<agent>/base_link", {f"{prefix}{a}/base_link" for a in commands} <= children, sorted(children))
    # Stamps: simulated, or the wall clock when the simulator is told use_sim_time:=false.
    wall = time.time_ns()
    stamps = [ns(t.header.stamp) for m in tf for t in m.transforms if t.header.frame_id in parents]
    stamps += [ns(o.header.stamp) for a in commands for o, _ in odom[a]]
    stamps += [ns(m.header.stamp) for m in diags if any(st.hardware_id == stream for st in m.status)]
    if args["sim_time"]:
        ok = stamps and all(t % STEP_NS == 0 and t < wall // 2 for t in stamps)
        rep.add("/tf, odometry and /diagnostics stamped in simulated time", ok, stamps[-3:])
    else:
        ok = stamps and all(abs(t - wall) < 600 * 1_000_000_000 for t in stamps)
        rep.add("with use_sim_time:=false, /tf, odometry and /diagnostics stamped with the system clock", ok, stamps[-3:])


# ---------------------------------------------------------------------------------------
# health_error: a node that cannot do its job says so on /diagnostics before it stops


@check("interop_health_error")
def health_error(args, rep, node):
    who, says = args["node"], args["says"]
    errors = []

    def take(m):
        errors.extend(st for st in m.status if st.hardware_id == who and level_of(st) == 2)

    node.create_subscription(DiagnosticArray, "/diagnostics", take, qos(1000))
    ready()
    spin_until(node, lambda: any(says in st.message for st in errors), args["timeout"])
    said = [st.message for st in errors if says in st.message]
    rep.add(f"{who} reports ERROR on /diagnostics saying '{says}'", said, said[-1:] or [st.message for st in errors][-2:])


# ---------------------------------------------------------------------------------------
# answers: one agent's observations and the commands answering them, written out for the
# Rust side to check against its own policy (the ONNX node example drives the agent)


@check("interop_answers")
def answers(args, rep, node):
    root = Path(__file__).resolve().parents[2]
    sys.path[:0] = [str(root / "msgs" / "tests")]
    from cdr_check import to_plain  # a message as serde's JSON of the Rust struct

    agent = args["agent"]
    obs, cmds, status = {}, {}, []
    node.create_subscription(AgentObservation, f"/{agent}/observation", lambda m: obs.setdefault(ns(m.header.stamp), m), qos(1000))
    node.create_subscription(TwistStamped, f"/{agent}/cmd_vel", lambda m: cmds.setdefault(ns(m.header.stamp), m), qos(1000))
    node.create_subscription(SimulatorStatus, "/maddpg/simulator_status", lambda m: status.append(m.state), qos(100))
    ready()
    # The simulator starts paused: a volatile writer's samples reach only readers matched
    # by then, so it goes on once the agent's observation and command publishers are seen
    # here (and a second more for the match).
    seen = lambda: node.count_publishers(f"/{agent}/observation") > 0 and node.count_publishers(f"/{agent}/cmd_vel") > 0
    rep.add(f"the {agent} observation and command publishers are seen", spin_until(node, seen, args["timeout"]))
    spin_until(node, lambda: False, 1.0)
    pause = node.create_client(SetBool, "/simulator/pause")
    went = wait_for_service(node, pause, 60) and call(node, pause, SetBool.Request(data=False), timeout=30.0, attempts=1)
    rep.add("the simulator let go", bool(went) and went.success, went and went.message)
    spin_until(node, lambda: "finished" in status, args["timeout"])
    spin_until(node, lambda: False, 1.0)
    rep.add("the simulator finished", "finished" in status, status[-3:])
    # Observations sent before rclpy's reader was matched are not ours to see (as in the
    # watch check); from the first one seen, every command answers one.
    first = min(obs, default=0)
    later = {t: c for t, c in cmds.items() if t >= first}
    pairs = [
        {"observation": to_plain(obs[t]), "command": [c.twist.linear.x, c.twist.linear.y], "frame": c.header.frame_id}
        for t, c in sorted(later.items())
        if t in obs
    ]
    Path(args["out"]).write_text(json.dumps(pairs))
    rep.add(f"every {agent} command from the first observation seen answers one", pairs and len(pairs) == len(later), f"{len(pairs)} pairs of {len(later)} commands ({len(cmds)} in all), {len(obs)} observations")


# ---------------------------------------------------------------------------------------
# odometry_inputs: a policy node fed the standard messages a stack has (every agent's
# odometry, the animals' poses) answers as one fed the observation of the same state


@check("interop_odometry_inputs")
def odometry_inputs(args, rep, node):
    root = Path(__file__).resolve().parents[2]
    sys.path[:0] = [str(root / "msgs" / "tests")]
    from cdr_check import from_plain
    from geometry_msgs.msg import Pose, PoseArray

    agent, state = args["agent"], args["state"]
    stamp_ns = 4_200_000_000
    odom_pubs = {a: node.create_publisher(Odometry, f"/{a}/odom", qos(10)) for a in AGENTS}
    animals_pub = node.create_publisher(PoseArray, "/world/animals", qos(10))
    obs_pub = node.create_publisher(AgentObservation, f"/ref/{agent}/observation", qos(10))
    got = {}
    node.create_subscription(TwistStamped, f"/{agent}/cmd_vel", lambda m: got.setdefault("odometry", m), qos(10))
    node.create_subscription(TwistStamped, f"/ref/{agent}/cmd_vel", lambda m: got.setdefault("observation", m), qos(10))
    obs_msg = from_plain(AgentObservation, args["observation"])
    ready()

    def odometry(a, k):
        (px, py), (vx, vy) = state["agents"][k]
        # Any heading will do: the twist is in base_link, turned by it.
        yaw = 0.4 + 1.1 * k
        m = Odometry()
        # The others' odometry is older: the answer carries the agent's own stamp.
        t = stamp_ns if a == agent else stamp_ns - (k + 1) * STEP_NS
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1_000_000_000)
        m.header.frame_id, m.child_frame_id = f"{a}/odom", f"{a}/base_link"
        m.pose.pose.position.x, m.pose.pose.position.y = px, py
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        c, s_ = math.cos(yaw), math.sin(yaw)
        m.twist.twist.linear.x, m.twist.twist.linear.y = c * vx + s_ * vy, -s_ * vx + c * vy
        return m

    animals = PoseArray()
    animals.header.frame_id = "world"
    for x, y in state["landmarks"]:
        p = Pose()
        p.position.x, p.position.y = x, y
        animals.poses.append(p)

    def publish_all():
        for k, a in enumerate(AGENTS):
            odom_pubs[a].publish(odometry(a, k))
        animals_pub.publish(animals)
        obs_pub.publish(obs_msg)
        return False

    end = time.time() + args["timeout"]
    while time.time() < end and len(got) < 2:
        publish_all()
        spin_until(node, lambda: len(got) == 2, 0.2)
    a, b = got.get("odometry"), got.get("observation")
    rep.add("both policy nodes answered", a is not None and b is not None, sorted(got))
    if a is not None and b is not None:
        diff = max(abs(a.twist.linear.x - b.twist.linear.x), abs(a.twist.linear.y - b.twist.linear.y))
        rep.add(
            "the odometry-fed command equals the observation-fed one for the same state",
            diff <= 1e-6 and math.hypot(b.twist.linear.x, b.twist.linear.y) > 0,
            f"{(a.twist.linear.x, a.twist.linear.y)} vs {(b.twist.linear.x, b.twist.linear.y)}: {diff:.2e}",
        )
        rep.add(
            "it is stamped with the newest odometry, in the agent's odom frame",
            ns(a.header.stamp) == stamp_ns and a.header.frame_id == f"{agent}/odom",
            (ns(a.header.stamp), a.header.frame_id),
        )


# ---------------------------------------------------------------------------------------
# installed: the nodes of a colcon install tree (lib/maddpg_nodes/) join the graph


@check("interop_installed")
def installed(args, rep, node):
    """args: agent, nodes ([[namespace, name]...]), timeout. Run with the install's
    setup.bash sourced: maddpg_msgs is the one colcon built."""
    agent = args["agent"]
    got = {"observation": 0, "cmd_vel": 0}

    def count(kind):
        def add(_msg):
            got[kind] += 1

        return add

    node.create_subscription(AgentObservation, f"/{agent}/observation", count("observation"), qos(1000))
    node.create_subscription(TwistStamped, f"/{agent}/cmd_vel", count("cmd_vel"), qos(1000))
    ready()
    want = {tuple(n) for n in args["nodes"]}
    listed = lambda: {(n_ns, n) for n, n_ns in node.get_node_names_and_namespaces()}
    spin_until(node, lambda: want <= listed() and all(got.values()), args["timeout"])
    rep.add("rclpy lists the installed nodes", want <= listed(), sorted(listed()))
    rep.add(f"the installed simulator's {agent} observations reach rclpy", got["observation"] > 0, got)
    rep.add(f"the installed policy's {agent} commands reach rclpy", got["cmd_vel"] > 0, got)


# ---------------------------------------------------------------------------------------
# batches: a vectorized training run (simulator worlds > 1) read from rclpy


@check("interop_batches")
def batches(args, rep, node):
    worlds = args["worlds"]
    obs = {a: [] for a in AGENTS}
    cmds = {a: [] for a in AGENTS}
    got = {"transitions": [], "sim": [], "train": []}
    for a in AGENTS:
        node.create_subscription(AgentObservationBatch, f"/{a}/observation_batch", lambda m, a=a: obs[a].append(m), qos())
        node.create_subscription(CommandBatch, f"/{a}/command_batch", lambda m, a=a: cmds[a].append(m), qos())
    node.create_subscription(TransitionBatch, "/maddpg/transitions", lambda m: got["transitions"].append(m), qos())
    node.create_subscription(SimulatorStatus, "/maddpg/simulator_status", lambda m: got["sim"].append(m), qos(100))
    node.create_subscription(TrainingStatus, "/maddpg/training_status", lambda m: got["train"].append(m), qos(100))
    ready()
    seen = lambda: all(node.count_publishers(f"/{a}/observation_batch") > 0 for a in AGENTS) and all(
        node.count_publishers(f"/{a}/command_batch") > 0 for a in AGENTS
    )
    unpause_once_seen(node, rep, seen, "every agent's batch publishers are seen")
    topics = {}

    def look():
        for t, types in node.get_topic_names_and_types():
            topics.setdefault(t, set()).update(types)

    look()
    over = lambda: any(m.state == "finished" for m in got["sim"]) and any(m.state == "finished" for m in got["train"])
    spin_until(node, over, args["timeout"])
    # The last transitions in flight: every one the simulator counted, or a generous wait.
    sim_steps = lambda: next((m.steps for m in reversed(got["sim"]) if m.state == "finished"), None)
    all_here = lambda: sim_steps() == sum(len(b.transitions) for b in got["transitions"])
    spin_until(node, all_here, 60)
    rep.add("the simulator and the trainer reach 'finished'", over(), [m.state for m in got["sim"]][-3:])
    want = {f"/{a}/observation_batch": "maddpg_msgs/msg/AgentObservationBatch" for a in AGENTS}
    want.update({f"/{a}/command_batch": "maddpg_msgs/msg/CommandBatch" for a in AGENTS})
    wrong = {t: topics.get(t) for t, ty in want.items() if ty not in topics.get(t, [])}
    rep.add("the batch topics are listed with their ROS types", not wrong, f"wrong or missing: {wrong}")
    per_robot = [t for t in topics for a in AGENTS if t in (f"/{a}/observation", f"/{a}/cmd_vel")]
    rep.add("no per-robot observation or cmd_vel topic in the vectorized mode", not per_robot, per_robot)

    for a, dim in zip(AGENTS, [34, 34, 34]):
        b = obs[a]
        bad = [
            (ns(m.header.stamp), list(m.worlds))
            for m in b
            if not (
                m.obs_dim == dim
                and 0 < len(m.worlds) <= worlds
                and list(m.worlds) == sorted(set(m.worlds))
                and len(m.inputs) == dim * len(m.worlds)
                and len(m.episodes) == len(m.worlds) == len(m.steps)
                and m.header.frame_id == "world"
                and m.agent_name == a
                and ns(m.header.stamp) % STEP_NS == 0
                and all(math.isfinite(x) for x in m.inputs)
            )
        ]
        rep.add(f"{a}: observation batches hold {dim} inputs per world, in the world frame", len(b) >= 20 and not bad, f"{len(b)} batches, bad {bad[:3]}")
        rep.add(f"{a}: the first batch steps all {worlds} worlds", bool(b) and list(b[0].worlds) == list(range(worlds)), b[0].worlds if b else None)
        by_stamp = {ns(m.header.stamp): list(m.worlds) for m in b}
        # One stamp a step, the same for every world; worlds only go idle (their share of
        # the episodes played), so each step's worlds hold the next step's.
        stamps = sorted(by_stamp)
        shrinking = all(set(by_stamp[t]) >= set(by_stamp[u]) for t, u in zip(stamps, stamps[1:]))
        rep.add(f"{a}: a batch per step, its worlds only ever going idle", shrinking, [len(by_stamp[t]) for t in stamps][-8:])
        c = cmds[a]
        unmatched = [ns(m.header.stamp) for m in c if by_stamp.get(ns(m.header.stamp)) != list(m.worlds) or len(m.linear) != len(m.worlds)]
        rep.add(f"{a}: every command batch answers an observation batch's stamp and worlds", len(c) >= 20 and not unmatched, f"{len(c)} answers, unmatched {unmatched[:5]}")
    # Counts over all worlds: the simulator's steps are its worlds' transitions, as the
    # trainer counted them stream by stream, and as rclpy received them.
    streams = ["/simulator"] + [f"/simulator/{w}" for w in range(1, worlds)]
    seen_streams = {t.stream_id for b in got["transitions"] for t in b.transitions}
    rep.add("transitions name one stream per world", seen_streams == set(streams), sorted(seen_streams))
    last_sim = next((m for m in reversed(got["sim"]) if m.state == "finished"), None)
    last_train = next((m for m in reversed(got["train"]) if m.state == "finished"), None)
    taken = None
    if last_train is not None:
        taken = sum(n for i, n in zip(last_train.stream_ids, last_train.stream_transitions) if i in streams)
    received = sum(len(b.transitions) for b in got["transitions"])
    rep.add(
        "the simulator's steps are every world's transitions, as the trainer took them and rclpy got them",
        last_sim is not None and last_sim.steps == taken == received and last_sim.stream_id == "/simulator",
        f"simulator {last_sim.steps if last_sim else None}, trainer {taken}, rclpy {received}",
    )
    rep.add(
        "the simulator's episodes are the run's, over all worlds",
        last_sim is not None and last_train is not None and last_sim.episodes == last_train.episodes == args["episodes"],
        f"simulator {last_sim.episodes if last_sim else None}, trainer {last_train.episodes if last_train else None}",
    )


# outsider: an rclpy node without DDS Security beside a secured graph


@check("outsider")
def outsider(args, rep, node):
    """Publishes, unasked and all along, what would disturb the graph if it got in (NaN and
    too-fast commands, out-of-range transitions of a stream of its own, NaN weights far
    ahead) and listens to everything the graph sends, until args["stop_file"] exists.
    With args["secured"] the graph must stay invisible to it; without (the control run
    beside an unsecured graph) it must see and receive the graph."""
    nan_pub = node.create_publisher(TwistStamped, "/uav/cmd_vel", qos(10))
    fast_pub = node.create_publisher(TwistStamped, "/ranger/cmd_vel", qos(10))
    forged_pub = node.create_publisher(TransitionBatch, "/maddpg/transitions", qos(100))
    weights_pub = node.create_publisher(PolicyWeights, "/uav/policy_weights", qos(1, latched=True))
    sent = {"nan commands": 0, "fast commands": 0, "forged transitions": 0, "nan weights": 0}
    got = {}

    def count(what):
        def on(_m):
            got[what] = got.get(what, 0) + 1

        return on

    for topic, kind, q in [
        ("/ranger/observation", AgentObservation, qos(10)),
        ("/ranger/observation_batch", AgentObservationBatch, qos(10)),
        ("/ranger/odom", Odometry, qos(10)),
        ("/maddpg/episodes", Episode, qos(100)),
        ("/maddpg/training_status", TrainingStatus, qos(100)),
        ("/maddpg/simulator_status", SimulatorStatus, qos(100)),
        ("/ranger/policy_weights", PolicyWeights, qos(1, latched=True)),
        ("/rosout", Log, qos(latched=True)),
        ("/clock", Clock, qos(10, reliable=False)),
    ]:
        node.create_subscription(kind, topic, count(topic), q)

    def forge():
        now = node.get_clock().now().to_msg()
        for pub, value, key in [(nan_pub, float("nan"), "nan commands"), (fast_pub, 1.0e9, "fast commands")]:
            cmd = TwistStamped()
            cmd.header.stamp = now
            cmd.header.frame_id = "world"
            cmd.twist.linear.x = value
            pub.publish(cmd)
            sent[key] += 1
        t = Transition()
        t.stream_id, t.episode, t.step = "/forged", 0, sent["forged transitions"]
        t.obs_dims = [1]
        t.obs, t.next_obs = [1.0e30], [1.0e30]
        t.actions, t.rewards, t.original_rewards = [0.0, 0.0], [0.0], [0.0]
        batch = TransitionBatch()
        batch.transitions = [t]
        forged_pub.publish(batch)
        sent["forged transitions"] += 1
        w = PolicyWeights()
        w.agent_id, w.agent_name, w.version, w.train_step = 2, "uav", 10**9, 0
        w.layer_sizes, w.actor_head = [34, 4, 2], "tanh"
        w.params = [float("nan")] * (34 * 4 + 4 + 4 * 2 + 2)
        weights_pub.publish(w)
        sent["nan weights"] += 1

    node.create_timer(0.02, forge)
    ready()
    stop = Path(args["stop_file"])
    spin_until(node, stop.exists, args["timeout"])
    rep.add("the graph ran while the outsider was there", stop.exists())
    rep.add("it sent commands, transitions and weights all along", all(v > 10 for v in sent.values()), sent)
    # Its own endpoints aside, the graph's are invisible to it.
    seen = {t: node.count_publishers(t) for t in ["/ranger/observation", "/maddpg/training_status", "/maddpg/episodes", "/clock"]}
    seen.update({f"{t} (readers)": node.count_subscribers(t) for t in ["/uav/cmd_vel", "/maddpg/transitions", "/uav/policy_weights"]})
    if args["secured"]:
        rep.add("it discovered none of the graph's publishers or subscribers", all(v == 0 for v in seen.values()), seen)
        rep.add("it received nothing the graph published", not got, got)
    else:
        rep.add("unsecured, it discovered the graph's publishers and subscribers", all(v > 0 for v in seen.values()), seen)
        rep.add("unsecured, it received observations, weights and statuses", all(got.get(t, 0) > 0 for t in ["/ranger/observation", "/ranger/policy_weights", "/maddpg/training_status"]), got)


def main():
    check = sys.argv[1]
    args = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
    checks = {"watch": watch, "params": params, "policy": policy, "world": world, "hostile": hostile, "hung": hung}
    checks.update({"conventions": conventions, "control": control, "health_error": health_error, "answers": answers})
    checks.update({"odometry_inputs": odometry_inputs, "installed": installed, "batches": batches})
    checks.update({"outsider": outsider})
    checks[check](args)


if __name__ == "__main__":
    main()
