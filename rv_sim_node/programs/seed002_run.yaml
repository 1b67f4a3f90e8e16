name: seed002_run
description: Seed 002's simulation conditions - input ramped to 1215 rpm in 0.1 s (STEP), load 0 -> 412 Nm between 0.1 and 0.2 s, 0.8 s in all.
source: Seed 002, simulation conditions (Adams STEP functions, 0.8 s, steady state 0.2-0.8 s).
steps:
  - ramp_speed: {to_rpm: 1215, over_s: 0.1, profile: smooth}
  - ramp_load: {to_nm: 412, over_s: 0.1, profile: smooth}
  - hold: {duration_s: 0.6}
