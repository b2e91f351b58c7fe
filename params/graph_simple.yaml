# maddpg launch simple: the one-agent `simple` game trained through the ROS 2 graph.
# Every node runs on the simulator's clock (/clock), as the nodes of a simulation do.
/**:
  ros__parameters:
    use_sim_time: true
trainer:
  ros__parameters:
    scenario: simple
    episodes: 3000
    seed: 0
/**/simulator:
  ros__parameters:
    scenario: simple
    mode: lockstep
    command_timeout: 2.0
    visualization_every: 10
/**/policy:
  ros__parameters:
    scenario: simple
    explore: true
