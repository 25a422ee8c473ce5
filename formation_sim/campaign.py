"""Monte Carlo campaigns of an impulsive manoeuvre (docs/campaign.md, the contract).

A campaign flies one deputy's planned manoeuvre ``samples`` times under dispersions: burn
start times, thrust magnitude and pointing, chief semi-major axis, formation size and, with
``replan``, navigation errors on the states guidance plans from. Every sample draws its
inputs from its own generator (``dispersions.sample_normals``: the i-th child of
``SeedSequence(seed).spawn``), and samples are flown in fixed chunks of ``chunk`` samples,
one vectorised ``propagate_ensemble`` call per chunk; with ``replan: true`` the chunk's
samples are planned together (``planning.plan_maneuvers``: the planners in lockstep, their
flights in shared ensembles). Neither depends on the executor or the number of workers, so
a seed gives the same rows everywhere (bit for bit on one machine).

Executors: ``local`` (the chunks in this process), ``processes`` (a local process pool; a
pool that loses a worker is replaced and the unfinished chunks run again), ``dask`` (a Dask
distributed client: a scheduler address, or a LocalCluster on 127.0.0.1 without dashboard;
Dask reschedules the tasks of a lost worker, ``retries`` covers errors). Results are keyed
by chunk, so a chunk run twice is stored once and a lost chunk is run again: no sample is
lost or duplicated.

Burns are executed as the simulator executes a schedule (``dispersions.dispersed_burns``):
the planned constant ECI acceleration, its start shifted, its magnitude scaled and its
direction rotated, for the commanded duration (the part outside the manoeuvre window is not
flown). The six errors are LVLH [x~, v~] at t_f against the plan's target (Eyer & Damaren
2009 Eq. 7).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from formation_guidance import dispersions as dsp
from formation_guidance import methods
from formation_guidance.dispersions import RobustTimes, dispersed_burns, sample_normals
from formation_guidance.elements import eci_from_elements, elements_from_eci
from formation_guidance.errors import FormationError, PlanningError, ScenarioError
from formation_guidance.frames import dcm_lvlh_eci, eci_from_lvlh, relative_state
from formation_guidance.gravity import gravity_accel
from formation_guidance.planning import Plan, plan_maneuver, plan_maneuvers
from formation_guidance.problem import tolerance_excess
from formation_guidance.propagator import Burn, propagate_ensemble
from formation_guidance.scenario import REQUIRED, Key, Scenario, Section, check_section
from formation_guidance.scenario import load_scenario as _load_scenario
from formation_guidance.two_impulse import fly_relative

EXECUTORS = ("local", "processes", "dask")
_NONNEG = {"lo": 0.0}

CAMPAIGN_SECTION = Section(
    "campaign",
    "the campaign (the file's one top-level key)",
    (
        Key("scenario", "string", "built-in scenario name, or path (relative to the file)",
            REQUIRED),
        Key("method", "method", "impulsive method to plan with", shown="the scenario's"),
        Key("deputy", "name", "the deputy flown", shown="the first deputy with a target"),
        Key("samples", "integer", "number of samples", REQUIRED, lo=1),
        Key("seed", "integer", "seed of the per-sample generators", 0, lo=0),
        Key("dispersions", "mapping", "1-sigma Gaussian dispersions (below)", shown="{}"),
        Key("replan", "replan", "plan every sample from its dispersed navigation states: "
            "true (the method's planner), correct (batched impulse correction at the nominal "
            "times) or false", False),
        Key("chunk", "integer", "samples per task (fixed: rows do not depend on it being "
            "split across workers)", 500, lo=1),
    ),
)  # fmt: skip
DISPERSIONS_SECTION = Section(
    "campaign.dispersions",
    "Gaussian 1-sigma values; absent or 0: not dispersed",
    (
        Key("burn_start_s", "number", "start time of each burn", 0.0, **_NONNEG),
        Key("thrust_magnitude_frac", "number", "thrust magnitude of each burn, fraction",
            0.0, **_NONNEG),
        Key("pointing_deg", "number", "thrust direction of each burn, per axis normal to it",
            0.0, **_NONNEG),
        Key("nav_pos_m", "number", "navigation position error per axis (chief and deputy "
            "ECI) on the states guidance plans from; only with replan", 0.0, **_NONNEG),
        Key("nav_vel_mps", "number", "navigation velocity error per axis, as nav_pos_m",
            0.0, **_NONNEG),
        Key("chief_a_m", "number", "chief's initial osculating semi-major axis", 0.0,
            **_NONNEG),
        Key("formation_scale_frac", "number", "deputy's initial LVLH state scaled by 1 + "
            "this (formation size)", 0.0, **_NONNEG),
    ),
)  # fmt: skip
DISPERSION_KEYS = tuple(k.name for k in DISPERSIONS_SECTION.keys)


@dataclass(frozen=True)
class Campaign:
    """A validated campaign file (docs/campaign.md)."""

    scenario: Scenario
    method: str
    deputy: str
    samples: int
    seed: int = 0
    dispersions: dict[str, float] = field(default_factory=dict)
    replan: bool | str = False  # False, True (plan_maneuver per sample) or "correct"
    chunk: int = 500
    source: dict[str, Any] = field(default_factory=dict)

    def sigma(self, name: str) -> float:
        return float(self.dispersions.get(name, 0.0))


def parse_campaign(
    data: Any, base_dir: Path | None = None, scenario: Scenario | None = None
) -> Campaign:
    """A Campaign from the parsed YAML document; ScenarioError naming the bad key.
    ``scenario``: the campaign's scenario already loaded (a result file carries its own)."""
    if not isinstance(data, dict) or set(data) != {"campaign"}:
        got = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise ScenarioError(
            f"campaign file: must have the one top-level key 'campaign', got {got}"
        )
    vals = check_section(data["campaign"], CAMPAIGN_SECTION, "campaign")
    disp = check_section(vals.get("dispersions", {}), DISPERSIONS_SECTION, "campaign.dispersions")
    source = vals["scenario"]
    path = Path(source)
    if base_dir is not None and not path.is_absolute() and (base_dir / path).is_file():
        source = str(base_dir / path)
    if scenario is None:
        try:
            scenario = _load_scenario(source)
        except ScenarioError as exc:
            raise ScenarioError(f"campaign.scenario: {exc}") from None
    replan = vals.get("replan", False)
    if replan not in (True, False, "correct") or not isinstance(replan, bool | str):
        raise ScenarioError(f"campaign.replan: must be true, false or correct, got {replan!r}")
    method = vals.get("method", scenario.maneuver.method)
    if methods.METHODS[method].kind != "impulsive":
        raise ScenarioError(
            f"campaign.method: must be an impulsive method "
            f"({', '.join(methods.names('impulsive'))}), got {method!r}"
        )
    guided = [d.name for d in scenario.deputies if d.target is not None]
    deputy = vals.get("deputy", guided[0] if guided else None)
    if replan == "correct" and method == "baseline":
        raise ScenarioError(
            "campaign.replan: correct needs a two-impulse method (stm, stm_corrected)"
        )
    if deputy not in guided:
        raise ScenarioError(
            f"campaign.deputy: must be a deputy with a target ({guided}), got {deputy!r}"
        )
    return Campaign(
        scenario=scenario,
        method=method,
        deputy=deputy,
        samples=vals["samples"],
        seed=vals.get("seed", 0),
        dispersions={k: float(disp.get(k, 0.0)) for k in DISPERSION_KEYS},
        replan=replan,
        chunk=vals.get("chunk", 500),
        source=data,
    )


