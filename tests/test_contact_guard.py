"""The contact guard (uam_fc.control.contact_guard): every trip reason, the latch, the ramps."""

import dataclasses

import pytest

from uam_fc.control.contact_guard import REASONS, ContactGuard, GuardInput, force_limit
from uam_fc.control.params import controller_from_dict

P = controller_from_dict({}).contact


def _input(t, **kw):
    base = dict(
        t_s=t,
        force_n=2.0,
        force_ok=True,
        pressing=True,
        force_cmd_n=2.0,
        in_contact=True,
        ee_error_m=0.0,
        yaw_limited=False,
        rp_limited=False,
        tilt_rad=0.05,
    )
    base.update(kw)
    return GuardInput(**base)


def _run(guard, t0, t1, dt=0.01, **kw):
    """Feed ticks from t0 to t1 (exclusive); returns the first trip time or None."""
    t = t0
    while t < t1 - 1e-12:
        if guard.update(_input(t, **kw), 0.004):
            return t
        t = round(t + dt, 9)
    return None


def test_force_limit_rule_and_override():
    assert force_limit(1.0, 0.0) == 3.0  # F + 2 N above 2 F for small forces
    assert force_limit(5.0, 0.0) == 10.0  # 2 F for large ones
    assert force_limit(5.0, 7.5) == 7.5  # contact.max_force set


def test_quiet_pressing_never_trips():
    g = ContactGuard(P)
    g.arm(5, 2.0)
    assert _run(g, 0.0, 5.0) is None
    assert not g.tripped and g.abort is None


@pytest.mark.parametrize(
    "kw, reason, t_trip",
    [
        (dict(force_n=4.01), "force", 0.0),  # limit max(4, 4) = 4 N
        (dict(ee_error_m=0.031), "ee_error", 0.0),
        (dict(tilt_rad=0.61), "tilt", 0.0),
        (dict(yaw_limited=True), "saturation", 0.51),  # first tick past 0.5 s
        (dict(rp_limited=True), "saturation", 0.51),
        (dict(force_ok=False), "force_lost", 0.11),
        (dict(in_contact=False, force_n=0.0), "contact_lost", 0.51),
    ],
)
def test_each_reason_trips(kw, reason, t_trip):
    g = ContactGuard(P)
    g.arm(5, 2.0)
    t = _run(g, 0.0, 2.0, **kw)
    assert t == pytest.approx(t_trip, abs=1e-9)
    assert g.reason_name == reason and g.abort == (5, reason)
    assert REASONS[g.reason] == reason


def test_durations_restart_when_the_condition_clears():
    g = ContactGuard(P)
    g.arm(1, 2.0)
    for k in range(200):  # saturated 0.4 s of every 0.5 s: never 0.5 s in a row
        t = k * 0.01
        assert not g.update(_input(t, yaw_limited=(k % 50) < 40), 0.0)


def test_not_pressing_ignores_tracking_and_contact_loss():
    g = ContactGuard(P)
    g.arm(1, 3.0)  # approach: no contact setpoint yet
    assert _run(g, 0.0, 2.0, pressing=False, ee_error_m=0.2, in_contact=False, force_n=0.0, force_cmd_n=0.0) is None
    assert _run(g, 2.0, 2.5, pressing=False, force_n=5.99) is None  # limit max(6, 5) = 6 N
    assert _run(g, 2.5, 3.0, pressing=False, force_n=6.01) == pytest.approx(2.5)  # holds on the approach too


def test_trip_latches_ramps_force_and_depth_and_resets_on_a_new_step():
    g = ContactGuard(P)
    g.arm(3, 2.0)
    g.update(_input(1.0, force_n=4.5, force_cmd_n=2.0), 0.006)
    assert g.tripped and g.t_trip == 1.0
    # the ramp: linear from the values at the trip to 0 over abort_ramp_s (0.2 s)
    assert g.force_cap(1.0, 2.0) == 2.0
    assert g.force_cap(1.1, 2.0) == pytest.approx(1.0)
    assert g.force_cap(1.2, 2.0) == pytest.approx(0.0, abs=1e-12) and g.force_cap(5.0, 2.0) == 0.0
    assert g.depth_cap(1.1, 0.01) == pytest.approx(0.003)
    assert g.depth_cap(1.25, 0.01) == 0.0
    # latched: a quiet tick of the same step does not clear it, a repeat arm() neither
    g.update(_input(1.3), 0.0)
    g.arm(3, 2.0)
    assert g.reason_name == "force"
    g.arm(4, 2.0)  # the next contact step starts afresh
    assert not g.tripped and g.force_cap(2.0, 2.0) == 2.0 and g.depth_cap(2.0, 0.01) == 0.01
    g.disarm()
    assert not g.armed and g.update(_input(3.0, force_n=100.0), 0.0) == 0


def test_params_change_the_bounds():
    p = dataclasses.replace(P, max_force=2.5, guard_ee_error=0.01, abort_ramp_s=0.0)
    g = ContactGuard(p)
    g.arm(0, 2.0)
    assert g.limit_n == 2.5
    assert g.update(_input(0.0, ee_error_m=0.011), 0.01) == REASONS.index("ee_error")
    assert g.force_cap(0.0, 2.0) == 0.0 and g.depth_cap(0.0, 0.01) == 0.0  # no ramp: at once
