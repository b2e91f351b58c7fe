# One agent's actor network, for the policy node.
# Topic: /<agent>/policy_weights, trainer -> policy (reliable, transient local, depth 1).
# The network: hidden layers relu(x W + b), the last layer linear (x W + b).
# For ranger_poacher_uav's actor (34 -> 64 -> 64 -> 5) the message is about 27 KB.

# The agent's index in the game's agent order.
uint8 agent_id

# The agent's name ("poacher", "ranger", "uav"; "agent 0" in simple).
string agent_name

# Increases by one with every message the trainer publishes for this agent.
uint64 version

# The trainer's step count (environment steps seen) when the weights were taken.
uint64 train_step

# The layer sizes [input, hidden..., output], e.g. [34, 64, 64, 5].
uint32[] layer_sizes

# How the output becomes a control: "gumbel" (5 logits, a = softmax(out),
# u = (a1 - a2, a3 - a4)) or "tanh" (2 outputs, u = tanh(out)).
string actor_head

# All parameters, flat: for each layer l in order, its weight W_l (fan_in x fan_out,
# row-major: index i * fan_out + j connects input i to output j), then its bias b_l
# (fan_out values). The layout of maddpg_learn::Mlp::params().
float32[] params
