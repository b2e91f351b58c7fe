# The in-process trainer's and the trainer node's parameters for ranger_poacher_uav,
# the original's defaults. Use: maddpg train --config params/trainer.yaml
trainer:
  ros__parameters:
    scenario: ranger_poacher_uav
    episodes: 3000
    max_episode_len: 50
    save_rate: 500
    seed: 0
    num_adversaries: 1
    good_policy: maddpg
    adv_policy: maddpg
    scripted_plays: scripted
    # opponent_pool: [] (the default; ROS 2 parameter files cannot type an empty array)
    good_demo_rate: 0.0
    adv_demo_rate: 0.0
    warm_start: ''
    reward: original
    shaping_poacher_progress: 0.5
    shaping_poacher_capture: 0.0
    shaping_poacher_step_cost: 0.0
    shaping_chase_unseen: false
    symmetric_replay: false
    select_every: 0
    select_episodes: 1000
    select_seed: 54321
    lr: 0.01
    lr_end: 0.0
    adam_beta1: 0.9
    adam_beta2: 0.999
    adam_eps: 1.0e-8
    gamma: 0.95
    tau: 0.01
    batch_size: 1024
    buffer_capacity: 1000000
    update_every: 100
    grad_clip: 0.5
    hidden:
    - 64
    - 64
    policy_reg: 0.001
    critic_action: control
    actor_head: gumbel
    tanh_noise_std: 0.1
    update_threads: 2
