"""A short scenario shared by the impulsive-executive tests and the guidance node tests."""

DEPUTY = "deputy1"
SCENARIO = {
    "name": "short_ato1000_ato900",
    "chief": {"perigee_alt_m": 550000, "e": 0.025, "i_deg": 97.6, "raan_deg": 99.56},
    "deputies": [
        {
            "name": DEPUTY,
            "initial": {"type": "ato", "separation_m": 1000},
            "target": {"type": "ato", "separation_m": 900},
            "thruster": {"accel_max_mps2": 0.0008475},
        }
    ],
    "maneuver": {
        "method": "stm_corrected",
        "duration_s": 1500.0,
        "t1_s": 10.0,
        "t2_s": 1100.0,
        "pos_tol_m": 2.5,
        "vel_tol_mps": 0.1,
    },
    "gravity": {"zonals": [2, 3, 4, 5, 6]},
}
