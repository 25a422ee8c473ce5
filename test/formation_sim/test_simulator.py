"""The simulator core (formation_sim.simulator, formation_sim.lockstep): N deputies, command
handling (scheduled burns at exact times, zero-order hold, saturation, timeout), mass
depletion, navigation error, propagation failure, the lockstep barrier and real-time pacing."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from formation_guidance import taylor_kernel
from formation_guidance.errors import PropagationError
from formation_guidance.frames import dcm_lvlh_eci
from formation_guidance.propagator import Burn, propagate
from formation_guidance.scenario import load_scenario
from formation_sim.lockstep import LockstepBarrier, Reoffer
from formation_sim.simulator import (
    G0_MPS2,
    SIM_INTEGRATOR,
    SIM_INTEGRATORS,
    NavigationError,
    RealTimePacer,
    SimSettings,
    Simulator,
)

RING = "pco_ring12_coast"


@pytest.fixture(scope="module")
def canx():
    return load_scenario("canx45_ato1000_ato500")


def _with_thruster(scenario, **thruster):
    data = copy.deepcopy(scenario.source)
    data["deputies"][0]["thruster"] = thruster
    return load_scenario(data)


def test_scheduled_burn_runs_at_its_sim_time_not_at_step_ticks(canx) -> None:
    t0, dur, acc = 123.456, 7.89, np.array([2e-4, -5e-4, 3e-4])
    sim = Simulator(canx, SimSettings(step_s=10.0))
    sim.set_schedule("deputy1", [Burn(1, t0, dur, acc)])
    while sim.t_s < 300.0 - 1e-9:
        sim.step()
    ref = propagate(
        canx.initial_states(),
        0.0,
        300.0,
        canx.gravity,
        [Burn(1, t0, dur, tuple(acc))],
        SIM_INTEGRATOR,
    ).final
    # The burn switched at the step ticks 120 s and 130 s instead: what quantising would give.
    ticked = propagate(
        canx.initial_states(),
        0.0,
        300.0,
        canx.gravity,
        [Burn(1, 120.0, dur, tuple(acc))],
        SIM_INTEGRATOR,
    ).final
    err = np.linalg.norm(sim.states[1, :3] - ref[1, :3])
    assert err < 1e-6
    assert np.linalg.norm(ticked[1, :3] - ref[1, :3]) > 1e3 * max(err, 1e-9)
    assert sim.ledgers["deputy1"].dv_used_mps == pytest.approx(np.linalg.norm(acc) * dur)


def test_schedule_already_past_is_cut_and_counted_late(canx) -> None:
    sim = Simulator(canx, SimSettings(step_s=10.0))
    sim.step()
    sim.step()  # t = 20
    late = sim.set_schedule(
        "deputy1", [Burn(1, 5.0, 10.0, (1e-4, 0, 0)), Burn(1, 15.0, 10.0, (1e-4, 0, 0))]
    )
    assert late == 2
    assert [(b.t_start_s, b.duration_s) for b in sim.schedules[1]] == [(20.0, 5.0)]


def test_command_zero_order_hold_saturation_and_exact_timeout(canx) -> None:
    limit = canx.deputy().thruster.accel_max_mps2
    sim = Simulator(canx, SimSettings(step_s=10.0, cmd_timeout_s=25.0))
    sim.step()  # t = 10
    cmd = np.array([3.0, -4.0, 0.0]) * limit  # 5x the limit
    sim.set_command("deputy1", 10.0, cmd, "eci")
    states10 = sim.states.copy()
    for _ in range(5):
        sim.step()  # to t = 60; the command ends at 35, mid-step
    held = cmd / 5.0
    ref = propagate(
        states10, 10.0, 60.0, canx.gravity, [Burn(1, 10.0, 25.0, tuple(held))], SIM_INTEGRATOR
    ).final
    led = sim.ledgers["deputy1"]
    assert (led.saturated, led.stale) == (1, 1)
    assert led.dv_used_mps == pytest.approx(limit * 25.0, rel=1e-12)
    assert np.linalg.norm(sim.states[1, :3] - ref[1, :3]) < 1e-6
    # Burn delta-v equals accel x duration (issue 3 item 7): the velocity change against a
    # coasting twin is the held command times 25 s, to first order over so short an arc.
    coast = propagate(states10, 10.0, 35.0, canx.gravity, (), SIM_INTEGRATOR).final
    burnt = propagate(
        states10, 10.0, 35.0, canx.gravity, [Burn(1, 10.0, 25.0, tuple(held))], SIM_INTEGRATOR
    ).final
    dv = held * 25.0
    np.testing.assert_allclose(burnt[1, 3:] - coast[1, 3:], dv, atol=2e-3 * np.linalg.norm(dv))


def test_newer_command_replaces_and_restarts_the_timeout(canx) -> None:
    sim = Simulator(canx, SimSettings(step_s=10.0, cmd_timeout_s=15.0))
    a = np.array([1e-4, 0.0, 0.0])
    for _ in range(4):  # renewed every step: never times out
        sim.set_command("deputy1", sim.t_s, a, "eci")
        sim.step()
    assert sim.ledgers["deputy1"].stale == 0
    assert sim.ledgers["deputy1"].dv_used_mps == pytest.approx(4e-3, rel=1e-12)


def test_lvlh_command_is_rotated_by_the_chief_frame(canx) -> None:
    sim = Simulator(canx)
    u_lvlh = np.array([0.0, 2e-4, 0.0])
    sim.set_command("deputy1", 0.0, u_lvlh, "deputy1_lvlh")
    c = sim.states[0]
    np.testing.assert_allclose(
        sim.commands[1].accel_eci_mps2, dcm_lvlh_eci(c[:3], c[3:]).T @ u_lvlh, atol=1e-18
    )


def test_mass_depletion_follows_the_rocket_equation(canx) -> None:
    a_max, m0, isp = 1e-3, 6.0, 70.0
    sc = _with_thruster(canx, accel_max_mps2=a_max, mass_kg=m0, isp_s=isp)
    sim = Simulator(sc, SimSettings(step_s=10.0, cmd_timeout_s=20.0))
    masses = [m0]
    for _ in range(30):
        sim.set_command("deputy1", sim.t_s, [10.0, 0.0, 0.0], "eci")  # always above the limit
        sim.step()
        masses.append(sim.ledgers["deputy1"].mass_kg)
    led = sim.ledgers["deputy1"]
    # Tsiolkovsky: dv = Isp g0 ln(m0 / m1), whatever the steps were.
    assert isp * G0_MPS2 * math.log(m0 / led.mass_kg) == pytest.approx(led.dv_used_mps, rel=1e-12)
    assert led.propellant_used_kg == pytest.approx(m0 - led.mass_kg, rel=1e-12)
    # The force limit is fixed, so the acceleration limit grows as propellant is used: each
    # step was saturated at F_max / m of the mass at its start.
    dv_expected = sum(a_max * m0 / m * 10.0 for m in masses[:-1])
    assert led.dv_used_mps == pytest.approx(dv_expected, rel=1e-12)
    assert led.dv_used_mps > 300.0 * a_max
    assert sim.accel_limit(1) == pytest.approx(a_max * m0 / led.mass_kg)
    # First order (dm = -|F| dt / (Isp g0)) agrees to the second-order term.
    m_first = m0 - sum(m * (a_max * m0 / m) * 10.0 / (isp * G0_MPS2) for m in masses[:-1])
    assert led.mass_kg == pytest.approx(m_first, rel=1e-8)


def test_without_isp_the_mass_and_limit_stay(canx) -> None:
    sim = Simulator(_with_thruster(canx, accel_max_mps2=1e-3, mass_kg=6.0))
    sim.set_command("deputy1", 0.0, [1.0, 0, 0], "eci")
    sim.step()
    assert sim.ledgers["deputy1"].mass_kg == 6.0
    assert sim.accel_limit(1) == 1e-3
    assert math.isnan(Simulator(canx).ledgers["deputy1"].mass_kg)


def test_ring_of_twelve_deputies_each_with_its_own_thruster() -> None:
    sc = load_scenario(RING)
    assert len(sc.deputies) == 12
    sim = Simulator(sc, SimSettings(step_s=10.0))
    coast = Simulator(sc, SimSettings(step_s=10.0))
    assert sim.states.shape == (13, 6)
    for name in sc.spacecraft_names[1:]:
        sim.set_command(name, 0.0, [1.0, 0.0, 0.0], "eci")  # saturates at each own limit
    for _ in range(3):
        sim.step(), coast.step()
    for k, d in enumerate(sc.deputies, start=1):
        led = sim.ledgers[d.name]
        assert led.saturated == 1
        assert led.dv_used_mps > 0.0
        # 20 s held (timeout 20 s), limit at the mass of the command's arrival.
        assert led.dv_used_mps == pytest.approx(d.thruster.accel_max_mps2 * 20.0, rel=1e-12)
        assert (d.thruster.isp_s is not None) == (led.mass_kg < 6.0)
        dx = np.linalg.norm(sim.states[k, :3] - coast.states[k, :3])
        # 0.5 a t^2 over 20 s, then 10 s of drift at a t: the right order per deputy.
        a = d.thruster.accel_max_mps2
        assert 0.5 * a * 400 < dx < 0.5 * a * 400 + a * 20 * 10 + 1.0
    np.testing.assert_allclose(sim.states[0], coast.states[0], atol=1e-6)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the overflow is the point
def test_propagation_failure_raises_and_keeps_the_state(canx) -> None:
    sc = _with_thruster(canx, accel_max_mps2=1e308)
    sim = Simulator(sc)
    before = sim.states.copy()
    sim.set_command("deputy1", 0.0, [1e308, 0.0, 0.0], "eci")
    assert sim.commands[1].accel_eci_mps2[0] == 1e308  # not clipped to 0 by an overflowed norm
    with pytest.raises(PropagationError):
        sim.step()
    assert sim.t_s == 0.0
    np.testing.assert_array_equal(sim.states, before)


def test_navigation_error_is_seeded_per_time_and_spacecraft() -> None:
    sc = load_scenario(RING)
    nav = NavigationError.from_scenario(sc)
    assert nav.active
    truth = sc.initial_states()
    a = nav.measure(10.0, truth)
    assert np.array_equal(a, nav.measure(10.0, truth))  # same t: same error, any call order
    assert not np.array_equal(a[1], nav.measure(20.0, truth)[1])
    assert np.array_equal(a[0], truth[0]) and np.array_equal(a[3:], truth[3:])  # exact ones
    assert not np.array_equal(a[1], a[2] - truth[2] + truth[1])  # independent per spacecraft
    other = NavigationError(sc.navigation_seed + 1, nav.sigmas).measure(10.0, truth)
    assert not np.array_equal(a[1], other[1])
    errs = np.array([nav.measure(float(t), truth)[1] - truth[1] for t in range(2000)])
    np.testing.assert_allclose(errs.std(axis=0), [5.0] * 3 + [0.005] * 3, rtol=0.06)
    np.testing.assert_allclose(errs.mean(axis=0), 0.0, atol=4 * 5.0 / math.sqrt(2000))


def test_lockstep_barrier_names_who_has_not_answered() -> None:
    b = LockstepBarrier(("guidance/a", "guidance/b"))
    assert b.missing(0.0) == ["guidance/a", "guidance/b"]
    assert b.ack("guidance/a", 0.0)
    assert not b.ack("stranger", 10.0)
    assert b.missing(0.0) == ["guidance/b"]
    b.ack("guidance/b", 30.0)  # acting every few steps, acked ahead
    assert b.missing(10.0) == ["guidance/a"]
    b.ack("guidance/a", 10.0 - 1e-10)  # stamps travel in whole ns
    assert b.missing(10.0) == []
    with pytest.raises(ValueError, match="lockstep_nodes"):
        LockstepBarrier(("x", "x"))


def test_lockstep_reoffer_backs_off_unless_a_reader_joined() -> None:
    r = Reoffer()
    r.start(10.0)
    offers = [t for t in (10.4, 10.6, 11.0, 11.7, 13.0, 13.8, 15.0, 15.9) if r.due(t, False)]
    assert offers == [10.6, 11.7, 13.8, 15.9]  # after 0.5, 1, 2, 2 s
    assert not r.due(16.3, True) and r.due(16.5, True)  # a reader joined: 0.5 s again
    assert not r.due(16.9, True) and r.due(17.1, True)
    assert not r.due(17.5, False) and r.due(17.7, False)  # then backing off from 0.5 s
    r.start(20.0)  # the next time's messages went out
    assert not r.due(20.4, False) and r.due(20.6, False)


def test_real_time_pacer_deadlines() -> None:
    p = RealTimePacer(factor=100.0, wall0_s=5.0, sim0_s=20.0)
    assert p.deadline(20.0) == 5.0
    assert p.deadline(1020.0) == pytest.approx(15.0)
    assert RealTimePacer(1000.0, 0.0, 0.0).deadline(5961.0) == pytest.approx(5.961)


@pytest.mark.skipif(not taylor_kernel.available(), reason="heyoka (extra fast) not installed")
def test_taylor_sim_steps_agree_with_the_numpy_reference(canx) -> None:
    """The sim node's ``integrator: taylor`` against the default DOP853, step by step over a
    varying held command with a timeout inside a step: the same states to well below the
    replay tolerance (1 mm) and the same ledger."""
    sims = {
        name: Simulator(canx, SimSettings(step_s=10.0, cmd_timeout_s=15.0, integrator=integ))
        for name, integ in SIM_INTEGRATORS.items()
    }
    for k in range(60):
        for sim in sims.values():
            if k % 3 == 0:  # every third step a new command; it times out 15 s later
                u = 5e-4 * np.array([np.cos(k / 7), np.sin(k / 7), 0.3])
                sim.set_command("deputy1", sim.t_s, u, "lvlh")
            sim.step()
    ref, fast = sims["dop853"], sims["taylor"]
    assert fast.t_s == ref.t_s == 600.0
    err = np.abs(fast.states - ref.states)
    assert err[:, :3].max() < 1e-6 and err[:, 3:].max() < 1e-9, err.max(axis=0)
    assert fast.ledgers["deputy1"].dv_used_mps == pytest.approx(
        ref.ledgers["deputy1"].dv_used_mps, rel=1e-12
    )
    assert fast.ledgers["deputy1"].stale == ref.ledgers["deputy1"].stale == 20