def load_campaign(path: str | Path) -> Campaign:
    """Load and validate a campaign YAML file; every failure is one ScenarioError line."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"campaign file '{path}' not found")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ScenarioError(
            f"{path}: not a valid YAML file: {' '.join(str(exc).split())}"
        ) from None
    return parse_campaign(data, path.parent)


# --- the samples ------------------------------------------------------------------------


@dataclass(frozen=True)
class Context:
    """What every task needs (shipped once per task: a few kB)."""

    campaign: Campaign
    nominal: Plan
    states0: NDArray  # (1 + N, 6) the scenario's initial states
    deputy_index: int


def dispersed_initial(ctx: Context, z: NDArray) -> NDArray:
    """True initial (chief, deputy) states of a sample: chief a + sigma z, deputy's LVLH
    state scaled by 1 + sigma z (the nominal states where both sigmas are 0)."""
    camp, model = ctx.campaign, ctx.campaign.scenario.gravity
    chief, deputy = ctx.states0[0].copy(), ctx.states0[ctx.deputy_index].copy()
    da, scale = (
        camp.sigma("chief_a_m") * z[dsp.DA],
        camp.sigma("formation_scale_frac") * z[dsp.SCALE],
    )
    if da == 0.0 and scale == 0.0:
        return np.array([chief, deputy])
    rel = relative_state(chief, deputy, model) * (1.0 + scale)
    if da != 0.0:
        el = elements_from_eci(chief[:3], chief[3:], model.mu)
        r, v = eci_from_elements(dataclasses.replace(el, a_m=el.a_m + da), model.mu)
        chief = np.concatenate([r, v])
    r_d, v_d = eci_from_lvlh(
        chief[:3], chief[3:], rel[:3], rel[3:], gravity_accel(chief[:3], model)
    )
    return np.array([chief, np.concatenate([r_d, v_d])])


def _window_dv(burns: Sequence[Burn], t0: float, tf: float) -> float:
    return float(sum(p.dv_mps for b in burns if (p := b.within(t0, tf)) is not None))


def fly(
    campaign: Campaign,
    states0: NDArray,
    burn_sets: Sequence[Sequence[Burn]],
    targets: NDArray,
    t0_s: float,
    tf_s: float | NDArray,
) -> tuple[NDArray, NDArray, NDArray]:
    """Fly M cases (states0 (M, 2, 6): chief, deputy; burns on row 1) from t0 to tf (one time,
    or one per case) in one ensemble (``two_impulse.fly_relative``, ENSEMBLE_INTEGRATOR):
    LVLH errors [x~, v~] (M, 6) against ``targets`` (M, 6), dv flown within the window (M,),
    tolerances met (M,)."""
    model = campaign.scenario.gravity
    spec = campaign.scenario.guidance_spec(campaign.deputy, campaign.method)
    err = fly_relative(states0, t0_s, tf_s, model, burn_sets) - targets
    tf = np.broadcast_to(np.asarray(tf_s, float), (len(burn_sets),))
    dv = np.array([_window_dv(b, t0_s, t) for b, t in zip(burn_sets, tf, strict=True)])
    with np.errstate(invalid="ignore"):
        met = tolerance_excess(err, spec.pos_tol_m, spec.vel_tol_mps) <= 0.0
    return err, dv, met


CORRECT_TOL_M = 1e-3  # as planning.correct_two_impulse
CORRECT_MAX_ITER = 8


def correct_batch(ctx: Context, navs: NDArray) -> tuple[list[list[Burn]], NDArray, NDArray]:
    """Replanning ``correct``: every sample's two impulses re-solved from its navigation
    states (M, 2, 6) at the nominal plan's impulse times, batched over the samples.

    The chord correction of ``stm_corrected.correct_impulses`` (u <- u - [B1 B2]^-1 x~(u),
    the HCW inputs of Eyer & Damaren 2009 Eq. 14 as the fixed Jacobian) with each iteration
    one ensemble flight of all samples from their navigation states; the start is the
    nominal plan's impulses plus the HCW response to the sample's initial and target
    differences. Burns as Eq. 6 (ECI fixed from the chief's LVLH at the burn start, the
    chief propagated from its navigation state; burn 2 keeps the nominal start's frame when
    it is moved earlier to end by t_f, by seconds: the chord absorbs the difference, and the
    burns flown are exactly those commanded). Iterates to CORRECT_TOL_M, at most
    CORRECT_MAX_ITER times. Returns burns, targets (M, 6), and ok (M,): the predicted errors
    within the task's tolerances and the burns not overlapping (else the plan is refused, as
    ``planning._plan_stm_corrected`` refuses a plan that misses them)."""
    from formation_guidance.hcw import hcw_stm
    from formation_guidance.two_impulse import TwoImpulseProblem

    camp, nominal = ctx.campaign, ctx.nominal
    if len(nominal.burns) != 2:
        raise FormationError("replan correct: the nominal plan must have two burns")
    sc, model = camp.scenario, camp.scenario.gravity
    spec = sc.guidance_spec(camp.deputy, camp.method)
    m = navs.shape[0]
    t0 = nominal.t0_s
    t_imp = tuple(b.t_start_s for b in nominal.burns)
    u_nom = np.concatenate([b.dv_lvlh_mps for b in nominal.burns])
    base = TwoImpulseProblem.from_spec(spec, ctx.states0[0], ctx.states0[ctx.deputy_index], t0)
    probs = [TwoImpulseProblem.from_spec(spec, nav[0], nav[1], t0) for nav in navs]
    tf = base.tf_s
    B = base.hcw_inputs(t_imp)
    phi = hcw_stm(base.n, tf - t0)
    x0 = np.array([p.x0_lvlh for p in probs])
    targets = np.array([p.x_target for p in probs])
    demand = (targets - base.x_target) - (x0 - base.x0_lvlh) @ phi.T
    u = u_nom + np.linalg.solve(B, demand.T).T
    # Chief at the burn times (chief only, no burns): the LVLH frames of Eq. 6.
    no_burns = [[] for _ in range(m)]
    c1 = propagate_ensemble(navs[:, :1], t0, t_imp[0], model, no_burns)[:, 0]
    c2 = propagate_ensemble(c1[:, None], t_imp[0], t_imp[1], model, no_burns)[:, 0]
    C = np.stack([dcm_lvlh_eci(c[:, :3], c[:, 3:]) for c in (c1, c2)], axis=1)  # (M, 2, 3, 3)
    a_max = spec.accel_max_mps2

    def t2_of(u_rows: NDArray) -> NDArray:
        # The second burn starts early enough to end by t_f (the planners refuse a burn
        # past the window; the nominal one may end seconds before it).
        return np.minimum(t_imp[1], tf - np.linalg.norm(u_rows[:, 3:], axis=1) / a_max)

    def burns_of(u_row: NDArray, Ck: NDArray, t2: float) -> list[Burn]:
        out = []
        for j, t_j in enumerate((t_imp[0], t2)):
            dv = u_row[3 * j : 3 * j + 3]
            mag = float(np.linalg.norm(dv))
            if mag > 0:
                out.append(Burn(1, t_j, mag / a_max, a_max * (Ck[j].T @ (dv / mag)), dv))
        return out

    todo = np.arange(m)
    ex = np.full(m, np.inf)
    meets = np.zeros(m, dtype=bool)
    for it in range(CORRECT_MAX_ITER + 1):
        t2 = t2_of(u[todo])
        sets = [burns_of(u[i], C[i], t) for i, t in zip(todo, t2, strict=True)]
        err, _, met = fly(camp, navs[todo], sets, targets[todo], t0, tf)
        ex[todo] = np.linalg.norm(err[:, :3], axis=1)
        meets[todo] = met
        more = ex[todo] >= CORRECT_TOL_M
        if not more.any() or it == CORRECT_MAX_ITER:
            break
        Bs = np.array([base.hcw_inputs((t_imp[0], t)) for t in t2[more]])
        u[todo[more]] -= np.linalg.solve(Bs, err[more][..., None])[..., 0]
        todo = todo[more]
    t2 = t2_of(u)
    burns = [burns_of(u[i], C[i], t2[i]) for i in range(m)]
    ton1 = np.linalg.norm(u[:, :3], axis=1) / a_max
    timing = t_imp[0] + ton1 <= t2 + 1e-9
    return burns, targets, meets & timing


def run_chunk(ctx: Context, start: int, stop: int) -> dict[str, NDArray]:
    """Rows of samples [start, stop): columns of equal length (docs/campaign.md)."""
    camp, nominal = ctx.campaign, ctx.nominal
    n_burns = len(nominal.burns)
    disp = {k: camp.sigma(k) for k in DISPERSION_KEYS}
    spec = camp.scenario.guidance_spec(camp.deputy, camp.method)
    idx = np.arange(start, stop)
    z_all = np.array([sample_normals(camp.seed, int(i), n_burns) for i in idx])
    nav_sig = np.r_[np.full(3, disp["nav_pos_m"]), np.full(3, disp["nav_vel_mps"])]
    states0, burn_sets, targets, plan_s, planned, t_fin = [], [], [], [], [], []
    truths = np.array([dispersed_initial(ctx, z) for z in z_all])
    navs = truths + np.tile(nav_sig, 2).reshape(2, 6) * z_all[:, dsp.NAV].reshape(-1, 2, 6)
    t = time.perf_counter()
    if camp.replan == "correct":
        corrected = correct_batch(ctx, navs)
    elif camp.replan:
        # The chunk's planners in lockstep, their flights shared (planning.plan_maneuvers).
        replans = plan_maneuvers(spec, navs, nominal.t0_s)
    per_sample = (time.perf_counter() - t) / len(idx)
    for k, z in enumerate(z_all):
        truth = truths[k]
        plan, ok, wall = nominal, True, 0.0
        if camp.replan == "correct":
            burns, target, ok = corrected[0][k], corrected[1][k], bool(corrected[2][k])
            plan = dataclasses.replace(nominal, burns=burns, target_lvlh_final=target)
            wall = per_sample
        elif camp.replan:
            plan, wall = replans[k], per_sample
            if isinstance(plan, PlanningError):
                plan, ok = nominal, False
        z_b = z[dsp.BURN0 :].reshape(n_burns, dsp.PER_BURN)
        states0.append(truth)
        burn_sets.append(dispersed_burns(plan.burns, z_b, disp) if ok else [])
        targets.append(plan.target_lvlh_final)
        plan_s.append(wall)
        planned.append(ok)
        t_fin.append(plan.t_final_s)
    # Each sample to its own plan's t_f, against its own plan's target.
    err, dv, met = fly(
        camp, np.array(states0), burn_sets, np.array(targets), nominal.t0_s, np.array(t_fin)
    )
    err[~np.array(planned)] = np.nan
    dv[~np.array(planned)] = np.nan
    met &= np.array(planned)
    rows: dict[str, NDArray] = {"sample": idx}
    sig = {
        "chief_da_m": ("chief_a_m", dsp.DA),
        "formation_scale": ("formation_scale_frac", dsp.SCALE),
    }
    for col, (key, j) in sig.items():
        rows[col] = disp[key] * z_all[:, j]
    for k, who in enumerate(("chief", "deputy")):
        for j, axis in enumerate("xyz"):
            rows[f"nav_{who}_r{axis}_m"] = disp["nav_pos_m"] * z_all[:, 6 * k + j]
            rows[f"nav_{who}_v{axis}_mps"] = disp["nav_vel_mps"] * z_all[:, 6 * k + 3 + j]
    for k in range(n_burns):
        zb = z_all[:, dsp.BURN0 + dsp.PER_BURN * k : dsp.BURN0 + dsp.PER_BURN * (k + 1)]
        rows[f"burn{k + 1}_dt_s"] = disp["burn_start_s"] * zb[:, 0]
        rows[f"burn{k + 1}_magnitude_frac"] = disp["thrust_magnitude_frac"] * zb[:, 1]
        rows[f"burn{k + 1}_pointing_deg"] = disp["pointing_deg"] * np.hypot(zb[:, 2], zb[:, 3])
    rows["dv_mps"] = dv
    rows["Ex_m"] = np.linalg.norm(err[:, :3], axis=1)
    rows["Ev_mps"] = np.linalg.norm(err[:, 3:], axis=1)
    for j, name in enumerate(("x_err_m", "y_err_m", "z_err_m", "vx_err_mps", "vy_err_mps",
                              "vz_err_mps")):  # fmt: skip
        rows[name] = err[:, j]
    rows["constraints_met"] = met
    rows["planned"] = np.array(planned)
    rows["plan_time_s"] = np.array(plan_s)
    return rows


# --- executors ---------------------------------------------------------------------------


def chunks(samples: int, chunk: int) -> list[tuple[int, int]]:
    """The fixed sample ranges [a, b) of a campaign (the same for every executor)."""
    return [(a, min(a + chunk, samples)) for a in range(0, samples, chunk)]


class Progress:
    """A one-line progress report on stderr, at most every ``every_s`` (silent for runs that
    finish sooner)."""

    def __init__(self, total: int, every_s: float = 2.0, stream=None) -> None:
        self.total, self.done, self.every_s = total, 0, every_s
        self.stream = sys.stderr if stream is None else stream
        self.t0 = self.last = time.perf_counter()

    def __call__(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        if now - self.last >= self.every_s or (
            self.done == self.total and now - self.t0 > self.every_s
        ):
            rate = self.done / max(now - self.t0, 1e-9)
            left = (self.total - self.done) / rate if rate > 0 else math.inf
            self.stream.write(
                f"campaign: {self.done}/{self.total} samples ({100 * self.done / self.total:.0f}%)"
                f", {rate:.0f}/s, ~{left:.0f} s left\n"
            )
            self.stream.flush()
            self.last = now


def _run_local(ctx: Context, tasks, progress) -> dict[int, dict]:
    out = {}
    for cid, (a, b) in enumerate(tasks):
        out[cid] = run_chunk(ctx, a, b)
        progress(b - a)
    return out


MAX_POOL_RESTARTS = 3


def _run_processes(ctx: Context, tasks, progress, workers: int | None) -> dict[int, dict]:
    """A process pool; when a worker dies the pool breaks, the finished chunks are kept and
    the others run again in a new pool (at most MAX_POOL_RESTARTS times)."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    out: dict[int, dict] = {}
    for _ in range(MAX_POOL_RESTARTS + 1):
        todo = [cid for cid in range(len(tasks)) if cid not in out]
        if not todo:
            break
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futs = {pool.submit(run_chunk, ctx, *tasks[cid]): cid for cid in todo}
            try:
                for fut in as_completed(futs):
                    cid = futs[fut]
                    out[cid] = fut.result()
                    progress(tasks[cid][1] - tasks[cid][0])
            except BrokenProcessPool:
                print(
                    f"campaign: a worker died; re-running {len(tasks) - len(out)} chunks",
                    file=sys.stderr,
                )
    if len(out) != len(tasks):
        raise FormationError(f"campaign: workers kept dying ({len(tasks) - len(out)} chunks lost)")
    return out


