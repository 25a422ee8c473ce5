# Two spacecraft (CanX-4&5 chief, 1 km along-track deputy) coasting 20 orbits under J2-J6:
# the run of benchmarks/bench_coast.py (issue 14 item 5).
name: coast20
chief: {perigee_alt_m: 550000, e: 0.025, i_deg: 97.6, raan_deg: 99.56, argp_deg: 0, M_deg: 0}
deputies:
  - name: deputy1
    initial: {type: ato, separation_m: 1000}
    thruster: {accel_max_mps2: 0.0008475}
maneuver: {method: none, periods: 20}
gravity: {zonals: [2, 3, 4, 5, 6]}
