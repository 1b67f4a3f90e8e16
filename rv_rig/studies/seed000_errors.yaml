# Seed 000 section 4: the five machining-error sweeps of the PRVT's dynamic torsional stiffness.
name: seed000_errors
description: >-
  Seed 000 section 4 - E_rep and E_rec at 0, 0.01, 0.02, 0.03, 0.04 mm; E_theta_ec, E_theta_eg and E_theta_ep at 0 to
  0.004 deg - one at a time from the nominal PRVT, dynamic torsional stiffness (mean and peak-to-peak) per case.
source: Seed 000, Chang et al., Appl. Sci. 2022, 12(14), 7003, section 4 (Figures 3-7).
preset: seed000_prvt
operating_point:
  input_rpm: 1215        # the paper does not state its operating point
  load_percent_rated: 100
  duration_s: 0.25       # a 0.15 s window: 1.5 crank revolutions (10 Hz at 1215 rpm)
  settle_s: 0.1          # start transient (mode 1, 176 Hz) and the low-pass's own settling
figures: [dynamic_stiffness_mean_nm_per_arcmin, dynamic_stiffness_pp_nm_per_arcmin,
          dynamic_stiffness_lowpass_mean_nm_per_arcmin, dynamic_stiffness_lowpass_pp_nm_per_arcmin, te_pp_arcsec]
# The paper's K curves are smooth, "approximately sinusoidal" and vary by under 1 %: the stiffness over the crank and
# output revolutions, where the machining errors act (once per crank revolution), not the mesh vibration. The low-pass
# figures keep K below 50 Hz: 5 harmonics of the crank rotation, under mode 1 (176 Hz) and the first-stage mesh
# (360 Hz). The cut-off follows from the kinematics and the modes, not from the paper's numbers.
stiffness_lowpass_hz: 50
# The step. The full-band ripple is the 1559 Hz line (2x the beveloid mesh), 4 % below mode 2 (1621 Hz), where the
# first-stage meshes swing across zero load: the response depends on how exactly the step keeps mode 2's frequency.
# At the fidelity's default (2 kHz resolved with 10 steps per period, h = 50 us) Newmark's mode 2 is 1587 Hz (2.1 %
# low), which halves the detuning, and the figures are far from converged (round 13: low-pass p-p nominal 0.065 / 0.020,
# E_rec 0.02 mm 3.29 against 2.43). 16 kHz: h = 6.25 us, mode 2 within 0.04 %; halving h again moves the means by
# under 0.3 % and the low-pass p-p by under 6 % (README).
integrator:
  resolve_hz: 16000
grid:
  mode: one_at_a_time
  parameters:
    errors.e_rep_mm: [0.0, 0.01, 0.02, 0.03, 0.04]
    errors.e_rec_mm: [0.0, 0.01, 0.02, 0.03, 0.04]
    errors.e_theta_ec_deg: [0.0, 0.001, 0.002, 0.003, 0.004]
    errors.e_theta_eg_deg: [0.0, 0.001, 0.002, 0.003, 0.004]
    errors.e_theta_ep_deg: [0.0, 0.001, 0.002, 0.003, 0.004]
paper_slopes_figure: dynamic_stiffness_lowpass_pp_nm_per_arcmin
paper_slopes:  # of the p-p of K, as the paper prints them (N/arcmin); see rv-rig validate for what they mean
  errors.e_rep_mm: 1000
  errors.e_rec_mm: 3500
  errors.e_theta_ec_deg: 0
  errors.e_theta_eg_deg: 0
  errors.e_theta_ep_deg: -3500
