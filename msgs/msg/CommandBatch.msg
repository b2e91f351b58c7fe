# One agent's velocity commands for each world of an AgentObservationBatch: the
# vectorized training mode's answer, as a TwistStamped's linear velocity is the
# per-robot mode's. Topic: /<agent>/command_batch, policy -> simulator (written reliable,
# depth 10; the simulator reads it best effort).

# stamp: the stamp of the AgentObservationBatch answered (lock-step's key).
# frame_id: the simulator's world_frame ("world" by default; the only frame taken, and
# what an empty frame_id means). agent_id: the commanding agent, which must be the
# topic's: a batch of another agent, for other worlds, or in another frame is refused.
std_msgs/Header header

# The commanding agent's index in the game's agent order.
uint8 agent_id

# The worlds answered: exactly the `worlds` of the observation batch, in its order.
uint32[] worlds

# Per world of `worlds`: the linear velocity, m/s, world frame (z ignored), as a
# cmd_vel's twist.linear: v = u * accel * dt / (mass * damping); a faster command is a
# full control along that axis, a NaN or infinite one is refused (zero for that world).
geometry_msgs/Vector3[] linear