# Dask workers sample their own stacks every 10 ms by default; on this loop of many small
# numpy calls that costs ~30% of a worker's CPU (measured), so the LocalCluster turns it off.
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}


def local_cluster(workers: int) -> Any:
    """A Dask LocalCluster of single-threaded worker processes on 127.0.0.1, no dashboard
    (the scheduler's health/metrics HTTP endpoint listens on 127.0.0.1 only), workers'
    profiler off (WORKER_CONFIG; the nannies hand the config to the workers)."""
    import dask
    from dask.distributed import LocalCluster

    with dask.config.set(WORKER_CONFIG):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )


def _run_dask(
    ctx: Context, tasks, progress, workers: int | None, scheduler: str | None
) -> dict[int, dict]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:
        raise FormationError(
            "--executor dask needs dask.distributed: pip install 'formation-guidance[campaign]'"
        ) from exc
    cluster = None
    if scheduler:
        client = Client(scheduler, timeout="20s")
    else:
        cluster = local_cluster(workers or 2)
        client = Client(cluster)
    try:
        shared = client.scatter(ctx, broadcast=True)
        futs = [
            client.submit(run_chunk, shared, a, b, key=f"campaign-chunk-{cid}-{ctx.campaign.seed}",
                          retries=3, pure=False)
            for cid, (a, b) in enumerate(tasks)
        ]  # fmt: skip
        index = {f.key: cid for cid, f in enumerate(futs)}
        out = {}
        for fut, rows in as_completed(futs, with_results=True):
            cid = index[fut.key]
            out.setdefault(cid, rows)  # a chunk finished twice is stored once
            progress(tasks[cid][1] - tasks[cid][0])
        return out
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@dataclass
class CampaignResult:
    """Rows (columns of equal length, sorted by sample), the nominal plan, the summary."""

    rows: dict[str, NDArray]
    nominal: Plan
    summary: dict[str, Any]


