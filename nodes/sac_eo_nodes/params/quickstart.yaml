# A small learner for a laptop or a CI machine (point_mass-easy, cartpole-balance, ...): small
# networks and batches, training after a few hundred steps, expert states from the live
# /expert/state topic (the launch file's expert_bag starts bag_replay for it). Parameters not
# named here keep their defaults (all of them are documented in learner.yaml).
#   ros2 launch sac_eo_nodes sac_eo.launch.py task:=point_mass-easy       (the launch default)
#   ros2 run sac_eo_nodes learner --ros-args --params-file \
#     $(ros2 pkg prefix sac_eo_nodes)/share/sac_eo_nodes/params/quickstart.yaml
learner:
  ros__parameters:
    status_rate_hz: 2.0
    # The networks only: small checkpoints.
    checkpoint_with_replay: false
    expert_topic: true
    sac:
      seed: 0
      hidden: 64
      batch_size: 64
      expert_batch_size: 64
      model_batch_size: 64
      model_epochs: 2
      replay_capacity: 100000
      model_buffer_capacity: 20000
      learning_starts: 200
      random_steps: 200
      threads: 1
