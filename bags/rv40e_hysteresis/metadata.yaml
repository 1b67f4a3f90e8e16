rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - rv40e_hysteresis_0.mcap
  duration:
    nanoseconds: 4000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 841
  topics_with_message_count:
  - topic_metadata:
      name: /rv/blocks/encoders
      type: sensor_msgs/msg/PointCloud2
      serialization_format: cdr
      offered_qos_profiles:
      - history: 1
        depth: 500
        reliability: 1
        durability: 2
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: 1
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 400
  - topic_metadata:
      name: /rv/blocks/torque
      type: sensor_msgs/msg/PointCloud2
      serialization_format: cdr
      offered_qos_profiles:
      - history: 1
        depth: 500
        reliability: 1
        durability: 2
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: 1
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 400
  - topic_metadata:
      name: /rv/blocks/temperature
      type: sensor_msgs/msg/PointCloud2
      serialization_format: cdr
      offered_qos_profiles:
      - history: 1
        depth: 500
        reliability: 1
        durability: 2
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: 1
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 41
  compression_format: ''
  compression_mode: ''
  custom_data: {}
  ros_distro: jazzy
  files:
  - path: rv40e_hysteresis_0.mcap
    starting_time:
      nanoseconds_since_epoch: 0
    duration:
      nanoseconds: 4000000000
    message_count: 841