def nominal_plan(campaign: Campaign) -> Plan:
    """The campaign's plan from the scenario's initial states."""
    sc = campaign.scenario
    x = sc.initial_states()
    spec = sc.guidance_spec(campaign.deputy, campaign.method)
    return plan_maneuver(spec, x[0], x[sc.deputy_index(campaign.deputy)])


def run_campaign(
    campaign: Campaign,
    executor: str = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[int], None] | None = None,
    nominal: Plan | None = None,
) -> CampaignResult:
    """Fly every sample; the rows do not depend on ``executor`` or ``workers``."""
    if executor not in EXECUTORS:
        raise FormationError(
            f"--executor: must be one of {', '.join(EXECUTORS)}, got {executor!r}"
        )
    if scheduler and executor != "dask":
        raise FormationError("--scheduler: only with --executor dask")
    if workers is not None and workers < 1:
        raise FormationError(f"--workers: must be >= 1, got {workers}")
    sc = campaign.scenario
    nominal = nominal or nominal_plan(campaign)
    ctx = Context(campaign, nominal, sc.initial_states(), sc.deputy_index(campaign.deputy))
    tasks = chunks(campaign.samples, campaign.chunk)
    progress = progress or Progress(campaign.samples)
    t = time.perf_counter()
    if executor == "local":
        parts = _run_local(ctx, tasks, progress)
    elif executor == "processes":
        parts = _run_processes(ctx, tasks, progress, workers)
    else:
        parts = _run_dask(ctx, tasks, progress, workers, scheduler)
    wall = time.perf_counter() - t
    rows = {k: np.concatenate([parts[c][k] for c in range(len(tasks))]) for k in parts[0]}
    summary = summarize(campaign, rows, nominal)
    summary["run"] = {"executor": executor, "workers": workers, "chunks": len(tasks),
                      "wall_s": wall}  # fmt: skip
    return CampaignResult(rows, nominal, summary)


