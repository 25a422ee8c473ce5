# Vadali, Schaub & Alfriend 1999, "Orbit Maintenance Using Power-Limited, Electric Propulsion":
# the chief of Example 1; the deputy at the desired mean differences (di = 0.00057 rad,
# draan = dargp = 0.01 rad, dM = -0.01 rad; da, de rate matched, Eqs 19-21, computed by
# vadali_design.method1_mean_elements) disturbed by 100 m and 0.1 m/s along each ECI
# axis (its ECI state below is low_thrust.example_problem().deputy0). Isp 1200-2500 s,
# P = 1 kW, eps = 0.5 and 77 kg are the paper's Techsat-21 class values (eps chosen: it gives
# the paper's 0.085 N at Isp 1200 s). J2 only, as the paper.
name: vadali_low_thrust_example
description: Vadali 1999 low-thrust variable-Isp example (costate shooting, flown open loop)
chief:
  r_eci_m: [5883739.7, 2274250.9, 2524067.2]
  v_eci_mps: [-3927.3, 4546.9, 5053.3]
deputies:
  - name: deputy1
    initial:
      type: eci
      r_eci_m: [5845963.1615, 2319771.8123, 2512430.0747]
      v_eci_mps: [-3980.6655874, 4519.9030335, 5073.1096271]
    target:
      type: elements_delta
      da_m: -11.0984338
      de: 0.00304016517
      di_deg: 0.03265859432245692
      draan_deg: 0.5729577951308232
      dargp_deg: 0.5729577951308232
      dM_deg: -0.5729577951308232
    thruster: {accel_max_mps2: 0.0012, mass_kg: 77}
maneuver:
  method: low_thrust
  duration_s: 3600
  control_period_s: 5
  pos_tol_m: 50
  vel_tol_mps: 0.05
  isp_min_s: 1200
  isp_max_s: 2500
  power_w: 1000
  efficiency: 0.5
gravity: {zonals: [2]}
