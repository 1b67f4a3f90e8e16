name: lost_motion
description: >-
  Static lost-motion test in the style of GB/T 40731 at four output positions 90 deg apart - at each, the input is
  clamped and the output loaded through +-5 % rated (the +-3 % band is read from the loop), then released and the
  output turned on by 90 deg at 5 rpm.
source: GB/T 40731 style static test (positions and band chosen here).
steps:
  - lock_input: {}
  - torque_cycle: {amplitude_percent_rated: 5, cycles: 1, rate_percent_per_s: 5}
  - release_input: {}
  - rotate_output: {degrees: 90, output_rpm: 5}
  - lock_input: {}
  - torque_cycle: {amplitude_percent_rated: 5, cycles: 1, rate_percent_per_s: 5}
  - release_input: {}
  - rotate_output: {degrees: 90, output_rpm: 5}
  - lock_input: {}
  - torque_cycle: {amplitude_percent_rated: 5, cycles: 1, rate_percent_per_s: 5}
  - release_input: {}
  - rotate_output: {degrees: 90, output_rpm: 5}
  - lock_input: {}
  - torque_cycle: {amplitude_percent_rated: 5, cycles: 1, rate_percent_per_s: 5}
