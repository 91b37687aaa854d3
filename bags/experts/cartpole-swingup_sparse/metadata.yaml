rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    sac_eo.controller: swingup
    sac_eo.expert_returns: '[768.0, 767.0, 768.0, 766.0]'
    sac_eo.observation_names: '["position[0]", "position[1]", "position[2]", "velocity[0]",
      "velocity[1]"]'
    sac_eo.seed: '1000'
    sac_eo.task: cartpole-swingup_sparse
  duration:
    nanoseconds: 40030000000
  files:
  - duration:
      nanoseconds: 40030000000
    message_count: 4008
    path: cartpole-swingup_sparse.mcap
    starting_time:
      nanoseconds_since_epoch: 1798206466327749066
  message_count: 4008
  relative_file_paths:
  - cartpole-swingup_sparse.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1798206466327749066
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 4004
    topic_metadata:
      name: /expert/state
      offered_qos_profiles: []
      serialization_format: cdr
      type: sac_eo_msgs/msg/ExpertState
      type_description_hash: 
        RIHS01_c0a4de1aa42e2254d7f0c7c419ea4ff25b4a665c767ff0d815970546566af6b9
  - message_count: 4
    topic_metadata:
      name: /expert/episode_return
      offered_qos_profiles: []
      serialization_format: cdr
      type: sac_eo_msgs/msg/EpisodeReturn
      type_description_hash: 
        RIHS01_95c81cd05df431ebc9252c33225bb25b22db41a5144b78164b996568dd1747b8
  version: 9
