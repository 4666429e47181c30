"""When yaw runs out (issue 13): the mixer's headroom, the attitude law giving up heading and
not tilt, and the flight controller's responses while pressing (the path slows, the lever
shortens, the admittance gains fall while the force chatters)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uam_fc.control.attitude import AttitudeController
from uam_fc.control.chatter import CHATTER_ON, RECOVER_RATE, ChatterScale
from uam_fc.control.params import load_controller
from uam_fc.control.path_rate import PathRate
from uam_fc.flight_controller import FlightController
from uam_fc.geometry import quat_from_euler
from uam_fc.model.mixer import Mixer, yaw_headroom


@pytest.fixture(scope="module")
def hover(vehicle):
    return vehicle.total_mass * vehicle.gravity


def test_yaw_headroom_is_one_without_yaw_zero_at_the_limit_and_negative_beyond(vehicle, hover):
    mixer = Mixer(vehicle)
    assert mixer.mix_floats(hover, 0.0, 0.0, 0.0)[5] == 1.0
    # 4 k_m min(f_hover - f_min, f_max - f_hover), the closed form at hover
    f = hover / 4.0
    k_m = vehicle.motor.torque_coefficient
    avail = 4 * k_m * min(f - mixer.f_min, mixer.f_max - f)
    for tz in (0.5 * avail, -0.5 * avail):
        _, achieved, yaw_lim, _, _, headroom = mixer.mix_floats(hover, 0.0, 0.0, tz)
        assert not yaw_lim and headroom == pytest.approx(0.5)
    _, achieved, yaw_lim, _, _, headroom = mixer.mix_floats(hover, 0.0, 0.0, 1.5 * avail)
    assert yaw_lim and achieved[3] == pytest.approx(avail, rel=1e-9)
    assert headroom == pytest.approx(-0.5)
    assert mixer.mix_floats(hover, 0.0, 0.0, 10.0)[5] == -1.0  # floored
    # roll/pitch come first: a large roll torque leaves less yaw
    assert mixer.mix_floats(hover, 1.5, 0.0, 0.5 * avail)[5] < 0.5
    assert yaw_headroom(0.5 * avail, avail) == pytest.approx(0.5)


def test_attitude_law_gives_up_heading_beyond_the_bound_and_keeps_tilt():
    law = AttitudeController()
    psi_max = law.params.yaw_error_max
    zero = (0.0, 0.0, 0.0)
    level = np.array((1.0, 0.0, 0.0, 0.0))
    # a heading error within the bound: the thesis' law, untouched
    law.update(quat_from_euler(0.0, 0.0, 0.2), zero, level, zero)
    assert not law.yaw_given_up
    # beyond it: the yaw torque is the law's at the bound
    big = law.update(quat_from_euler(0.0, 0.0, 2.0), zero, level, zero)
    assert law.yaw_given_up
    at_bound = law.update(quat_from_euler(0.0, 0.0, psi_max), zero, level, zero)
    assert big.torque_frd[2] == pytest.approx(at_bound.torque_frd[2], rel=1e-9)
    # a 0.1 rad tilt error with the heading 2.5 rad off: the tilt torque is about that of the
    # same tilt error with no heading error (cos(psi_max / 2) = 0.98 of it), where without the
    # bound it would be cos(1.25) = 0.32 of it
    pure = law.update(level, zero, quat_from_euler(0.1, 0.0, 0.0), zero)
    far = law.update(quat_from_euler(0.0, 0.0, 2.5), zero, quat_from_euler(0.1, 0.0, 0.0), zero)
    assert law.yaw_given_up
    assert np.linalg.norm(far.torque_frd[:2]) == pytest.approx(np.linalg.norm(pure.torque_frd[:2]), rel=0.05)


def _fc(vehicle, **contact):
    cp = load_controller()
    cp = dataclasses.replace(cp, contact=dataclasses.replace(cp.contact, **contact))
    return FlightController(vehicle, cp)


def test_path_rate_follows_the_yaw_headroom(vehicle):
    slow = load_controller().contact.yaw_slow_headroom
    pr = PathRate(slow)
    for _ in range(100):
        pr.update(0.6, 0.002)
    assert pr.rate == 1.0 and pr.headroom == 0.6
    for hr, rate in ((0.5 * slow, 0.5), (0.0, 0.0), (-0.7, 0.0), (0.9, 1.0)):
        for _ in range(500):  # 1 s: the 50 ms filter has settled
            pr.update(hr, 0.002)
        assert pr.rate == pytest.approx(rate, abs=1e-6)
    assert pr.update(-1.0, 0.002) == 1.0  # one bad tick does not stop the path
    # the controller hands it on in its feedback
    fc = _fc(vehicle)
    assert fc.feedback.path_rate == 1.0 and fc.feedback.yaw_headroom == 1.0


def test_admittance_gains_fall_while_the_force_chatters_and_recover():
    thr, smin = 0.3, 0.1
    c = ChatterScale()
    for k in range(40):  # the measured force steps +-1 N on alternate ticks
        c.update(2.0 + (1.0 if k % 2 else -1.0), True, 0.01, thr, smin)
    assert c.chatter > CHATTER_ON and c.scale < 0.5
    low = c.scale
    for _ in range(200):  # a steady force: no chatter, the gains recover at RECOVER_RATE
        c.update(2.0, True, 0.01, thr, smin)
    assert c.chatter < 0.01 and low < c.scale < low + RECOVER_RATE * 2.0 + 1e-9
    for _ in range(5000):
        c.update(2.0, True, 0.01, thr, smin)
    assert c.scale == 1.0
    smooth = ChatterScale()
    for k in range(100):  # noise below chatter_force changes nothing
        assert smooth.update(2.0 + 0.05 * math.sin(k), True, 0.01, thr, smin) == 1.0
    off = ChatterScale()
    for k in range(40):  # chatter_force 0: off
        assert off.update(2.0 + (1.0 if k % 2 else -1.0), True, 0.01, 0.0, smin) == 1.0
    floor = ChatterScale()
    for k in range(400):
        floor.update(2.0 + (1.0 if k % 2 else -1.0), True, 0.01, thr, smin)
    assert floor.scale == smin
    bad = ChatterScale()
    for k in range(40):  # bad readings are not compared
        assert bad.update(2.0 + (1.0 if k % 2 else -1.0), k % 2 == 0, 0.01, thr, smin) == 1.0
