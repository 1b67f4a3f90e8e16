# A real rig's DAQ export: one CSV per speed/load/temperature/direction condition, logged at 5 kHz, output angle in
# degrees, input speed in rpm, load torque in Nm, oil temperature, TE already computed as theta_out - theta_in / i.
#   t_ms;phi_out_deg;n_in_rpm;T_out_Nm;T_oil_C;TE_arcsec
#   0,0;0,000000;1215,0;411,8;41,2;-4,1
delimiter: ";"
decimal: ","
header_rows: 1
time: {column: t_ms, unit: ms}
ratio: 81
rated_torque_nm: 412
channels:
  output_angle: {column: phi_out_deg, unit: deg}
  input_speed: {column: n_in_rpm, unit: rpm}
  output_torque: {column: T_out_Nm, unit: Nm}
  te: {column: TE_arcsec, unit: arcsec}
  case_temperature: {column: T_oil_C, unit: C}    # the oil thermometer: the efficiency's case temperature
