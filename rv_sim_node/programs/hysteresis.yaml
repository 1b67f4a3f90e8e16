name: hysteresis
description: >-
  Static torsional rigidity / lost motion test as reducer makers define it - input clamped, torque applied at the
  output through full +-rated cycles (0 -> +100 % -> 0 -> -100 % -> 0), 2 cycles. Quasi-static at 100 % rated per
  second: a cycle takes 4 s, far slower than the lowest mode (~150 Hz), so the loop does not depend on the rate.
source: Nabtesco / Harmonic Drive catalogue definitions of torsional rigidity and lost motion.
steps:
  - lock_input: {}
  - torque_cycle: {amplitude_percent_rated: 100, cycles: 2, rate_percent_per_s: 100}
