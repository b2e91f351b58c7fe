# maddpg launch deploy --weights runs/<run>: a finished run's policies play
# ranger_poacher_uav in real time (10 steps/s, the world's own time), no trainer.
# The launcher gives each policy node -p weights_file:=<run> and -p explore:=false.
/**/simulator:
  ros__parameters:
    scenario: ranger_poacher_uav
    mode: realtime
    rate: 10.0
    command_timeout: 0.5
    episodes: 10
    visualization_every: 1
/**/policy:
  ros__parameters:
    scenario: ranger_poacher_uav
    explore: false
