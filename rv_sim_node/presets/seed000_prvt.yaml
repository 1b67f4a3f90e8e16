# PRVT of seed 000: precision RV reducer with involute variable tooth thickness (beveloid) second stage.
name: seed000_prvt
source: >-
  Seed 000, Chang et al., "Torsional Stiffness Analysis Based on Lagrangian Method for Precision Rotary Vector Reducer
  with Involute Variable Tooth Thickness", Appl. Sci. 2022, 12(14), 7003, Table 1 and section 4 (k_dh = 4.5e6 N/m).
description: PRVT, z 18/36 first stage, z4 78 / z5 80 beveloid second stage, ratio 81, 3 crankshafts, 2 beveloid gears.
notes: >-
  Table 1's inertia column is consistent with its masses only if read in g m^2 (1e-3 kg m^2): the sun (15 g, pitch
  radius 11.25 mm) then has 1.24e-6 kg m^2 against 0.95e-6 for a solid disc. Its second-stage columns are read as
  beveloid gear (2.715 kg, 5.052e-3 kg m^2), internal gear (0.537 kg) and carrier (2.043 kg, 10.19e-3 kg m^2).
  The base diameters 21.14 / 42.3 / 109.9 / 112.8 mm check with m z cos(20 deg), so the 47.6 deg engagement angle is
  the working angle of the small-tooth-difference pair; its centre distance (= crank eccentricity) follows from it.
assumed:
  - "rated torque 300 Nm, rated output speed 15 rpm (not given)"
  - "first stage face width 10 mm, mesh stiffness single 0.9e8 N/m, double 1.6e8 N/m (paper: from its ref. [23])"
  - "beveloid mesh: contact ratio 1.3, single 2.0e8 N/m, double 3.5e8 N/m, face width 12 mm (paper: FE, ref. [24])"
  - "bearing stiffnesses (paper: from ref. [23]): crank bearings 2.5e8, support 3e8, main 1e9 N/m"
  - "crank circle radius 40 mm; crank GJ/L from a 20 mm x 30 mm shaft; housing 5 kg, 0.04 kg m^2"
  - "damping ratios 0.03 (paper gives none)"
rated:
  torque_nm: 300
  output_speed_rpm: 15
  ratio: 81
first_stage:
  z_sun: 18
  z_planet: 36
  n_planets: 3
  module_mm: 1.25
  pressure_angle_deg: 20
  face_width_mm: 10
  single_tooth_stiffness_n_m: 0.9e+8
  double_tooth_stiffness_n_m: 1.6e+8
  sun_mass_kg: 0.015
  sun_inertia_kg_m2: 1.24e-6
  planet_mass_kg: 0.06
  planet_inertia_kg_m2: 1.01e-5
second_stage:
  type: small_tooth_difference_involute
  z4: 78
  z5: 80
  module_mm: 1.5
  pressure_angle_deg: 47.6
  cone_angle_deg: 2.5
  face_width_mm: 12
  contact_ratio: 1.3
  single_tooth_stiffness_n_m: 2.0e+8
  double_tooth_stiffness_n_m: 3.5e+8
  disc_spring_stiffness_n_m: 4.5e+6
  disc_mass_kg: 2.715
  disc_inertia_kg_m2: 5.052e-3
cranks:
  crank_circle_radius_mm: 40
  shaft_diameter_mm: 20
  shaft_length_mm: 30
  crank_bearing_stiffness_n_m: 2.5e+8
  support_bearing_stiffness_n_m: 3.0e+8
  crank_mass_kg: 0.11
  crank_inertia_kg_m2: 8.4e-6
carrier:
  mass_kg: 2.043
  inertia_kg_m2: 10.19e-3
  main_bearing_stiffness_n_m: 1.0e+9
housing:
  mass_kg: 5.0
  inertia_kg_m2: 0.04
