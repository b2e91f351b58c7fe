# What one agent perceives at one step in each of a simulator's worlds, as network
# inputs: the vectorized training mode (the simulator's `worlds` > 1), where one message
# per agent and step carries every world's observation instead of one AgentObservation
# per world. Topic: /<agent>/observation_batch, simulator -> policy (written reliable,
# depth 10; our policy reads it best effort). A policy answers with one CommandBatch.
# With worlds = 1 the simulator publishes AgentObservation on /<agent>/observation
# instead, the structured form a robot stack can fill in.

# stamp: the simulator's step (its /clock time; one step is 0.1 s), the same for every
# world: the answering CommandBatch carries it. frame_id: the simulator's world_frame
# ("world" by default).
std_msgs/Header header

# The game: "simple" or "ranger_poacher_uav".
string scenario

# The observer's index in the game's agent order
# (ranger_poacher_uav: 0 poacher, 1 ranger, 2 uav; simple: 0).
uint8 agent_id

# The observer's name ("poacher", "ranger", "uav"; "agent 0" in simple).
string agent_name

# Length of one world's network input (ranger_poacher_uav: 34; simple: 4).
uint32 obs_dim

# The worlds that step now, ascending (a world with no episode left to play is idle and
# left out), 0-based indices into the simulator's worlds.
uint32[] worlds

# Per world of `worlds`: the episode's index in that world's stream (0-based) and the
# steps taken in it (0 at the episode's start), as AgentObservation's `episode` and
# `step`.
uint64[] episodes
uint32[] steps

# Per world of `worlds`, in that order: the network input (obs_dim values each, the
# world crate's Observation::encode; positions in m and velocities in m/s in the world
# frame, relative as the original's observation is), concatenated.
float32[] inputs

# The simulator's stream_id; world w's transitions and episodes name the stream
# "<stream_id>" for w = 0 and "<stream_id>/<w>" otherwise.
string stream_id
