# maddpg launch (the default preset): ranger_poacher_uav trained through the ROS 2 graph
# with the original reward. The trainer's parameters are those of `maddpg train`
# (params/trainer.yaml lists them all with their defaults); the launcher gives every
# simulator the trainer's game, seed, episode length, reward and share of the episodes.
# Every node runs on the simulator's clock (/clock), as the nodes of a simulation do.
/**:
  ros__parameters:
    use_sim_time: true
trainer:
  ros__parameters:
    scenario: ranger_poacher_uav
    episodes: 3000
    reward: original
    seed: 0
    # Often enough for the simulators' max_steps_ahead to hold them close behind.
    status_period: 0.05
/**/simulator:
  ros__parameters:
    scenario: ranger_poacher_uav
    mode: lockstep
    command_timeout: 2.0
    # Odometry and markers every 10th step: enough to watch, cheap for training.
    visualization_every: 10
    # Hold the game while this many transitions are out and not yet taken: the policies
    # then act on weights at most this many steps (50 update rounds) behind the trainer's.
    max_steps_ahead: 5000
/**/policy:
  ros__parameters:
    scenario: ranger_poacher_uav
    explore: true