PERCENTILES = (5, 50, 95, 99)


def summarize(campaign: Campaign, rows: dict[str, NDArray], nominal: Plan) -> dict[str, Any]:
    """Percentiles of Ex and dv, fraction meeting the tolerances (of all samples)."""
    spec = campaign.scenario.guidance_spec(campaign.deputy, campaign.method)

    def pct(v: NDArray) -> dict[str, float]:
        v = v[np.isfinite(v)]
        if not v.size:
            return {f"p{p}": math.nan for p in PERCENTILES} | {"mean": math.nan, "max": math.nan}
        out = {f"p{p}": float(np.percentile(v, p)) for p in PERCENTILES}
        return out | {"mean": float(v.mean()), "max": float(v.max())}

    return {
        "scenario": campaign.scenario.name,
        "method": campaign.method,
        "deputy": campaign.deputy,
        "samples": int(rows["sample"].size),
        "seed": campaign.seed,
        "replan": campaign.replan,
        "dispersions": dict(campaign.dispersions),
        "pos_tol_m": spec.pos_tol_m,
        "vel_tol_mps": spec.vel_tol_mps,
        "nominal": {"dv_mps": nominal.predicted.dv_total_mps, "Ex_m": nominal.predicted.Ex_m},
        "Ex_m": pct(rows["Ex_m"]),
        "dv_mps": pct(rows["dv_mps"]),
        "fraction_met": float(np.mean(rows["constraints_met"])),
        "fraction_planned": float(np.mean(rows["planned"])),
    }


