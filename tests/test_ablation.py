"""The ablation ladder: presets, the PID baseline (control/position_pid), the sensorless
contact-force estimate (control/contact_estimate) and their wiring. All pure and cheap:
point-mass loops of a few simulated seconds, synthetic estimates, no plant."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uam_fc.control.ablation import ABLATIONS, ablation_of, apply_ablation, resolve_ablation
from uam_fc.control.contact_estimate import ContactForceEstimator
from uam_fc.control.params import controller_from_dict, load_controller
from uam_fc.control.position import PositionController, PositionParams
from uam_fc.control.position_pid import PositionPidController
from uam_fc.flight_controller import FlightController, Setpoints
from uam_fc.geometry import quat_rotate
from uam_fc.messages import ArmState, ContactSetpoint, EndEffectorSetpoint, ImuSample, PositionSetpoint, VehicleState
from uam_fc.params_doc import parameters_markdown

Z3 = np.zeros(3)
P_D = np.array((0.0, 0.0, -2.0))

# The table of uam_fc.control.ablation's docstring, written out again.
DOCUMENTED = {  # kf, ii, integrator, arm ff, contact ff, wrist sensor
    "pd": (False, False, False, False, False, True),
    "pid": (False, False, True, False, False, True),
    "kf": (True, False, False, False, False, True),
    "ii": (False, True, False, False, False, True),
    "thesis": (True, True, False, False, False, False),
    "thesis+ff": (True, True, False, True, False, False),
    "full": (True, True, False, True, True, True),
}
SWITCHES = (
    "torque_estimator",
    "force_estimator",
    "position_integrator",
    "arm_feedforward",
    "contact_feedforward",
    "wrist_sensor",
)


# -- presets ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(DOCUMENTED))
def test_each_preset_sets_the_documented_switches(name):
    base = controller_from_dict({"features": {"airborne_height": 0.2, "torque_estimator": False}})
    cp = apply_ablation(base, name)
    assert tuple(getattr(cp.features, k) for k in SWITCHES) == DOCUMENTED[name]
    assert cp.features.airborne_height == 0.2  # kept
    assert dataclasses.replace(cp, features=base.features) == base  # nothing else changes
    assert ablation_of(cp.features) == name


def test_the_presets_are_exactly_the_documented_ones_and_full_is_the_default():
    assert list(ABLATIONS) == list(DOCUMENTED)
    cp = load_controller()
    assert apply_ablation(cp, "full") == cp  # the shipped controller.yaml is the full preset
    assert ablation_of(cp.features) == "full"
    assert ablation_of(dataclasses.replace(cp.features, wrist_sensor=False)) is None  # no preset
    with pytest.raises(TypeError):
        ABLATIONS["pd"]["wrist_sensor"] = False  # read-only


def test_unknown_ablation_names_fail_with_the_list_of_presets():
    with pytest.raises(ValueError, match=r"unknown ablation 'nope'; one of: pd, pid, kf, ii, thesis, thesis\+ff, full"):
        apply_ablation(load_controller(), "nope")
    with pytest.raises(ValueError, match="unknown ablation 'PD'"):
        resolve_ablation("PD")
    assert resolve_ablation(None) is None and resolve_ablation("kf") == "kf"
    assert resolve_ablation(None, no_estimator=True) == "pd" == resolve_ablation("pd", no_estimator=True)
    with pytest.raises(ValueError, match="--no-estimator is --ablation pd; it contradicts --ablation full"):
        resolve_ablation("full", no_estimator=True)


def test_command_lines_refuse_an_unknown_ablation_in_one_line(capsys, tmp_path):
    from uam_fc.onboard.cli import main as fc_main
    from uam_sitl.cli import main as sitl_main

    mission = tmp_path.parent / "unused.yaml"  # never read: the name is checked first
    assert sitl_main([str(mission), "--transport", "inproc", "--ablation", "nope", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("uam-sitl: unknown ablation 'nope'; one of: pd,")
    assert fc_main(["--ablation", "nope", "--no-gcs"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("uam-fc: unknown ablation 'nope'")


def test_new_parameters_are_declared_loaded_and_documented():
    cp = controller_from_dict(
        {"features": {"position_integrator": True, "wrist_sensor": False}, "position": {"k_i": [1.0, 2.0, 0.0]}}
    )
    assert cp.features.position_integrator and not cp.features.wrist_sensor
    assert cp.position.k_i == (1.0, 2.0, 0.0)
    with pytest.raises(ValueError, match="k_i must be 3 finite numbers >= 0"):
        PositionParams(k_i=(1.0, -1.0, 1.0))
    text = parameters_markdown()
    for key, mav in (
        ("position_integrator", "FEAT_POS_INT"),
        ("wrist_sensor", "FEAT_WRIST_FT"),
        ("k_i", "POS_KI_X/Y/Z"),
    ):
        assert f"| `{key}` |" in text and f"`{mav}`" in text


# -- the PID baseline on a point mass -----------------------------------------------------
def _fly(law, d_ned, T, *, dt=0.01, p_d=P_D, p0=P_D, **kw):
    """Point mass ``m p_ddot = m g + thrust + d`` under ``law`` (its commanded thrust vector
    applied exactly over each tick). Returns the error and status per tick."""
    m, g = law.params.mass, np.array((0.0, 0.0, law.params.gravity))
    p, v = np.array(p0, float), np.zeros(3)
    out = []
    for _ in range(int(round(T / dt))):
        res = law.update(p, v, p_d, Z3, Z3, 0.0, dt, **kw)
        acc = g + (np.asarray(quat_rotate(res.q_d_wxyz, (0.0, 0.0, -res.thrust_n))) + d_ned) / m
        out.append((p - p_d, res, law.status()))
        p = p + v * dt + 0.5 * acc * dt * dt
        v = v + acc * dt
    return out


D_STEP = np.array((0.8, -0.5, 1.2))  # N, a constant unknown force (down is +z)


def test_pid_removes_the_steady_state_error_of_a_constant_force_that_pd_leaves():
    p = PositionParams()
    pd = _fly(PositionPidController(p), D_STEP, 12.0, integrate=False)
    pid = _fly(PositionPidController(p), D_STEP, 12.0, integrate=True)
    e_pd, e_pid = pd[-1][0], pid[-1][0]
    # PD: m (k_p Lambda) e = d per axis (an independent closed form), to 0.1 %
    np.testing.assert_allclose(e_pd, D_STEP / (p.mass * np.array(p.k_p) * np.array(p.lam)), rtol=1e-3)
    assert np.all(np.abs(e_pd) > 0.02)
    assert np.all(np.abs(e_pid) < 1e-4)  # 12 s = 23 time constants of the slowest pole
    # the integrator learnt the force: mass a_int = d, what I&I's d_hat converges to
    np.testing.assert_allclose(pid[-1][2].f_int_ned, D_STEP, atol=1e-3)
    np.testing.assert_allclose(pid[-1][1].d_hat_ned, D_STEP, atol=1e-3)
    assert not any(s.integrator_limited or any(s.frozen) for _, _, s in pid)


def test_pid_gain_gives_the_integrated_error_of_the_i_and_i_law():
    """k_i = estimator_rate k_p: after a force step both leave integral(e) dt = delta / (Lambda k_i)."""
    p = PositionParams()
    dt, T = 0.01, 15.0
    e_pid = np.array([e for e, _, _ in _fly(PositionPidController(p), D_STEP, T, dt=dt, integrate=True)])
    e_ii = np.array([e for e, _, _ in _fly(PositionController(p), D_STEP, T, dt=dt, estimate=True)])
    delta = D_STEP / p.mass
    want = delta / (np.array(p.lam) * np.array(p.k_i))
    np.testing.assert_allclose(np.array(p.k_i), p.estimator_rate * np.array(p.k_p))  # the documented choice
    # rectangle sums of a smooth response at 100 Hz: 2 % covers the discretisation
    np.testing.assert_allclose(e_pid.sum(axis=0) * dt, want, rtol=0.02)
    np.testing.assert_allclose(e_ii.sum(axis=0) * dt, want, rtol=0.02)


@pytest.mark.parametrize(
    "axis, d_ned, limit", [(0, (20.0, 0.0, 0.0), "tilt"), (2, (0.0, 0.0, 25.0), "thrust")], ids=["tilt", "thrust"]
)
def test_pid_does_not_wind_up_while_a_limit_binds(axis, d_ned, limit):
    """A force beyond the vehicle's authority (20 N sideways: the 35 deg tilt gives 12.7 N;
    25 N down on top of the 18 N weight: 37 N is the thrust limit) for 2 s."""
    p = PositionParams()
    run = _fly(PositionPidController(p), np.array(d_ned), 2.0, integrate=True)
    limited = [s for _, res, s in run if getattr(res, f"{limit}_limited")]
    assert len(limited) > 150
    assert all(s.frozen[axis] for s in limited)  # the error keeps pushing into the limit: frozen
    naive = p.k_i[axis] * sum(s.r_ned[axis] for s in limited) * 0.01  # what integrating anyway would add
    assert abs(naive) > 5.0  # m/s^2: it would have wound up to the clamp (5.4 m/s^2)
    assert abs(run[-1][2].a_int_ned[axis]) < 0.05 * abs(naive)  # only the ticks before the limit bound


def test_pid_integrator_force_is_clamped_to_d_hat_max():
    p = PositionParams(d_hat_max=0.5)
    run = _fly(PositionPidController(p), D_STEP, 6.0, integrate=True)
    f = np.array([s.f_int_ned for _, _, s in run])
    assert np.max(np.linalg.norm(f, axis=1)) <= 0.5 * (1.0 + 1e-12)  # scaled onto the bound
    assert run[-1][2].integrator_limited
    law = PositionPidController(p)
    law.update(P_D + 0.1, Z3, P_D, Z3, Z3, 0.0, 0.01)
    law.update(P_D + 0.1, Z3, P_D, Z3, Z3, 0.0, 0.01, integrate=False)
    assert np.all(law.status().a_int_ned == 0.0)  # integrate=False holds it at zero exactly


# -- the sensorless contact-force estimate ------------------------------------------------
R_TOOL = np.array((0.15, 0.0, 0.25))  # m, tool below and ahead of the CoM (NED, level)
N_UP = np.array((0.0, 0.0, -1.0))  # table top facing up
RATE = 1.5


def _contact_run(
    est,
    f_tool,
    t_contact,
    T,
    *,
    d_off=(0.3, -0.2, 0.5),
    tau_off=(0.05, -0.4, 0.02),
    dt=0.01,
    normal=N_UP,
    ii_rate=RATE,
    free_until=None,
):
    """Synthetic estimates: constant offsets in free air; from ``t_contact`` the force
    ``f_tool(t)`` at the tool, seen at once by the torque and through I&I's first-order lag
    by the force estimate. Returns (t, estimate) per tick."""
    d_off, tau_off = np.asarray(d_off, float), np.asarray(tau_off, float)
    d_lag = np.zeros(3)
    out = []
    for k in range(int(round(T / dt))):
        t = k * dt
        f = np.asarray(f_tool(t), float) if t >= t_contact else Z3
        d_lag += min(1.0, ii_rate * dt) * (f - d_lag)
        tau = tau_off + np.cross(R_TOOL, f)
        pressing = t >= (t_contact if free_until is None else free_until)
        F = est.update(
            (d_off + d_lag).tolist(),
            tau.tolist(),
            R_TOOL.tolist(),
            normal.tolist() if pressing else None,
            free=not pressing,
            dt=dt,
        )
        out.append((t, F))
    return np.array(out)


def test_sensorless_estimate_tares_the_offsets_and_recovers_a_normal_force():
    est = ContactForceEstimator(RATE)
    run = _contact_run(est, lambda t: 2.0 * N_UP, t_contact=3.0, T=8.0)
    t, F = run[:, 0], run[:, 1]
    assert np.max(np.abs(F[t < 3.0])) < 1e-9  # the tares absorb the free-air offsets
    # complementary: torque term fast, force term slow, their sum is F from the first tick on
    np.testing.assert_allclose(F[t >= 3.0], 2.0, atol=0.05)
    st = est.status()
    assert st.from_force_n == pytest.approx(2.0, abs=0.01) and abs(st.from_torque_n) < 0.01  # 5 s later: I&I's
    np.testing.assert_allclose(st.d0_ned, (0.3, -0.2, 0.5), atol=1e-9)  # tare held while pressing


def test_sensorless_torque_term_alone_is_the_lever_arm_formula():
    est = ContactForceEstimator(RATE, use_force=False)
    run = _contact_run(est, lambda t: 1.7 * N_UP, t_contact=2.0, T=4.0)
    # tau = r x F n  ->  F = tau . (r x n) / |r x n|^2, exact to rounding, and held (no decay)
    np.testing.assert_allclose(run[run[:, 0] >= 2.0, 1], 1.7, atol=1e-9)
    c = np.cross(R_TOOL, N_UP)
    assert est.status().from_torque_n == pytest.approx(np.dot(np.cross(R_TOOL, 1.7 * N_UP), c) / np.dot(c, c))


def test_sensorless_friction_leak_decays_to_the_force_estimate():
    est = ContactForceEstimator(RATE)
    friction = np.array((0.5, 0.0, 0.0))  # N north: its moment r x f_t is about the same axis as F's
    run = _contact_run(est, lambda t: 2.0 * N_UP + (friction if t >= 4.0 else Z3), t_contact=2.0, T=9.0)
    t, F = run[:, 0], run[:, 1]
    leak = np.dot(np.cross(R_TOOL, friction), np.cross(R_TOOL, N_UP)) / np.dot(
        np.cross(R_TOOL, N_UP), np.cross(R_TOOL, N_UP)
    )
    assert F[np.searchsorted(t, 4.0)] == pytest.approx(2.0 + leak, abs=0.05)  # the step leaks at once...
    assert F[-1] == pytest.approx(2.0, abs=0.01)  # ...and decays at the I&I rate (5 s = 7.5 time constants)


def test_sensorless_estimate_without_a_normal_sees_the_force_perpendicular_to_the_lever():
    est = ContactForceEstimator(RATE)
    run = _contact_run(est, lambda t: 2.0 * N_UP, t_contact=1.0, T=1.2, free_until=10.0)  # approach: no plane yet
    F_perp = 2.0 * np.linalg.norm(np.cross(R_TOOL, N_UP)) / np.linalg.norm(R_TOOL)
    assert run[np.searchsorted(run[:, 0], 1.0), 1] == pytest.approx(F_perp, abs=0.05)


def test_sensorless_torque_term_is_dropped_when_the_lever_is_along_the_normal():
    est = ContactForceEstimator(RATE, use_force=False)
    F = est.update(Z3.tolist(), (0.0, 0.0, 0.0), (0.0, 0.0, 0.2), N_UP.tolist(), free=True, dt=0.01)
    F = est.update(Z3.tolist(), (0.3, 0.0, 0.0), (0.0, 0.0, 0.2), N_UP.tolist(), free=False, dt=0.01)
    assert F == 0.0 and est.status().lever_limited
    with pytest.raises(ValueError, match="rate"):
        ContactForceEstimator(0.0)


# -- wiring in the flight controller -------------------------------------------------------
def _fc_run(fc, sp, n, *, f_tip=(0.0, 0.0, 0.0), p=(0.0, 0.0, -1.0), climb=0.0):
    for k in range(n):
        t = k * 0.002
        pk = np.array(p) - np.array((0.0, 0.0, climb * t))
        fc.update(
            t,
            sp,
            odometry=VehicleState(t, pk, Z3, np.array((1.0, 0, 0, 0)), Z3),
            imu=ImuSample(t, Z3, np.array((0.0, 0.0, -9.81))),
            arm=ArmState(t, np.array((0.0, 0.6, -0.6)), Z3, np.array(f_tip, float)),
        )


def test_flight_controller_picks_the_position_law_of_the_switches(vehicle):
    sp = Setpoints(vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))))
    cp = load_controller()
    for features, law in (
        (dict(force_estimator=True, position_integrator=True), "ii"),
        (dict(force_estimator=False, position_integrator=True), "pid"),
        (dict(force_estimator=False, position_integrator=False), "pd"),
    ):
        feats = dataclasses.replace(cp.features, airborne_height=0.001, **features)
        fc = FlightController(vehicle, dataclasses.replace(cp, features=feats))
        _fc_run(fc, sp, 60, p=(0.0, 0.0, -0.9), climb=0.5)  # 10 cm low, climbing: airborne after 2 ms
        assert fc.airborne
        assert (fc.position.status().updates > 0) == (law != "pid")
        assert (fc.position_pid.status().updates > 0) == (law == "pid")
        assert fc.position_pid.status().integrating == (law == "pid")


def test_without_the_wrist_sensor_the_contact_force_is_not_read(vehicle):
    sp = Setpoints(
        vehicle=PositionSetpoint(np.array((0.0, 0.0, -1.0))),
        ee=EndEffectorSetpoint(np.array((0.15, 0.0, -0.75)), Z3),
        contact=ContactSetpoint(N_UP, 2.0),
    )
    wrist = FlightController(vehicle, load_controller())
    _fc_run(wrist, sp, 100, f_tip=(0.0, 0.0, -5.0))  # 5 N up in FRD at level: along the normal
    assert wrist.contact_force_meas_n > 4.0 and wrist.in_contact
    blind = FlightController(vehicle, apply_ablation(load_controller(), "thesis"))
    _fc_run(blind, sp, 100, f_tip=(0.0, 0.0, -5.0))  # the same reading, ignored
    assert abs(blind.contact_force_meas_n) < 0.3 and not blind.in_contact
    assert np.all(blind.f_tip_frd_filt == 0.0)  # nothing read into the feedforward either
