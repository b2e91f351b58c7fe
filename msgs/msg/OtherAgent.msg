# Another agent as the observer of an AgentObservation perceives it.
# Frame: "world" (the game's plane; z is always 0). Units: m, m/s.

# The other agent's index in the game's agent order
# (ranger_poacher_uav: 0 poacher, 1 ranger, 2 uav).
uint8 id

# The other agent's name, which is also its ROS namespace ("poacher", "ranger", "uav").
string name

# Whether the observer sees this agent now. In ranger_poacher_uav the poacher sees an
# agent within 0.3 m of itself; the ranger and the UAV share what they see of the
# poacher (ranger sight 0.3 m, UAV sight 0.5 m) and always see each other.
bool visible

# The other agent's absolute position in the world frame, m (z = 0).
# Meaningful only when visible (publishers set zeros otherwise; readers ignore it).
geometry_msgs/Point position

# The other agent's absolute velocity in the world frame, m/s (z = 0).
# Meaningful only when visible (publishers set zeros otherwise; readers ignore it).
geometry_msgs/Vector3 velocity
