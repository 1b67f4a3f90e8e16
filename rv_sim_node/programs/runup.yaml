name: runup
description: Slow run-up for resonance search - 20 % rated load, input swept 100 -> 2000 rpm over 20 s.
source: Common reducer bench practice.
steps:
  - ramp_speed: {to_rpm: 100, over_s: 0.2}
  - ramp_load: {to_percent_rated: 20, over_s: 0.2}
  - speed_sweep: {from_rpm: 100, to_rpm: 2000, over_s: 20}
