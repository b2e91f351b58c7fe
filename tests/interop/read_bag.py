"""Reads a bag the simulator recorded with two readers we did not write, and checks it
against the run (run by tests/interop.rs).

usage: python read_bag.py '{"bag": DIR, "steps": N, "episodes": E, "agents": [...]}'

- mcap-ros2-support decodes every message of the MCAP file from the schemas stored in it;
- rosbags opens the bag folder as rosbag2 does (metadata.yaml, then the MCAP file) and
  decodes every message with its own CDR implementation from the same schemas.
Prints one JSON line {"check": "bag", "results": [[name, ok, detail], ...]}; exit 1 on a
failure. No DDS: files only.
"""

import json
import sys
from pathlib import Path

import numpy as np
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader

STEP_NS = 100_000_000


def ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def main():
    args = json.loads(sys.argv[1])
    bag = Path(args["bag"])
    agents = args["agents"]
    results = []

    def add(name, ok, detail=""):
        results.append([name, bool(ok), str(detail)[:600]])

    mcaps = sorted(bag.glob("*.mcap"))
    add("the bag folder has metadata.yaml and one MCAP file", (bag / "metadata.yaml").is_file() and len(mcaps) == 1, [p.name for p in bag.iterdir()])
    by_topic = {}
    for m in read_ros2_messages(str(mcaps[0])):
        by_topic.setdefault(m.channel.topic, []).append(m.ros_msg)
    counts = {t: len(v) for t, v in by_topic.items()}
    add("mcap-ros2-support decodes every message", sum(counts.values()) > 0, counts)

    with AnyReader([bag]) as reader:
        rb_counts = {}
        rb_types = {}
        first = {}
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            rb_counts[conn.topic] = rb_counts.get(conn.topic, 0) + 1
            rb_types[conn.topic] = conn.msgtype
            first.setdefault(conn.topic, msg)
        meta_counts = {c.topic: c.msgcount for c in reader.connections}
    add("rosbags opens the folder and decodes every message", rb_counts == counts, f"rosbags {rb_counts}")
    add("metadata.yaml counts what the MCAP file holds", meta_counts == counts, f"metadata {meta_counts}")
    want_types = {"/clock": "rosgraph_msgs/msg/Clock", "/maddpg/transitions": "maddpg_msgs/msg/TransitionBatch", "/maddpg/episodes": "maddpg_msgs/msg/Episode", "/world/markers": "visualization_msgs/msg/MarkerArray"}
    for a in agents:
        want_types.update({f"/{a}/observation": "maddpg_msgs/msg/AgentObservation", f"/{a}/cmd_vel": "geometry_msgs/msg/TwistStamped", f"/{a}/odom": "nav_msgs/msg/Odometry"})
    add("every topic with its ROS type", all(rb_types.get(t) == ty for t, ty in want_types.items()), rb_types)
    # The two decoders agree (a first message of each topic, field by field where plain).
    o1 = by_topic[f"/{agents[0]}/observation"][0]
    o2 = first[f"/{agents[0]}/observation"]
    add(
        "both decoders read the same observation",
        (o1.position.x, o1.position.y, o1.agent_name, list(o1.capture_steps)) == (o2.position.x, o2.position.y, o2.agent_name, list(o2.capture_steps)),
        (o1.position.x, o2.position.x),
    )

    steps, episodes = args["steps"], args["episodes"]
    for a in agents:
        obs = {}
        for m in by_topic.get(f"/{a}/observation", []):
            obs.setdefault(ns(m.header.stamp), m)
        add(f"{a}: an observation for every step", len(obs) == steps, f"{len(obs)} stamps for {steps} steps")
        cmds = by_topic.get(f"/{a}/cmd_vel", [])
        add(f"{a}: every command answers a recorded observation", len(cmds) >= steps and all(ns(c.header.stamp) in obs for c in cmds), f"{len(cmds)} commands")
        odom = by_topic.get(f"/{a}/odom", [])
        off = [ns(m.header.stamp) for m in odom if (o := obs.get(ns(m.header.stamp))) is not None and o.step != 0 and (m.pose.pose.position.x, m.pose.pose.position.y) != (o.position.x, o.position.y)]
        add(f"{a}: odometry equals the observation of the same stamp", len(odom) == steps and not off, f"{len(odom)} odometry, off {off[:3]}")
    trs = [t for b in by_topic.get("/maddpg/transitions", []) for t in b.transitions]
    add("a transition for every step", len(trs) == steps, f"{len(trs)} transitions")
    eps = by_topic.get("/maddpg/episodes", [])
    bad = []
    for e in eps:
        mine = [t for t in trs if t.episode == e.episode and t.stream_id == e.stream_id]
        sums = np.sum([t.original_rewards for t in mine], axis=0)
        if len(mine) != e.steps or np.max(np.abs(sums - np.asarray(e.returns))) > 1e-4:
            bad.append((e.episode, e.steps, len(mine)))
    add("every episode, its returns the sums of its transitions' rewards", len(eps) == episodes and not bad, f"{len(eps)} episodes, bad {bad}")
    clock = [ns(m.clock) for m in by_topic.get("/clock", [])]
    add("/clock recorded, never decreasing", clock and clock == sorted(clock), f"{len(clock)} ticks")
    print(json.dumps({"check": "bag", "results": results}), flush=True)
    sys.exit(0 if all(ok for _, ok, _ in results) else 1)


if __name__ == "__main__":
    main()
