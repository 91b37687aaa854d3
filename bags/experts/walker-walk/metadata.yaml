rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    sac_eo.controller: 
      checkpoint:/work/expert-runs/walker-walk-sac-s0/checkpoint
    sac_eo.expert_returns: '[918.806570310369, 923.9968561556315, 933.4438576665485,
      917.2663790778379]'
    sac_eo.observation_names: '["orientations[0]", "orientations[1]", "orientations[2]",
      "orientations[3]", "orientations[4]", "orientations[5]", "orientations[6]",
      "orientations[7]", "orientations[8]", "orientations[9]", "orientations[10]",
      "orientations[11]", "orientations[12]", "orientations[13]", "height", "velocity[0]",
      "velocity[1]", "velocity[2]", "velocity[3]", "velocity[4]", "velocity[5]", "velocity[6]",
      "velocity[7]", "velocity[8]"]'
    sac_eo.seed: '1000'
    sac_eo.task: walker-walk
  duration:
    nanoseconds: 100075000000
  files:
  - duration:
      nanoseconds: 100075000000
    message_count: 4008
    path: walker-walk.mcap
    starting_time:
      nanoseconds_since_epoch: 1797546949852120647
  message_count: 4008
  relative_file_paths:
  - walker-walk.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1797546949852120647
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
