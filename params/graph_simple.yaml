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
    # Often enough for the simulators' max_steps_ahead to hold them close behind.
    status_period: 0.05
/**/simulator:
  ros__parameters:
    scenario: simple
    mode: lockstep
    command_timeout: 2.0
    visualization_every: 10
    # Hold the game while this many transitions are out and not yet taken: the policies
    # then act on weights at most this many steps (50 update rounds) behind the trainer's.
    max_steps_ahead: 5000
/**/policy:
  ros__parameters:
    scenario: simple
    explore: true
