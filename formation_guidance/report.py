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
    Ex_m: float


# Keyed by built-in scenario name. Eyer & Damaren 2009 Table 4: STM-optimised two-impulse
# manoeuvre, J2-J6 finite-burn simulation, one orbit.
PAPER_FIGURES = {
    "canx45_ato1000_ato500": PaperFigure(
        "Eyer & Damaren 2009, Table 4", "STM optimised (SQP)", 0.0880, 2.713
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
        ("Ex (final pos err)", f"{result.Ex_m:.4f} m", f"{paper.Ex_m:.3f} m" if paper else ""),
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
