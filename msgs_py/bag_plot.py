"""PNG plots of a recorded flight (``formation bag plot``): matplotlib on the headless Agg backend.

From the bag alone (no rclpy, no scenario needed):

- ``trajectory_xy.png``: each deputy's LVLH relative trajectory in the x-y (radial vs
  along-track) plane, chief at the origin, start and end marked, the way Eyer & Damaren 2009
  Figs 10-12 draw the CanX-4&5 reconfigurations;
- ``trajectory_yz.png``: the y-z (along-track vs orbit normal) projection, which is the
  theta-h projection of Sengupta 2003 Fig. 5.8;
- ``control.png``: commanded thrust acceleration (burn schedule, ECI components and norm, and
  any ``accel_cmd`` stream) against sim time;
- ``delta_v.png``: cumulative delta-v against sim time (planned from the schedule, and as
  the sim's ledger reports it on /diagnostics when present).

``targets`` optionally overlays a target relative orbit per deputy (an (N, 6) LVLH array).
"""

from __future__ import annotations

import os
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from formation_guidance.propagator import Burn
from msgs_py.bag import read_messages
from msgs_py.convert import (
    burns_from_schedule,
    state_from_odometry,
    status_from_diagnostics,
    vector_from_accel_cmd,
)


@dataclass
class FlightRecord:
    """The plotted series of a bag, per deputy: times in sim s, LVLH m and m/s, ECI m/s^2."""

    relative: dict[str, list[tuple[float, NDArray]]] = field(default_factory=dict)
    schedule: dict[str, list[Burn]] = field(default_factory=dict)
    accel_cmd: dict[str, list[tuple[float, NDArray]]] = field(default_factory=dict)
    dv_ledger: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    lvlh_frame: str = ""


def read_flight(path: str | os.PathLike[str]) -> FlightRecord:
    """Relative states, burn schedules (the last one received wins, as in the sim), commands
    and the sim's dv ledger of every deputy in a bag, by topic suffix (msgs_py.topics)."""
    rec = FlightRecord()
    relative: dict[str, list] = defaultdict(list)
    accel: dict[str, list] = defaultdict(list)
    ledger: dict[str, list] = defaultdict(list)
    for msg in read_messages(path):
        topic, m = msg.topic, msg.message
        deputy = topic.split("/")[1] if topic.count("/") >= 2 else ""
        if topic.endswith("/relative_state"):
            state = state_from_odometry(m)
            relative[deputy].append((state.t_s, state.vector))
            rec.lvlh_frame = state.frame_id
        elif topic.endswith("/burn_schedule"):
            rec.schedule[deputy] = burns_from_schedule(m)[2]
        elif topic.endswith("/accel_cmd"):
            t_s, _frame, a = vector_from_accel_cmd(m)
            accel[deputy].append((t_s, a))
        elif topic == "/diagnostics":
            for status in status_from_diagnostics(m):
                values: dict[str, str] = status["values"]  # type: ignore[assignment]
                if "t_s" not in values:
                    continue
                for key, value in values.items():
                    if key.endswith(".dv_used_mps"):
                        ledger[key.removesuffix(".dv_used_mps")].append(
                            (float(values["t_s"]), float(value))
                        )
    rec.relative = {d: sorted(s, key=lambda e: e[0]) for d, s in relative.items()}
    rec.accel_cmd = dict(accel)
    rec.dv_ledger = {d: sorted(s) for d, s in ledger.items()}
    return rec


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # headless: no display, no GUI toolkit
    import matplotlib.pyplot as plt

    return plt


