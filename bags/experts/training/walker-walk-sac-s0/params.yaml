learner:
  ros__parameters:
    checkpoint_interval_steps: 20000
    checkpoint_with_replay: true
    domain_id: 50
    eval_episodes: 10
    eval_interval_steps: 10000
    expert_topic: false
    max_env_steps: 1000000
    run_dir: runs/experts/walker-walk-sac-s0
    sac:
      batch_size: 256
      expert_weighting: sac
      seed: 0
      threads: 1
    status_rate_hz: 2.0
