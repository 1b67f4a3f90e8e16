# rv_sim_node parameters (ROS 2 params file):  rv_sim_node --ros-args --params-file examples/sim_node_params.yaml
rv_sim_node:
  ros__parameters:
    preset: rv40e_class          # or a reducer YAML file
    program: hysteresis          # '' = obey the cmd/* topics (hardware in the loop)
    fidelity: torsional          # torsional | bending_torsional
    pacing: realtime             # realtime | fast (publishes /clock)
    seed: -1                     # sensor noise seed (-1: the rig config's, default 0)
    rig_config: ''               # rig YAML (drive, load, sensors), e.g. examples/rig_config.yaml
    namespace: ''                # the contract's topics under it ('': the node's ROS namespace, __ns; /rv at root)
    block_s: 0.01                # sample block length (one message per stream per block)
    control_period_s: 0.001      # commands take effect within one control period
    display_rate_hz: 200.0       # joint_states / torque / imu display topics (<= 1 kHz)
    encoder_rate_hz: 0.0         # both encoders, Hz (0: the rig config's, default 10000; else 100-1e6)
    torque_rate_hz: 0.0          # both torque flanges, Hz (0: the rig config's, default 10000)
    accel_rate_hz: 0.0           # accelerometer, Hz (0: the rig config's, default 25600)
    duration_s: 0.0              # 0 = the program's length
    autostart: true              # start the program at once (else on the sim/start service)
    exit_when_done: false
    wait_for_subscribers: 0      # start each run only when every block topic has this many subscribers (0-100)
    wait_timeout_s: 30.0         # ...or this long after the model is ready, sim/start or sim/reset, s
