# rv_recorder parameters (ROS 2 params file):
#   python -m rv_rig.recorder --ros-args --params-file examples/recorder_params.yaml
rv_recorder:
  ros__parameters:
    output: bags/run             # the bag's directory (rosbag2 layout); must not exist yet
    namespace: ''                # the contract's topics under it ('': the node's ROS namespace, __ns; /rv at root),
                                 # and /diagnostics
    split_size_mb: 0.0           # a new .mcap past this size, MiB (0 = never)
    split_duration_s: 0.0        # a new .mcap past this much recorded time, s (0 = never)
    min_free_mb: 200.0           # stop cleanly (exit code 3) below this free disk space, MiB
    context_file: ''             # JSON of the run's context (preset, program, ...) for the MCAP metadata
    offer_grace_s: 2.0           # hold a topic's first messages up to this long for its publishers' QoS, 0-60 s
