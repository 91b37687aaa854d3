rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    sac_eo.controller: ik
    sac_eo.expert_returns: '[982.0, 1000.0, 989.0, 992.0]'
    sac_eo.observation_names: '["position[0]", "position[1]", "to_target[0]", "to_target[1]",
      "velocity[0]", "velocity[1]"]'
    sac_eo.seed: '1000'
    sac_eo.task: reacher-easy
  duration:
    nanoseconds: 80060000000
  files:
  - duration:
      nanoseconds: 80060000000
    message_count: 4008
    path: reacher-easy.mcap
    starting_time:
      nanoseconds_since_epoch: 1798159167856295020
  message_count: 4008
  relative_file_paths:
  - reacher-easy.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1798159167856295020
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
