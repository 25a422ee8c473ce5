"""The demo's summary table (no ROS): our flight beside the paper's figure for the same case."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class PaperFigure:
    """A published result for a scenario: source, method as the paper names it, dv and Ex."""

    source: str
    method: str
    dv_mps: float
    Ex_m: float | None  # None: the paper gives no final error for the case


def _dv_sum(*impulses: tuple[float, float, float]) -> float:
    return float(sum(np.linalg.norm(dv) for dv in impulses))


# Sengupta 2003 optimal two-impulse totals |dv1| + |dv2| (m/s) for PCO reconfigurations
# alpha0 0 -> alpha0_f, keyed by (chief, alpha0_f deg): Table 5.1 (a = 7100 km, e = 0.005,
# 1 km -> 2 km) and Table 5.2 (a = 42095.7 km, e = 0.8182, 10 km -> 20 km). The thesis gives
# no two-impulse-free TCR figure in numbers (Figs 5.9, 5.14 are plots): this is its reference.
SENGUPTA_TWO_IMPULSE_MPS = {
    ("lowe", 0): _dv_sum((0.265, -0.001, 0.543), (-0.263, 0.001, -0.512)),
    ("lowe", 90): _dv_sum((-0.595, 0.006, -1.186), (0.582, 0.001, 1.177)),
    ("highe", 0): _dv_sum((0.102, 0.240, 0.260), (0.021, 0.140, 0.171)),
    ("highe", 90): _dv_sum((0.206, 0.321, 1.017), (0.104, 0.041, 0.705)),
}


def _sengupta_figures() -> dict[str, PaperFigure]:
    out = {}
    for (orbit, a0), dv in SENGUPTA_TWO_IMPULSE_MPS.items():
        rho = "pco1000_pco2000" if orbit == "lowe" else "pco10000_pco20000"
        table = "5.1" if orbit == "lowe" else "5.2"
        for grav in ("j2j6", "kepler"):
            out[f"sengupta_{orbit}_{rho}_a{a0}_{grav}"] = PaperFigure(
                f"Sengupta 2003, Table {table}", "optimal two-impulse", dv, None
            )
    return out


# Keyed by built-in scenario name. Eyer & Damaren 2009 Table 4: STM-optimised two-impulse
# manoeuvre, J2-J6 finite-burn simulation, one orbit.
PAPER_FIGURES = {
    "canx45_ato1000_ato500": PaperFigure(
        "Eyer & Damaren 2009, Table 4", "STM optimised (SQP)", 0.0880, 2.713
    ),
    "canx45_ato500_pco50": PaperFigure(
        "Eyer & Damaren 2009, Table 4", "STM optimised (SQP)", 0.1204, 3.297
    ),
    "canx45_pco50_pco100": PaperFigure(
        "Eyer & Damaren 2009, Table 4", "STM optimised (SQP)", 0.0849, 3.491
    ),
    **_sengupta_figures(),
    "sengupta_lowe_pco1000_pco2000_a0_gauss_impulsive": PaperFigure(
        "Sengupta 2003, Table 5.1",
        "optimal two-impulse",
        SENGUPTA_TWO_IMPULSE_MPS[("lowe", 0)],
        None,
    ),
}


@dataclass(frozen=True)
class FlightResult:
    """One deputy's flight as the bag shows it."""

    deputy: str
    method: str
    dv_used_mps: float
    pos_err_m: NDArray  # LVLH, final minus target
    vel_err_mps: NDArray
    pos_tol_m: float
    vel_tol_mps: float

    @property
    def Ex_m(self) -> float:
        """Position error norm at the end (Eyer & Damaren 2009 Eq. 7)."""
        return float(np.linalg.norm(self.pos_err_m))

    @property
    def pos_margin_m(self) -> float:
        """Smallest per-component distance to the position tolerance (< 0: violated)."""
        return float(self.pos_tol_m - np.max(np.abs(self.pos_err_m)))

    @property
    def vel_margin_mps(self) -> float:
        return float(self.vel_tol_mps - np.max(np.abs(self.vel_err_mps)))


def summary_table(result: FlightResult, paper: PaperFigure | None) -> str:
    """Rows: method, dv used, Ex, constraint margins; a paper column when there is a figure."""
    ref = paper.source if paper else "no published figure for this scenario"
    rows = [
        ("", "ours", ref),
        ("method", result.method, paper.method if paper else ""),
        ("dv used", f"{result.dv_used_mps:.5f} m/s", f"{paper.dv_mps:.4f} m/s" if paper else ""),
        (
            "Ex (final pos err)",
            f"{result.Ex_m:.4f} m",
            f"{paper.Ex_m:.3f} m" if paper and paper.Ex_m is not None else "",
        ),
        (
            "position margin",
            f"{result.pos_margin_m:+.4f} m",
            f"tolerance {result.pos_tol_m} m per LVLH component",
        ),
        (
            "velocity margin",
            f"{result.vel_margin_mps:+.2e} m/s",
            f"tolerance {result.vel_tol_mps} m/s per LVLH component",
        ),
    ]
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    lines = [f"  {a:<{w0}}  {b:<{w1}}  {c}".rstrip() for a, b, c in rows]
    lines.insert(1, "  " + "-" * (w0 + w1 + 4 + max(len(r[2]) for r in rows)))
    return "\n".join(lines)
