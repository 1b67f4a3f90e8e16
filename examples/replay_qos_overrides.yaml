# Per-topic QoS for `rv-rig replay BAG --qos-overrides examples/replay_qos_overrides.yaml`, in the layout of
# `ros2 bag play --qos-profile-overrides-path`: topics named as in the bag; a policy left out keeps the QoS the
# topic would otherwise get (its recorded offers, or the contract's). Policies: history (keep_last, keep_all),
# depth (1..100000), reliability (reliable, best_effort), durability (volatile, transient_local).
#
# Here: the figures latched for late subscribers (a dashboard started after the replay), and the housing IMU at
# depth 50 for a slow plotting tool.
/rv/figures:
  reliability: reliable
  durability: transient_local
  depth: 5
/rv/imu/housing:
  reliability: best_effort
  depth: 50
