rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    impact.ground_truth: '{"pair": "foam", "stiffness": 1000.0, "damping": 20.0, "max_penetration":
      0.04, "normal": [0.0, 0.0, -1.0], "surface": [0.45, 0.0, 0.2], "tool_frame":
      "panda_hand_tcp", "sensors": {"joint_rate_hz": 1000.0, "force_rate_hz": 500.0,
      "pose_rate_hz": 100.0, "encoder_noise_rad": 2e-05, "velocity_noise_rad_s": 0.002,
      "joint_torque_noise_nm": 0.05, "external_torque_noise_nm": 0.1, "force_noise_n":
      0.3, "moment_noise_nm": 0.01, "force_bias_n": [0.4, -0.2, 0.8], "clock_offset_s":
      0.0, "wrench_frame": "panda_link0", "epoch_ns": 1700000000000000000, "seed":
      1}, "seed": 1, "dt": 0.001, "duration_s": 6.277, "commanded_impact_velocities":
      [0.15, 0.2, 0.25, 0.3, 0.35], "pre_impact_velocities": [0.14585534293052588,
      0.1955017528136787, 0.25177653014021806, 0.3137960412304132, 0.37810489380755663],
      "peak_penetration": 0.026470617118075218, "peak_force": 28.197414229377486,
      "contact_samples": 2790, "saturation_count": [0, 0, 0, 0, 0, 0, 0]}'
  duration:
    nanoseconds: 6276000000
  files:
  - duration:
      nanoseconds: 6276000000
    message_count: 16321
    path: foam_rosbag2_mcap.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
  message_count: 16321
  relative_file_paths:
  - foam_rosbag2_mcap.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 6277
    topic_metadata:
      name: /joint_states
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 3139
    topic_metadata:
      name: /ft_sensor/wrench
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/WrenchStamped
      type_description_hash: 
        RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
  - message_count: 628
    topic_metadata:
      name: /tool_pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 6277
    topic_metadata:
      name: /external_joint_torques
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
