# Rig configuration (every field optional; what is left out takes the default shown, and the torque flanges and
# machine torque limits scale with the reducer's rating). Used by:
#   rv-rig simulate rv40e_class --program hysteresis --rig-config examples/rig_config.yaml --out run.npz
#   rv-rig run rv40e_class --program hysteresis --rig-config examples/rig_config.yaml
#   rv_sim_node --ros-args -p rig_config:=examples/rig_config.yaml   (its rate and seed parameters, where set,
#                                                                    override these)
# The two encoders share one rate, and so do the two torque flanges (each pair samples on one clock, in one block
# stream); a channel's bandwidth (the accelerometer's anti-alias filter, a torque flange's) must lie below 0.45 x its
# rate.
drive:
  speed_bandwidth_hz: 40.0        # speed PI loop
  position_bandwidth_hz: 8.0      # position P loop around it
  # torque_limit_nm: 15.3         # default 3x the rated input torque
load:
  # torque_limit_nm: 1236.0       # default 3x the rated output torque
  brake_smoothing_rad_s: 0.01
sensors:
  input_encoder: {bits: 20, rate_hz: 10000.0}
  output_encoder:
    bits: 23
    rate_hz: 10000.0
    error_harmonics: [[1, 4.8e-6, 0.0]]   # [order, amplitude_rad, phase_rad]: 1 arcsec eccentricity
  output_torque:
    range_nm: 1236.0
    noise_rms_nm: 0.25
    bandwidth_hz: 1000.0
    offset_nm: 0.0
    rate_hz: 10000.0
  accelerometer:
    rate_hz: 25600.0
    range_g: 50.0
    sensitivity_mv_per_g: 100.0        # nominal, from the calibration sheet
    sensitivity_error_percent: 2.0     # true minus nominal
    daq_range_v: 10.0
    daq_bits: 24
    noise_density_g_per_sqrt_hz: 2.0e-5
    bandwidth_hz: 10000.0
    mounted_resonance_hz: 30000.0
    resonance_q: 15.0
  case_thermometer:                    # a Pt100 on the housing: the `temperature` stream
    rate_hz: 10.0
    noise_rms_kelvin: 0.01
    resolution_kelvin: 0.01
ambient_temperature_c: 20.0            # the room: the case's start where the reducer gives none, and the heat
                                       # balance's sink (a reducer whose housing gives thermal_capacity_j_per_k)
seed: 0
