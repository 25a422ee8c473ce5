"""Physical constants (DESIGN.md conventions): SI units; overridable per scenario."""

MU_EARTH = 3.986004418e14  # m^3/s^2
R_EARTH = 6378137.0  # m
# Zonal harmonic coefficients J2..J6 (unnormalised), keyed by degree.
J_ZONAL: dict[int, float] = {
    2: 1.08262668e-3,
    3: -2.53265649e-6,
    4: -1.61962159e-6,
    5: -2.27296083e-7,
    6: 5.40681239e-7,
}
