# RV320E of seed 001 (8-DOF torsional model, time-varying mesh stiffness, vibration RMS).
name: rv320e
source: >-
  Seed 001, "Torsional dynamics of an RV320E rotary vector reducer": Table 1 (b = 12 mm, E = 2.06e5 MPa, mu = 0.3,
  r_hp = 5 mm), three planetary gears / crankshafts, two cycloidal gears; damping ratios 0.03 and 0.06.
description: RV-320E class reducer, ratio 81, 3 crankshafts, 2 cycloid discs (rated 3136 Nm at 15 rpm, catalogue class).
notes: >-
  Seed 001 gives no tooth numbers, eccentricity, pin circle, masses or stiffness values; everything but its Table 1
  is assumed (listed below), so its Table 2 frequencies are compared, not fitted (see rv-rig validate).
assumed:
  - "rated torque 3136 Nm at 15 rpm (RV-320E catalogue class); ratio 81 from z 18/36 and 39/40"
  - "eccentricity 2.0 mm, pin circle radius 120 mm (K1 = 0.667), pin radius 5 mm (Table 1's r_hp)"
  - "first stage module 2.5 mm, face width 20 mm, mesh stiffness single 3e8 N/m, double 5e8 N/m"
  - "masses and inertias scaled from the geometry: sun + shaft, planets, cranks, discs, carrier, housing 25 kg"
  - "crank bearings 6e8 N/m, support bearings 8e8 N/m, main bearings 3e9 N/m; crank shaft 35 mm x 40 mm"
rated:
  torque_nm: 3136
  output_speed_rpm: 15
  ratio: 81
first_stage:
  z_sun: 18
  z_planet: 36
  n_planets: 3
  module_mm: 2.5
  pressure_angle_deg: 20
  face_width_mm: 20
  single_tooth_stiffness_n_m: 3.0e+8
  double_tooth_stiffness_n_m: 5.0e+8
  mesh_damping_ratio: 0.03
  sun_mass_kg: 0.6
  sun_inertia_kg_m2: 5.0e-5
  planet_mass_kg: 0.9
  planet_inertia_kg_m2: 9.0e-4
second_stage:
  type: cycloid
  z_cycloid: 39
  z_pin: 40
  eccentricity_mm: 2.0
  pin_radius_mm: 5
  pin_circle_radius_mm: 120
  n_discs: 2
  face_width_mm: 12
  youngs_modulus_mpa: 2.06e+5
  poisson_ratio: 0.3
  contact_damping_ratio: 0.03
  disc_mass_kg: 4.0
  disc_inertia_kg_m2: 3.0e-2
cranks:
  crank_circle_radius_mm: 70
  shaft_diameter_mm: 35
  shaft_length_mm: 40
  crank_bearing_stiffness_n_m: 6.0e+8
  crank_bearing_damping_ratio: 0.03
  support_bearing_stiffness_n_m: 8.0e+8
  crank_mass_kg: 0.6
  crank_inertia_kg_m2: 6.0e-5
carrier:
  mass_kg: 10.0
  inertia_kg_m2: 0.1
  main_bearing_stiffness_n_m: 3.0e+9
  sun_bearing_stiffness_n_m: 3.0e+8
housing:
  mass_kg: 25.0
  inertia_kg_m2: 0.5
rig:
  drive_inertia_kg_m2: 1.5e-3
  load_inertia_kg_m2: 5.0
  input_coupling_stiffness_nm_rad: 1.0e+5
  output_coupling_stiffness_nm_rad: 1.0e+7
