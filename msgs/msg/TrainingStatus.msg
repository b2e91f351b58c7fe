# How training is going.
# Topic: /maddpg/training_status, trainer -> anyone, published periodically.

# Episodes finished (counted from the Episode messages / episode_over transitions).
uint64 episodes

# Environment steps seen (transitions accepted into the replay buffer).
uint64 train_step

# Update rounds done (one round updates every agent's critic and actor).
uint64 updates

# Transitions held by the replay buffer.
uint64 buffer_len

# Per agent, in the game's agent order: the mean original return over the recent
# episodes (the learning curve's window). Empty before the first episode ends.
float64[] mean_recent_returns

# Per agent: the critic loss of the last update round. Empty before the first update.
float32[] q_loss

# Per agent: the actor loss of the last update round. Empty before the first update.
float32[] p_loss

# Messages the trainer dropped because they did not fit the game (wrong sizes,
# non-finite values, unknown stream).
uint64 rejected_messages

# What the trainer is doing: "waiting" (no transitions yet), "warming_up" (filling the
# buffer), "training", "finished" (every episode learned from) or "stopped" (before that).
string state

# Per simulator stream, in the same order: its stream_id and the transitions taken from
# its current publisher so far (a restarted simulator counts from 0 again). A training
# simulator stays until its count reaches what it published, so none is lost with its
# process (and, with max_steps_ahead, holds its game while far ahead).
string[] stream_ids
uint64[] stream_transitions
