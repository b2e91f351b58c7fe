# What a simulator has done so far, and which commands it did not take as sent.
# Topic: /maddpg/simulator_status, simulator -> anyone, every status_period seconds and
# once when it stops.

# The stream this simulator plays (the stream_id of its transitions and episodes; with
# several worlds, world 0's, the others' being "<stream_id>/<w>").
string stream_id

# "running", "paused" (its `paused` parameter is true), "finished" (its episodes are
# done) or "stopped".
string state

# Steps taken and episodes finished, over all of the simulator's worlds (with worlds = N,
# a step of the simulator counts N; its transitions name one stream per world).
uint64 steps
uint64 episodes

# Commands that did not come in time: the agent was driven with zero for that step.
uint64 missed_commands

# Commands answering another step's stamp (late, repeated or from the future), ignored.
uint64 stale_commands

# Commands with a NaN or infinite velocity, dropped.
uint64 refused_commands

# Commands faster than the agent can be driven, applied as a full control.
uint64 clamped_commands

# Agents with no fresh command (realtime mode, past command_timeout), driven with zero.
string[] silent_agents

# Transitions published that the trainer has not yet said it took (its
# /maddpg/training_status per-stream count); 0 with no trainer heard. Large and growing: the
# link to the trainer is slow or down.
uint64 transitions_unconfirmed
