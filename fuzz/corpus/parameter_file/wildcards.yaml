/**:
  ros__parameters:
    seed: 3
/**/policy:
  ros__parameters:
    explore: false
/uav/policy:
  ros__parameters:
    agent: uav
trainer:
  ros__parameters:
    hidden: [8, 8]
    lr: 0.005
    run_dir: /tmp/x
