# Industrial 412 Nm RV reducer of the RV-40E / RV-42N catalogue class (rated 412 Nm, ratios 57-153).
name: rv40e_class
source: >-
  Geometry and rating of seed002_rv (seed 002 Tables 1-2: z 16/32/39/40, ratio 81, 412 Nm at 15 rpm); stiffness
  calibrated to the RV-40E catalogue class (torsional rigidity 100-130 Nm/arcmin, lost motion 0.3-0.6 arcmin at
  +-3 % rated torque) by studies/calibrate_rv40e_class.py.
description: RV-40E class reducer, ratio 81, 412 Nm; calibrated to 115 Nm/arcmin rigidity and 0.45 arcmin lost motion; assumed bearing friction (efficiency 0.964 at 1215 rpm, rated load).
notes: >-
  Calibration (reproducible: python studies/calibrate_rv40e_class.py): Brent's method on the two values no source
  gives, the crank-bearing stiffness (it dominates the compliance) and the pin clearance (the profile modification
  that makes the lost motion), until the static curve with the input locked gives 115 Nm/arcmin between 50 % and
  100 % rated torque (mean of both directions) and a twist difference of 0.45 arcmin between +3 % and -3 % rated.
assumed:
  - "everything seed002_rv assumes (see that preset), except the crank-bearing stiffness and pin clearance (calibrated)"
  - "bearing friction (none of the seeds models friction): M = mu F d / 2 with JTEKT/Koyo's reference coefficients
    (the middle of each type's range): crank bearings needle roller and cage assemblies on a 26 mm eccentric, mu
    0.0025 (0.0020-0.0030); crank support bearings tapered roller on the 20 mm shaft, mu 0.0021 (0.0017-0.0025);
    main bearings angular contact ball on a 150 mm carrier, mu 0.0016 (0.0012-0.0020); no load-independent drag"
  - "the case's heat balance (none of the seeds has one): 4200 J/K, about 9 kg of steel and cast iron at 460 J/(kg
    K) with its grease, the parts' masses of this preset (housing 6 kg, carrier 2 kg, gears and cranks) rounded up;
    0.6 K/W to the room, natural convection and radiation (h ~ 12 W/(m2 K)) from about 0.1 m2 of housing and some
    conduction into the rig's flange"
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
  pin_clearance_m: 1.76321e-6  # calibrated: studies/calibrate_rv40e_class.py
  disc_mass_kg: 0.65
  disc_inertia_kg_m2: 1.2e-3
cranks:
  crank_circle_radius_mm: 38
  shear_modulus_gpa: 84.2
  shaft_diameter_mm: 20
  shaft_length_mm: 30
  crank_bearing_stiffness_n_m: 1.00916e+8  # calibrated: studies/calibrate_rv40e_class.py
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
  # the rig's heat balance (assumed, see `assumed`): time constant 0.6 x 4200 = 2520 s, and at rated load and 1215
  # rpm input (24-25 W of bearing friction) a rise of about 15 K above the room at equilibrium
  thermal_capacity_j_per_k: 4200
  thermal_resistance_k_w: 0.6
friction:  # rolling-bearing friction, M = mu F d / 2 (params.Friction; the values are assumptions, see `assumed`)
  crank_bearings:
    coefficient: 0.0025
    bore_diameter_mm: 26
  support_bearings:
    coefficient: 0.0021
    bore_diameter_mm: 20
  main_bearings:
    coefficient: 0.0016
    bore_diameter_mm: 150
  # No friction at the cycloid pins (pin_coefficient) or on the flanks (mesh_coefficient): no stored source gives
  # their coefficients for this class. With pin_coefficient 0.05, an assumption, the efficiency at 1215 rpm and rated
  # load is 0.925 torsional, 0.908 bending-torsional (docs/measurements.md, round 28). No lubricant moment either
  # (viscous_factor_f0; Palmgren's M0): f0, the needle sets' pitch diameter and the grease's base-oil viscosity are
  # not in the stored sources; rv_rig/studies/rv40e_lubricant_losses.yaml shows the map with assumed ones.