# --- results on disk ---------------------------------------------------------------------

META_KEY = b"formation_campaign"


def summary_path(out: str | Path) -> Path:
    """The summary JSON beside the Parquet file: OUT.parquet -> OUT.summary.json."""
    out = Path(out)
    return out.with_name(out.stem + ".summary.json")


def write_results(result: CampaignResult, campaign: Campaign, out: str | Path) -> Path:
    """Parquet (one row per sample; the campaign, nominal plan and summary in its metadata)
    and the summary JSON beside it. Returns the summary path."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise FormationError(
            "campaign results need pyarrow: pip install 'formation-guidance[campaign]'"
        ) from exc
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    table = pa.table({k: pa.array(v) for k, v in result.rows.items()})
    meta = {
        "campaign": _jsonable(campaign.source),
        "scenario_source": campaign.scenario.source,
        "nominal_plan": result.nominal.to_dict(),
        "summary": result.summary,
    }
    table = table.replace_schema_metadata({META_KEY: json.dumps(_jsonable(meta))})
    pq.write_table(table, out)
    path = summary_path(out)
    path.write_text(json.dumps(_jsonable(result.summary), indent=2) + "\n")
    return path


def read_results(path: str | Path) -> tuple[dict[str, NDArray], dict[str, Any]]:
    """Rows and metadata of a campaign Parquet file."""
    try:
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise FormationError("reading campaign results needs pyarrow (extra 'campaign')") from exc
    path = Path(path)
    if not path.is_file():
        raise FormationError(f"{path}: no such campaign result")
    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow raises its own ArrowInvalid for non-Parquet files
        raise FormationError(f"{path}: not a Parquet file ({exc})") from None
    meta = (table.schema.metadata or {}).get(META_KEY)
    if meta is None:
        raise FormationError(f"{path}: not a campaign result (no '{META_KEY.decode()}' metadata)")
    rows = {name: table.column(name).to_numpy() for name in table.column_names}
    return rows, json.loads(meta)


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as a few lines for the terminal."""
    ex, dv = summary["Ex_m"], summary["dv_mps"]
    run = summary.get("run", {})
    return "\n".join(
        [
            f"campaign {summary['scenario']} / {summary['method']} / {summary['deputy']}: "
            f"{summary['samples']} samples, seed {summary['seed']}, replan {summary['replan']}"
            + (f", {run['executor']} in {run['wall_s']:.1f} s" if run else ""),
            f"  nominal: dv {summary['nominal']['dv_mps']:.5f} m/s, "
            f"Ex {summary['nominal']['Ex_m']:.4g} m",
            "  Ex (m):    " + "  ".join(f"{k} {v:.4g}" for k, v in ex.items()),
            "  dv (m/s):  " + "  ".join(f"{k} {v:.5g}" for k, v in dv.items()),
            f"  meeting the tolerances ({summary['pos_tol_m']:g} m, "
            f"{summary['vel_tol_mps']:g} m/s): {100 * summary['fraction_met']:.1f}%"
            + (f"; planned {100 * summary['fraction_planned']:.1f}%" if summary["replan"] else ""),
        ]
    )


