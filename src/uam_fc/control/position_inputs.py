"""The position laws' inputs checked and unpacked to floats, shared by the Eq. 7 law
(:mod:`uam_fc.control.position`) and its PID baseline (:mod:`uam_fc.control.position_pid`).

Pure: no I/O, clocks or globals.
"""

from __future__ import annotations

import math

import numpy as np

from ..vectors import as_floats

__all__ = ["position_inputs"]


def position_inputs(p_ned, v_ned, p_d_ned, v_d_ned, a_d_ned, yaw_d, dt, f_ff_ned):
    """The outer-loop inputs as floats: five 3-tuples (``p``, ``v``, ``p_d``, ``v_d``,
    ``a_d``), the feedforward 3-tuple (zeros for ``None``), ``yaw_d`` and ``dt``.
    ``ValueError`` for non-finite inputs, bad shapes or ``dt <= 0`` (both position laws)."""
    px, py, pz = as_floats(p_ned, 3, "p_ned")
    vx, vy, vz = as_floats(v_ned, 3, "v_ned")
    pdx, pdy, pdz = as_floats(p_d_ned, 3, "p_d_ned")
    vdx, vdy, vdz = as_floats(v_d_ned, 3, "v_d_ned")
    adx, ady, adz = as_floats(a_d_ned, 3, "a_d_ned")
    if f_ff_ned is None:
        fx = fy = fz = 0.0
    else:
        fx, fy, fz = as_floats(f_ff_ned, 3, "f_ff_ned")
    yaw_d = float(yaw_d)
    dt = float(dt)
    total = px + py + pz + vx + vy + vz + pdx + pdy + pdz + vdx + vdy + vdz + adx + ady + adz + fx + fy + fz + yaw_d
    if not math.isfinite(total):
        _raise_nonfinite(
            p_ned=p_ned, v_ned=v_ned, p_d_ned=p_d_ned, v_d_ned=v_d_ned, a_d_ned=a_d_ned, f_ff_ned=f_ff_ned, yaw_d=yaw_d
        )
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt must be finite and > 0 s, got {dt}")
    return (px, py, pz), (vx, vy, vz), (pdx, pdy, pdz), (vdx, vdy, vdz), (adx, ady, adz), (fx, fy, fz), yaw_d, dt


def _raise_nonfinite(**inputs):
    for name, v in inputs.items():
        if v is None:
            continue
        if not np.all(np.isfinite(np.asarray(v, dtype=float))):
            raise ValueError(f"{name} must be finite, got {np.asarray(v, dtype=float).tolist()}")
    raise ValueError("inputs must be finite")