def plot_flight(
    path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    targets: dict[str, NDArray] | None = None,
) -> list[Path]:
    """Write the four PNGs of the module docstring into ``out_dir``; return their paths."""
    rec = read_flight(path)
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    frame = rec.lvlh_frame or "LVLH"
    for name, (i, j), (label_i, label_j), title in (
        (
            "trajectory_xy.png",
            (1, 0),
            ("y along-track (m)", "x radial (m)"),
            "Relative trajectory, x-y plane (cf. Eyer & Damaren 2009 Figs 10-12)",
        ),
        (
            "trajectory_yz.png",
            (1, 2),
            ("y along-track, theta (m)", "z orbit normal, h (m)"),
            "Relative trajectory, theta-h projection (cf. Sengupta 2003 Fig. 5.8)",
        ),
    ):
        fig, ax = plt.subplots(figsize=(7, 6))
        for deputy, series in rec.relative.items():
            xs = np.array([x for _, x in series])
            (line,) = ax.plot(xs[:, i], xs[:, j], label=f"{deputy}")
            ax.plot(xs[0, i], xs[0, j], "o", color=line.get_color(), mfc="none", ms=8)
            ax.plot(xs[-1, i], xs[-1, j], "s", color=line.get_color(), ms=6)
            if targets and deputy in targets:
                tgt = targets[deputy]
                ax.plot(tgt[:, i], tgt[:, j], "--", color=line.get_color(), lw=1, alpha=0.7)
                ax.plot(tgt[-1, i], tgt[-1, j], "o", color="k", mfc="none", ms=12)
            burn_marks = [_nearest(series, b.t_start_s) for b in rec.schedule.get(deputy, [])]
            for x in burn_marks:
                if x is not None:
                    ax.plot(x[i], x[j], "^", color="tab:red", ms=8)
        ax.plot(0, 0, "kx", ms=14, mew=2, label="chief")
        ax.set_xlabel(label_i)
        ax.set_ylabel(label_j)
        ax.set_title(title, fontsize=10)
        ax.text(
            0.01,
            0.01,
            f"frame {frame}; o start, square end, ^ burn start"
            + (", dashed target, big o target end" if targets else ""),
            transform=ax.transAxes,
            fontsize=8,
        )
        ax.axis("equal")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
        written.append(_save(fig, out / name))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for deputy, burns in rec.schedule.items():
        t, a = _step_series(burns)
        for k, comp in enumerate("xyz"):
            ax.plot(t, a[:, k] * 1e3, lw=1, label=f"{deputy} a_{comp} (ECI)")
        ax.plot(t, np.linalg.norm(a, axis=1) * 1e3, "k", lw=1.5, label=f"{deputy} |a|")
    for deputy, cmds in rec.accel_cmd.items():
        if cmds:
            tc = np.array([t for t, _ in cmds])
            ac = np.array([a for _, a in cmds])
            ax.step(tc, np.linalg.norm(ac, axis=1) * 1e3, where="post", label=f"{deputy} cmd")
    written.append(
        _save_time_plot(
            fig, ax, "thrust acceleration (mm/s^2)", "Control history", out / "control.png"
        )
    )

    fig, ax = plt.subplots(figsize=(8, 4.5))
    t_end = max((s[-1][0] for s in rec.relative.values() if s), default=0.0)
    for deputy, burns in rec.schedule.items():
        t, dv = _cumulative_dv(burns, t_end)
        ax.plot(t, dv, label=f"{deputy} planned (schedule)")
    for deputy, series in rec.dv_ledger.items():
        if series and series[-1][1] > 0:
            ts, dvs = zip(*series, strict=True)
            ax.plot(ts, dvs, "--", label=f"{deputy} used (sim ledger)")
    written.append(
        _save_time_plot(fig, ax, "cumulative delta-v (m/s)", "Delta-v", out / "delta_v.png")
    )
    return written


def _nearest(series: list[tuple[float, NDArray]], t: float) -> NDArray | None:
    if not series:
        return None
    times = np.array([s for s, _ in series])
    return series[int(np.argmin(np.abs(times - t)))][1]


def _step_series(burns: list[Burn]) -> tuple[NDArray, NDArray]:
    """Piecewise-constant acceleration as plottable (t, a) with vertical edges."""
    t: list[float] = []
    a: list[NDArray] = []
    for b in sorted(burns, key=lambda b: b.t_start_s):
        accel = np.array(b.accel_eci_mps2)
        t += [b.t_start_s, b.t_start_s, b.t_end_s, b.t_end_s]
        a += [np.zeros(3), accel, accel, np.zeros(3)]
    if not t:
        return np.zeros(1), np.zeros((1, 3))
    return np.array(t), np.array(a)


def _cumulative_dv(burns: list[Burn], t_end: float) -> tuple[NDArray, NDArray]:
    t, dv, total = [0.0], [0.0], 0.0
    for b in sorted(burns, key=lambda b: b.t_start_s):
        t.append(b.t_start_s)
        dv.append(total)
        total += b.dv_mps
        t.append(b.t_end_s)
        dv.append(total)
    t.append(max(t_end, t[-1]))
    dv.append(total)
    return np.array(t), np.array(dv)


def _save_time_plot(fig: object, ax: object, ylabel: str, title: str, path: Path) -> Path:
    ax.set_xlabel("sim time (s)")  # type: ignore[attr-defined]
    ax.set_ylabel(ylabel)  # type: ignore[attr-defined]
    ax.set_title(title, fontsize=10)  # type: ignore[attr-defined]
    ax.grid(True, alpha=0.3)  # type: ignore[attr-defined]
    ax.legend(fontsize=8)  # type: ignore[attr-defined]
    return _save(fig, path)


def _save(fig: object, path: Path) -> Path:
    fig.tight_layout()  # type: ignore[attr-defined]
    fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
    import matplotlib.pyplot as plt

    plt.close(fig)  # type: ignore[arg-type]
    return path
