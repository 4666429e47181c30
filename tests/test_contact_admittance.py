"""The contact admittance on its own: the PI law along the normal against a spring surface
integrated here, the guard's arming by the mission's step, and what a trip does."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uam_fc.control.contact_admittance import ContactAdmittance
from uam_fc.control.contact_guard import BACK_OFF_MAX, BACK_OFF_SPEED, REASONS
from uam_fc.control.params import load_controller
from uam_fc.messages import ContactTask

N_UP = [0.0, 0.0, -1.0]  # a table's normal (NED, out of the surface)
LEVEL = (1.0, 0.0, 0.0, 0.0)
DT = 0.01


def _law(**contact):
    cp = load_controller()
    return ContactAdmittance(dataclasses.replace(cp.contact, **contact))


def _watch(ee):
    return (tuple(ee), LEVEL, False, False)


def _press_on_spring(law, k_n_per_m, f_cmd, n_ticks, p_ref=(0.0, 0.0, 0.0), step=0):
    """The tool follows its reference exactly onto a spring surface at z = 0 (NED, the tool
    inside it at z > 0): ``F = k max(0, z)``. Returns the forces and references."""
    forces, refs = [], []
    f = 0.0
    ee = list(p_ref)
    law.follow_task(ContactTask(step, f_cmd))
    for i in range(n_ticks):
        ee = law.press(i * DT, list(p_ref), N_UP, f, f_cmd, False, DT, _watch(ee))
        f = k_n_per_m * max(0.0, ee[2])
        forces.append(f)
        refs.append(ee)
    return np.array(forces), np.array(refs)


def test_the_pi_law_along_the_normal_is_the_written_one():
    law = _law(chatter_force=0.0)
    p = law.params
    depth = 0.0
    for i, f_meas in enumerate((0.0, 0.4, 1.1, 2.5, 1.9)):
        ref = law.press(i * DT, [0.1, 0.2, 0.0], N_UP, f_meas, 2.0, False, DT, _watch((0.1, 0.2, 0.0)))
        err = 2.0 - f_meas
        depth = min(max(depth + p.force_ki * err * DT, 0.0), p.max_depth)
        assert law.depth_m == pytest.approx(depth, abs=1e-15)
        # pushed along -n, i.e. down into the table (+z NED)
        assert ref == pytest.approx([0.1, 0.2, depth + p.force_kp * err], abs=1e-15)
        assert law.in_contact == (f_meas > p.contact_threshold)


def test_the_force_settles_on_the_command_on_a_spring_surface():
    """A surface the gains suit (loop gain k_p k = 0.6 per tick), the tool placed where it is
    commanded: the integral takes the force to the command, with no steady error."""
    law = _law()
    forces, _ = _press_on_spring(law, 200.0, 3.0, 600)
    assert forces[-100:] == pytest.approx(3.0, abs=0.02)
    assert law.guard.reason == 0


def test_a_bad_reading_holds_the_depth_still():
    law = _law()
    _press_on_spring(law, 2000.0, 3.0, 100)
    depth = law.depth_m
    for i in range(10):
        law.press(1.0 + i * DT, [0.0, 0.0, 0.0], N_UP, 0.0, 3.0, True, DT, _watch((0.0, 0.0, 0.0)))
        assert law.depth_m == depth


def test_a_force_beyond_the_bound_trips_the_guard_which_lets_go_and_backs_off():
    law = _law(max_force=4.0)
    law.follow_task(ContactTask(3, 2.0))
    assert law.guard.armed and law.guard.limit_n == 4.0
    ee = [0.0, 0.0, 0.002]
    law.press(0.0, [0.0, 0.0, 0.0], N_UP, 1.0, 2.0, False, DT, _watch(ee))
    assert law.guard.reason == 0
    law.press(0.01, [0.0, 0.0, 0.0], N_UP, 9.0, 2.0, False, DT, _watch(ee))
    assert REASONS[law.guard.reason] == "force" and law.guard.abort == (3, "force")
    ramp = law.params.abort_ramp_s
    t_end = 0.01 + ramp + 0.05
    ref = law.press(t_end, [0.0, 0.0, 0.0], N_UP, 0.0, 2.0, False, DT, _watch(ee))
    assert law.depth_m == 0.0  # the push ramped out
    assert ref[2] == pytest.approx(-min(BACK_OFF_SPEED * (t_end - 0.01), BACK_OFF_MAX))  # off the table
    # the mission retracts (no plane commanded): the tool stays backed off the last plane
    ref = law.approach(t_end + 1.0, [0.0, 0.0, -0.05], 0.0, False, _watch(ee))
    assert ref[2] == pytest.approx(-0.05 - BACK_OFF_MAX)
    # a held reading fades with the ramp after the trip
    half = 0.01 + 0.5 * ramp
    assert law.fade(half, [2.0, 0.0, -4.0], True) == pytest.approx([1.0, 0.0, -2.0])
    assert law.fade(half, [2.0, 0.0, -4.0], False) == [2.0, 0.0, -4.0]


def test_the_mission_step_arms_and_disarms_the_guard():
    law = _law(max_force=4.0)
    law.follow_task(ContactTask(0, 2.0))
    law.press(0.0, [0.0, 0.0, 0.0], N_UP, 9.0, 2.0, False, DT, _watch((0.0, 0.0, 0.0)))
    assert law.guard.tripped and law.normal_ned == N_UP
    law.follow_task(ContactTask(0, 2.0))  # the same step: still tripped
    assert law.guard.tripped
    law.follow_task(ContactTask(1, 2.0))  # the next one starts untripped, with the tuned gains
    assert not law.guard.tripped and law.chatter.scale == 1.0
    law.follow_task(None)
    assert not law.guard.armed and law.normal_ned is None


def test_an_in_plane_error_beyond_the_bound_trips_while_pressing():
    law = _law()
    law.follow_task(ContactTask(0, 2.0))
    bound = law.params.guard_ee_error
    # an error along the normal is the force loop's; only the in-plane part counts
    law.press(0.0, [0.0, 0.0, 0.0], N_UP, 2.0, 2.0, False, DT, _watch((0.0, 0.0, 10 * bound)))
    assert not law.guard.tripped
    law.press(0.01, [0.0, 0.0, 0.0], N_UP, 2.0, 2.0, False, DT, _watch((0.8 * bound, 0.8 * bound, 0.0)))
    assert REASONS[law.guard.reason] == "ee_error"
