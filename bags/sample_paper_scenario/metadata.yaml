rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 40000000000
  starting_time:
    nanoseconds_since_epoch: 0
  message_count: 6452
  topics_with_message_count:
    - topic_metadata:
        name: /robot_description
        type: std_msgs/msg/String
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 1
            reliability: reliable
            durability: transient_local
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
      message_count: 1
    - topic_metadata:
        name: /tf_static
        type: tf2_msgs/msg/TFMessage
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 1
            reliability: reliable
            durability: transient_local
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087
      message_count: 1
    - topic_metadata:
        name: /tf
        type: tf2_msgs/msg/TFMessage
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 100
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087
      message_count: 801
    - topic_metadata:
        name: /motor_torque
        type: std_msgs/msg/Float64
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 10
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a
      message_count: 1
    - topic_metadata:
        name: /odom
        type: nav_msgs/msg/Odometry
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 10
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
      message_count: 801
    - topic_metadata:
        name: /pose
        type: geometry_msgs/msg/PoseStamped
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 10
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
      message_count: 801
    - topic_metadata:
        name: /twist
        type: geometry_msgs/msg/TwistStamped
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 10
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
      message_count: 801
    - topic_metadata:
        name: /joint_states
        type: sensor_msgs/msg/JointState
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 10
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
      message_count: 801
    - topic_metadata:
        name: /fin_angle
        type: sensor_msgs/msg/JointState
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 10
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
      message_count: 801
    - topic_metadata:
        name: /markers
        type: visualization_msgs/msg/MarkerArray
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 10
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf
      message_count: 801
    - topic_metadata:
        name: /clock
        type: rosgraph_msgs/msg/Clock
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 10
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
      message_count: 801
    - topic_metadata:
        name: /diagnostics
        type: diagnostic_msgs/msg/DiagnosticArray
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 10
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e
      message_count: 41
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
    - sample_paper_scenario_0.mcap
  files:
    - path: sample_paper_scenario_0.mcap
      starting_time:
        nanoseconds_since_epoch: 0
      duration:
        nanoseconds: 40000000000
      message_count: 6452
  custom_data:
    ucika_ros.source: ucika simulate (offline, no DDS)
    ucika_ros.samples: '801'
    ucika_ros.parameters.linkage.mo: '0.081'
    ucika_ros.parameters.linkage.oc: '0.165'
    ucika_ros.parameters.linkage.cf: '0.18'
    ucika_ros.parameters.linkage.fg: '0.03'
    ucika_ros.parameters.linkage.ob: '0.082'
    ucika_ros.parameters.linkage.de: '0.22'
    ucika_ros.parameters.linkage.ec: '0.025'
    ucika_ros.parameters.linkage.solution: exact
    ucika_ros.parameters.body.mass: '4.12'
    ucika_ros.parameters.body.yaw_inertia: '0.299'
    ucika_ros.parameters.body.semi_axis_vertical: '0.075'
    ucika_ros.parameters.body.semi_axis_horizontal: '0.06'
    ucika_ros.parameters.body.semi_axis_length: '0.213'
    ucika_ros.parameters.body.nose_length: '0.213'
    ucika_ros.parameters.body.area_x: '0.014'
    ucika_ros.parameters.body.area_y: '0.078'
    ucika_ros.parameters.tail.mass: '0.2'
    ucika_ros.parameters.tail.height: '0.05'
    ucika_ros.parameters.tail.crossflow_drag: '1.1'
    ucika_ros.parameters.fin.mass: '0.05'
    ucika_ros.parameters.fin.inertia: '0.0007'
    ucika_ros.parameters.fin.span: '0.17'
    ucika_ros.parameters.fin.half_chord: '0.028'
    ucika_ros.parameters.fin.spring_stiffness: '9.62'
    ucika_ros.parameters.fin.stall_angle: '0.2617993877991494'
    ucika_ros.parameters.fin.profile_drag: '0.0'
    ucika_ros.parameters.fin.normal_force_coefficient: '1.2'
    ucika_ros.parameters.fin.damping: '0.0'
    ucika_ros.parameters.motor.amplitude: '0.1308996938995747'
    ucika_ros.parameters.motor.curve_slope: '-0.366'
    ucika_ros.parameters.motor.curve_intercept: '2.667'
    ucika_ros.parameters.motor.efficiency: '0.0'
    ucika_ros.parameters.fluid.density: '998.0'
    ucika_ros.parameters.drag.cx: '0.4'
    ucika_ros.parameters.drag.cy: '0.85'
    ucika_ros.parameters.drag.cyaw: '0.85'
    ucika_ros.parameters.interpretation.drag_frame: world
    ucika_ros.parameters.interpretation.fin_moment_arm: centre_of_mass
    ucika_ros.parameters.interpretation.fin_inertia: absolute
    ucika_ros.parameters.interpretation.fin_added_mass: implicit
    ucika_ros.parameters.interpretation.body_yaw_moment: printed
    ucika_ros.parameters.physics.body_added_mass: 'false'
    ucika_ros.parameters.physics.fin_aspect_ratio: 'false'
    ucika_ros.parameters.physics.lift_stall: 'false'
    ucika_ros.parameters.physics.fin_plate_model: 'false'
    ucika_ros.parameters.physics.fin_leading_edge_suction: 'false'
    ucika_ros.parameters.physics.fin_unsteady_lift: 'false'
    ucika_ros.parameters.physics.fin_inertia_from_geometry: 'false'
    ucika_ros.parameters.physics.tail_strips: 'false'
    ucika_ros.parameters.integrator.method: rkf45
    ucika_ros.parameters.integrator.rtol: '0.001'
    ucika_ros.parameters.integrator.atol: 1e-05
    ucika_ros.parameters.integrator.fixed_step: '0.005'
    ucika_ros.parameters.integrator.max_step: '0.05'
    ucika_ros.parameters.scenario.duration: '40.0'
    ucika_ros.parameters.scenario.ramp_time: '0.0'
    ucika_ros.parameters.scenario.torque: '4.554644808743169'
    ucika_ros.parameters_profile: paper
  ros_distro: jazzy
