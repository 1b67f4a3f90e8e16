name: seed001_speeds
description: Seed 001's speeds 500, 800, 1000 rpm at rated load, each held 0.5 s; run with damping ratio 0.03 and 0.06.
source: Seed 001, dynamic response at 500, 800 and 1000 rpm with damping coefficient 0.03, then 0.06 (Table 4).
variants:
  - {damping_ratio: 0.03}
  - {damping_ratio: 0.06}
steps:
  - ramp_speed: {to_rpm: 500, over_s: 0.3}
  - ramp_load: {to_percent_rated: 100, over_s: 0.2}
  - hold: {duration_s: 0.5}
  - ramp_speed: {to_rpm: 800, over_s: 0.2}
  - hold: {duration_s: 0.5}
  - ramp_speed: {to_rpm: 1000, over_s: 0.2}
  - hold: {duration_s: 0.5}
