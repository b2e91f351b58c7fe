# One environment step, for the replay buffer of the trainer.
# One element of a TransitionBatch on /maddpg/transitions, simulator -> trainer.
# Per-agent vectors are concatenated in the game's agent order
# (ranger_poacher_uav: poacher, ranger, uav).

# Which simulator produced this transition.
string stream_id

# The episode's index in that simulator's stream (0-based).
uint64 episode

# Which step of the episode this is, 1-based: next_obs was observed after `step` steps
# (the `step` of the AgentObservation messages of next_obs).
uint32 step

# Per agent, the length of its observation (the network input), e.g. [34, 34, 34].
uint32[] obs_dims

# Every agent's network input before the step, concatenated (sum(obs_dims) values).
float32[] obs

# Every agent's network input after the step, concatenated (sum(obs_dims) values).
float32[] next_obs

# Every agent's control u = (u_x, u_y) applied in this step, 2 values per agent, in
# [-1, 1]; the world's force on the agent is u times its acceleration. This is the
# action the centralised critics see.
float32[] actions

# Per agent, the reward to train on (the shaped reward when shaping is on, else the
# game's original reward).
float32[] rewards

# Per agent, the game's original reward for this step (for reports and curves).
float32[] original_rewards

# The game reached a terminal state in this step (the poacher was caught or an animal
# captured): targets do not bootstrap. False when only the time limit ran out.
bool done

# The episode is over after this step (done, or the time limit): the simulator resets.
bool episode_over
