# What one agent perceives at one simulation step, in structured form, so that another
# robot stack can fill it in. The policy turns it into the network input with the same
# encoder the in-process trainer uses (maddpg_world::Observation::encode).
# Topic: /<agent>/observation, simulator -> policy.
# Frame: "world" (the game's plane, x and y; z is always 0). Units: m, m/s.
# Readers use x and y only; z is written as 0 and ignored on input.

# stamp: the simulation time of the step this observation follows (the /clock time;
# one step is 0.1 s). frame_id: "world".
# A command answering this observation carries the same stamp in its header.
std_msgs/Header header

# The game: "simple" or "ranger_poacher_uav".
string scenario

# The observer's index in the game's agent order
# (ranger_poacher_uav: 0 poacher, 1 ranger, 2 uav; simple: 0).
uint8 agent_id

# The observer's name ("poacher", "ranger", "uav"; "agent 0" in simple).
string agent_name

# The observer's absolute position in the world frame, m (z = 0).
geometry_msgs/Point position

# The observer's absolute velocity in the world frame, m/s (z = 0).
geometry_msgs/Vector3 velocity

# Every other agent, one entry each, in id order skipping the observer; `visible` says
# whether it is seen. ranger_poacher_uav: 2 entries; simple: empty.
# (Readers accept the entries in any order.)
OtherAgent[] others

# The animals' (the game's landmarks') absolute positions in the world frame, m (z = 0),
# in landmark order. ranger_poacher_uav: the 8 animals; simple: the one landmark.
geometry_msgs/Point[] animals

# Per animal, in the order of `animals`: consecutive steps the poacher has been on it
# (within 0.135 m); the animal is captured at 20. Public knowledge, not part of the
# network input. ranger_poacher_uav: 8 entries; simple: empty.
uint32[] capture_steps

# The episode's index in this simulator's stream (0-based).
uint64 episode

# Steps taken in this episode when the observation was made (0 right after a reset).
uint32 step

# Which simulator produced this observation (several simulators can feed one trainer).
string stream_id