# --- robust impulse times ----------------------------------------------------------------


def robust_times(
    campaign: Campaign, plan: Plan, samples: int = 200, candidates: int = 24
) -> RobustTimes:
    """``dispersions.robust_times`` for the campaign's manoeuvre under its dispersions: the
    execution errors of its burns and its initial-state errors (the first ``samples``
    samples' chief semi-major axis and formation scale), against the plan's times."""
    from formation_guidance.two_impulse import TwoImpulseProblem

    if campaign.method != "stm" or len(plan.burns) != 2:
        # Candidates fly Eq. 14's impulses: only the stm plan is one of them.
        raise FormationError(
            f"robust times: need method stm (the Eq. 14 planner), got {campaign.method}"
        )
    sc = campaign.scenario
    x = sc.initial_states()
    k_dep = sc.deputy_index(campaign.deputy)
    spec = sc.guidance_spec(campaign.deputy, campaign.method)
    problem = TwoImpulseProblem.from_spec(spec, x[0], x[k_dep], plan.t0_s)
    ctx = Context(campaign, plan, x, k_dep)
    states0 = np.array(
        [dispersed_initial(ctx, sample_normals(campaign.seed, i, 2)) for i in range(samples)]
    )
    t0 = plan.t0_s
    return dsp.robust_times(
        problem,
        campaign.dispersions,
        (plan.burns[0].t_start_s - t0, plan.burns[1].t_start_s - t0),
        samples=samples,
        seed=campaign.seed,
        candidates=candidates,
        states0=states0,
    )
