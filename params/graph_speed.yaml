# The graph's speed benchmark: lock-step steps per second over DDS with the three policy
# nodes and no trainer (deployment of a run's weights, deterministic actions).
#   maddpg launch --params-file params/graph_speed.yaml --weights runs/<run>
# The simulator prints "stopped after N steps, E episodes in S s (R steps/s)"; about 4000
# steps/s on the 2-core development machine, inside ../shared/tools/isolated-net; with
# --composed (every node in one process, samples handed over in process) about 20000.
# Every node runs on the simulator's clock (/clock), as the nodes of a simulation do.
/**:
  ros__parameters:
    use_sim_time: true
/**/simulator:
  ros__parameters:
    scenario: ranger_poacher_uav
    mode: lockstep
    command_timeout: 2.0
    episodes: 1000
    visualization_every: 10
    # No line per episode: a thousand of them would only slow the measurement down.
    progress: false
/**/policy:
  ros__parameters:
    scenario: ranger_poacher_uav
    explore: false
