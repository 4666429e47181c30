"""The ablation ladder: named feature combinations, each flown against the same missions.

Each preset sets every switch of :class:`~uam_fc.control.params.FeatureParams` that
decides what runs (``airborne_height`` is kept), so a preset means the same whatever
``controller.yaml`` switches on. From the bottom up:

=============  ======  ======  =======  ======  =======  ======
preset         torque  force   integr.  arm ff  contact  wrist
               KF      I&I     (PID)    (RNEA)  ff       sensor
=============  ======  ======  =======  ======  =======  ======
``pd``         off     off     off      off     off      on
``pid``        off     off     on       off     off      on
``kf``         on      off     off      off     off      on
``ii``         off     on      off      off     off      on
``thesis``     on      on      off      off     off      off
``thesis+ff``  on      on      off      on      off      off
``full``       on      on      off      on      on       on
=============  ======  ======  =======  ======  =======  ======

* ``pd``: no estimate and no feedforward; the wrist sensor regulates the contact force.
* ``pid``: the fair baseline, ``pd`` plus PX4's integrator on the position loop
  (:mod:`uam_fc.control.position_pid`).
* ``kf`` / ``ii``: the torque Kalman filter alone / the I&I force estimate alone.
* ``thesis``: the thesis' own configuration, both estimators, no RNEA feedforward and no
  wrist force sensor: the contact force is estimated (sensorless force control,
  :mod:`uam_fc.control.contact_estimate`).
* ``thesis+ff``: ``thesis`` plus the RNEA arm feedforward (still no wrist sensor, so no
  contact feedforward).
* ``full``: everything but the PID integrator on: the default of ``config/controller.yaml``.

Pure data and one function; no I/O.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType

from .params import ControllerParams

__all__ = ["ABLATIONS", "apply_ablation", "ablation_of", "resolve_ablation"]

_SWITCHES = (
    "torque_estimator",
    "force_estimator",
    "position_integrator",
    "arm_feedforward",
    "contact_feedforward",
    "wrist_sensor",
)


def _preset(kf: bool, ii: bool, integ: bool, arm_ff: bool, contact_ff: bool, wrist: bool) -> Mapping[str, bool]:
    return MappingProxyType(dict(zip(_SWITCHES, (kf, ii, integ, arm_ff, contact_ff, wrist))))


#: Preset name -> the feature switches it sets (read-only).
ABLATIONS: Mapping[str, Mapping[str, bool]] = MappingProxyType(
    {
        "pd": _preset(False, False, False, False, False, True),
        "pid": _preset(False, False, True, False, False, True),
        "kf": _preset(True, False, False, False, False, True),
        "ii": _preset(False, True, False, False, False, True),
        "thesis": _preset(True, True, False, False, False, False),
        "thesis+ff": _preset(True, True, False, True, False, False),
        "full": _preset(True, True, False, True, True, True),
    }
)


def _check(name) -> str:
    if name not in ABLATIONS:
        raise ValueError(f"unknown ablation {name!r}; one of: {', '.join(ABLATIONS)}")
    return name


def apply_ablation(cp: ControllerParams, name: str) -> ControllerParams:
    """``cp`` with the feature switches of preset ``name``; everything else (gains,
    ``airborne_height``) unchanged. ``ValueError`` naming the presets for an unknown one."""
    return dataclasses.replace(cp, features=dataclasses.replace(cp.features, **ABLATIONS[_check(name)]))


def ablation_of(features) -> str | None:
    """The name of the preset whose switches ``features`` (a ``FeatureParams``) has, or
    ``None`` if it has none's (what a run records when it was given no preset)."""
    for name, switches in ABLATIONS.items():
        if all(getattr(features, k) == v for k, v in switches.items()):
            return name
    return None


def resolve_ablation(name: str | None, no_estimator: bool = False) -> str | None:
    """The preset a command line asks for: ``--ablation NAME``, with ``--no-estimator`` an
    alias of ``--ablation pd``; ``None`` when neither is given (the controller file's
    switches as they are). ``ValueError`` for an unknown name or for ``--no-estimator``
    with another preset."""
    if no_estimator:
        if name not in (None, "pd"):
            raise ValueError(f"--no-estimator is --ablation pd; it contradicts --ablation {name}")
        return "pd"
    return None if name is None else _check(name)
