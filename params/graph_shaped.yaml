# maddpg launch --preset shaped: ranger_poacher_uav trained through the ROS 2 graph
# with the shaped reward. The trainer's parameters are those of `maddpg train`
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
    reward: shaped
    seed: 0
/**/simulator:
  ros__parameters:
    scenario: ranger_poacher_uav
    mode: lockstep
    command_timeout: 2.0
    # Odometry and markers every 10th step: enough to watch, cheap for training.
    visualization_every: 10
/**/policy:
  ros__parameters:
    scenario: ranger_poacher_uav
    explore: true
