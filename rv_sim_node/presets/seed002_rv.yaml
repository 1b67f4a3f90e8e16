# RV reducer of seed 002 (rigid-flexible coupling model, RV reducer with z 16/32/39/40).
name: seed002_rv
source: >-
  Seed 002, "Dynamic simulation of an RV reducer using a rigid-flexible coupling approach": Table 1 (geometry, rating),
  Table 2 (materials), Table 3 (two crankshafts), simulation conditions (1215 rpm, 412 Nm).
description: RV reducer, ratio 81, 412 Nm rated at 15 rpm output (the rating class of an RV-40E), 2 crankshafts.
notes: >-
  The paper's "i = 3 x 40 = 120" is wrong (see rv_sim_node/kinematics.py); the teeth give 81, its stated ratio.
  Seed 002 gives no stiffness, mass or inertia values: those below are assumptions, listed in `assumed`.
assumed:
  - "first stage face width 8 mm; addendum coefficient 1 (contact ratio then computed from the geometry)"
  - "mesh stiffness: single tooth pair 1.1e8 N/m, double 1.9e8 N/m (ISO 6336 order of magnitude for m = 1.5 mm, b = 8 mm)"
  - "disc face width 10 mm; E = 219 GPa, nu = 0.3 (GCr15, Table 2); per-pin stiffness from seed 001's Hertz formula"
  - "masses and inertias from the geometry and the Table 2 densities: sun + input shaft, planets, crank, discs"
  - "crank shaft 20 mm diameter, 30 mm between planet and eccentric, G = 84.2 GPa (E 219 GPa, nu 0.3) -> GJ/L"
  - "crank (needle) bearing 2e8 N/m per crank and disc, support bearings 3e8 N/m, carrier main bearings 1e9 N/m"
  - "crank circle radius 38 mm; housing 6 kg; damping ratios 0.03"
rated:
  torque_nm: 412
  output_speed_rpm: 15
  ratio: 81
first_stage:
  z_sun: 16
  z_planet: 32
  n_planets: 2
  module_mm: 1.5
  pressure_angle_deg: 20
  face_width_mm: 8
  single_tooth_stiffness_n_m: 1.1e8
  double_tooth_stiffness_n_m: 1.9e8
  mesh_stiffness_harmonics: 5
  mesh_damping_ratio: 0.03
  sun_mass_kg: 0.12
  sun_inertia_kg_m2: 4.2e-6
  planet_mass_kg: 0.114
  planet_inertia_kg_m2: 3.3e-5
second_stage:
  type: cycloid
  z_cycloid: 39
  z_pin: 40
  eccentricity_mm: 1.3
  pin_radius_mm: 3
  pin_circle_radius_mm: 64
  n_discs: 2
  face_width_mm: 10
  youngs_modulus_gpa: 219
  poisson_ratio: 0.3
  contact_damping_ratio: 0.03
  disc_mass_kg: 0.65
  disc_inertia_kg_m2: 1.2e-3
cranks:
  crank_circle_radius_mm: 38
  shear_modulus_gpa: 84.2
  shaft_diameter_mm: 20
  shaft_length_mm: 30
  crank_bearing_stiffness_n_m: 2.0e8
  support_bearing_stiffness_n_m: 3.0e8
  crank_mass_kg: 0.15
  crank_inertia_kg_m2: 7.4e-6
carrier:
  mass_kg: 2.0
  inertia_kg_m2: 4.0e-3
  main_bearing_stiffness_n_m: 1.0e9
housing:
  mass_kg: 6.0
  inertia_kg_m2: 0.03
