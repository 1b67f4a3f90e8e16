name: temperature_rise
description: >-
  Temperature-rise test: the input run up to 1215 rpm and the load to rated torque (1 s each), then held for 30 min
  while the case warms (a reducer whose housing gives its thermal capacity and resistance: the rig's heat balance).
  The thermal figures (rv-rig analyze FILE) fit the warming curve for the steady temperature and the time constant.
  The sensors' default rates make 0.9 GB of samples over 30 min: run it with a rig config that logs slowly
  (examples/rig_config_slow_logging.yaml, 0.14 GB).
source: >-
  A test bench's temperature-rise run: rated speed and load held until the case temperature settles (or long enough
  to extrapolate it), the condition at which catalogues state efficiency and no-load running torque.
steps:
  - ramp_speed: {to_rpm: 1215, over_s: 1.0, profile: smooth}
  - ramp_load: {to_percent_rated: 100, over_s: 1.0, profile: smooth}
  - hold: {duration_s: 1800}
