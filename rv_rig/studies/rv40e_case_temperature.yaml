# The lubricant's moment against the case temperature: the same assumed crank-bearing moment as
# rv40e_lubricant_losses (f0 6, dm 34 mm), with the viscosity following the temperature instead of a fixed 100 mm2/s.
# An oil's viscosity falls about tenfold from 0 C to 60 C, so the no-load running torque (M0 ~ nu^(2/3)) rises as a
# reducer is run cold, and the efficiency at light load falls with it: the shape of a catalogue's low-temperature
# curves. The temperature is held through each case (a rig that conditions its case); there is no heat balance.
name: rv40e_case_temperature
description: >-
  rv40e_class at 1215 rpm input, at no load, 10 % and 100 % of rated, with Palmgren's lubricant moment in its 4 crank
  bearings (f0 6, dm 34 mm) and an ISO VG 100 base oil (100 mm2/s at 40 C, 11.1 at 100 C) at case temperatures of
  -10 to 60 C: the drive's mean torque (at no load, the no-load running torque) and the efficiency.
source: >-
  A. Palmgren, Ball and Roller Bearing Engineering, 3rd ed. (1959): M0 = 1e-7 f0 (nu n)^(2/3) dm^3 N.mm; the viscosity
  at temperature by Walther's equation (ASTM D341) through the oil's 40 C and 100 C viscosities. f0, dm and the oil are
  assumptions: f0 in the range given for needle roller bearings, dm of a needle set on rv40e_class's 26 mm crank
  journal, the oil an ISO VG 100 mineral oil of viscosity index about 95 (a grease's base oil).
preset: rv40e_class
operating_point:
  input_rpm: 1215
  load_percent_rated: 100
  duration_s: 0.4        # four crank revolutions relative to the carrier
  settle_s: 0.1          # the start's transient
figures: [input_torque_mean_nm, efficiency]
grid:
  mode: full_factorial
  parameters:
    friction.case_temperature_c: [-10, 0, 10, 20, 30, 40, 60]
    friction.crank_bearings.viscous_factor_f0: [6]           # held (one value)
    friction.crank_bearings.pitch_diameter_mm: [34]          # held: needed by f0
    friction.lubricant_viscosity_40c_mm2_s: [100]            # held: the oil's grade
    friction.lubricant_viscosity_100c_mm2_s: [11.1]          # held
    operating_point.load_percent_rated: [0, 10, 100]
