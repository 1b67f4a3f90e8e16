name: te_accuracy
description: Angular transmission error test - 10 % rated load, one full output revolution each way at 5 rpm output.
source: Common reducer bench practice (angular transmission accuracy over one output revolution).
steps:
  - ramp_load: {to_percent_rated: 10, over_s: 0.2}
  - rotate_output: {degrees: 360, output_rpm: 5}
  - hold: {duration_s: 0.2}
  - rotate_output: {degrees: -360, output_rpm: 5}
