# A finished episode: how it ended and what each agent earned.
# Topic: /maddpg/episodes, simulator -> anyone, one message per episode.

# The time limit ran out.
uint8 TIMEOUT=0
# The ranger caught the poacher.
uint8 POACHER_CAUGHT=1
# The poacher captured an animal (see `animal`).
uint8 ANIMAL_CAPTURED=2

# Which simulator ran the episode.
string stream_id

# The episode's index in that simulator's stream (0-based).
uint64 episode

# How the episode ended: TIMEOUT, POACHER_CAUGHT or ANIMAL_CAPTURED.
uint8 outcome

# The captured animal's index (in AgentObservation.animals order) when outcome is
# ANIMAL_CAPTURED, else -1.
int32 animal

# Steps the episode lasted (the step of the catch or capture, or the time limit).
uint32 steps

# Per agent, in the game's agent order: the sum of the game's original rewards over the
# episode.
float64[] returns

# simple only: the agent's final distance to the landmark, m. NaN for other games.
float64 final_distance
