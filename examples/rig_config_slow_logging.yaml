# A rig that logs slowly, for long runs whose figures are slow (temperature rise, endurance): encoders and torque
# flanges at 1 kHz, the accelerometer at 2 kHz, the case thermometer at 1 Hz. Each channel's low-pass (the flanges'
# bandwidth, the accelerometer's anti-alias filter) below 0.45 x its rate. Over the 30 min of the temperature_rise
# program: 0.14 GB of samples, against 0.9 GB at the default rates.
#   rv-rig simulate rv40e_class --program temperature_rise --rig-config examples/rig_config_slow_logging.yaml --out rise.npz
#   rv-rig analyze rise.npz --preset rv40e_class
sensors:
  input_encoder: {rate_hz: 1000.0}
  output_encoder: {rate_hz: 1000.0}
  input_torque: {range_nm: 20.4, noise_rms_nm: 0.004, bandwidth_hz: 200.0, rate_hz: 1000.0}
  output_torque: {range_nm: 1236.0, noise_rms_nm: 0.25, bandwidth_hz: 200.0, rate_hz: 1000.0}
  accelerometer: {rate_hz: 2000.0, bandwidth_hz: 800.0}
  case_thermometer: {rate_hz: 1.0}
