# maddpg launch deploy --weights runs/<run>: a finished run's policies play
# ranger_poacher_uav in real time (10 steps/s, the world's own time), no trainer.
# The launcher gives each policy node -p weights_file:=<run> and -p explore:=false.
# Every node runs on the simulator's clock (/clock), as the nodes of a simulation do.
/**:
  ros__parameters:
    use_sim_time: true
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
