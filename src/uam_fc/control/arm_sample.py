"""The arm samples the controller keeps: joints checked, the wrist force judged live or not.

Joints that are not finite numbers: the sample is dropped (counted). A wrist force that is
not finite, or that while pressing repeats the previous sample bit for bit or reads exactly
zero (a frozen or dead sensor: a live one is never that quiet under load), is a bad force
reading: the joints are kept, the force is the last good one, and the force loop holds still
until a good reading comes back (the contact guard trips if none comes within its timeout).
A reading found bad stays bad until it changes. The same sample again (a link repeat) is
ignored.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..messages import ArmState
from ..vectors import finite_floats, floats, same_floats

__all__ = ["screen_arm_sample"]


def screen_arm_sample(arm: ArmState, last: ArmState | None, pressing: bool, force_bad: bool) -> tuple:
    """``(state to keep, force reading bad, samples rejected)`` for the new sample ``arm``
    after ``last`` (the kept state; ``force_bad`` its judgement)."""
    if finite_floats(arm.q, 3) is None or finite_floats(arm.qdot, 3) is None:
        return last, force_bad, 1
    force_ok = finite_floats(arm.f_tip_frd, 3) is not None
    if last is not None and arm.t_s == last.t_s:
        return last, force_bad, 0  # the same sample again: nothing new
    rejected = 0
    if force_ok and (pressing or force_bad) and last is not None:
        fs = tuple(floats(arm.f_tip_frd))
        force_ok = not same_floats(fs, tuple(floats(last.f_tip_frd))) and fs != (0.0, 0.0, 0.0)
    elif not force_ok:
        rejected = 1
    if not force_ok:  # the stored force is always finite: the last good one
        good = last.f_tip_frd if last is not None else np.zeros(3)
        arm = dataclasses.replace(arm, f_tip_frd=np.array(good, dtype=float))
    return arm, not force_ok, rejected
