# Consecutive steps of one simulator's stream, for the replay buffer of the trainer.
# Topic: /maddpg/transitions, simulator -> trainer (reliable, keep the last 4096 batches).
# A batch never spans two episodes: it ends at the simulator's `transitions_per_message`
# steps or at the episode's last step, whichever comes first. One message per step cost
# the lock-step graph a DDS sample and its acknowledgement per step; a batch of 25
# ranger_poacher_uav steps is about 23 KB.

# The steps, oldest first.
Transition[] transitions
