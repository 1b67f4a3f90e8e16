name: temperature_settle
description: >-
  Temperature-rise test to a settled case: the input run up to 1215 rpm and the load to rated torque (1 s each), then
  held until the case thermometer's readings change by at most 2 K per hour over the last 10 min (the slope of a
  line fitted to them; at most 3 h): the
  hold_until_settled step, whose outcome rv-rig simulate reports (and the sim node logs). A reducer whose housing
  gives its thermal capacity and resistance (the rig's heat balance) warms toward its steady temperature; a held
  case settles after one window. rv40e_class as shipped (R C = 42 min) settles after about 1.7 h of sim time: run it
  with a rig config that logs slowly (examples/rig_config_slow_logging.yaml).
source: >-
  A test bench's temperature-rise run held until the case settles, the condition at which catalogues state
  efficiency and no-load running torque. The criterion (2 K/h over 10 min) is this program's choice, not a
  standard's: set rate_k_per_h and window_s to a bench's own.
steps:
  - ramp_speed: {to_rpm: 1215, over_s: 1.0, profile: smooth}
  - ramp_load: {to_percent_rated: 100, over_s: 1.0, profile: smooth}
  - hold_until_settled: {rate_k_per_h: 2.0, window_s: 600, max_s: 10800}
