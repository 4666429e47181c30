"""Wrist force sensor handling: tool load compensation, free-air tare, bias tracking.

The wrist force/torque sensor sits on link 3 (``vehicle.arm.wrist``, axes along frame 3's)
and carries the tool beyond it. Its reading, rotated into FRD (``ArmState.f_tip_frd``), is
the force the tool exerts on the wrist (:class:`uam_fc.config.WristParams`)::

    f_read = F_env + m_tool (g - a_c) + R_frd_3 b_3 + noise

``F_env`` the environment's force on the tool (what the contact loop wants), ``a_c`` the
inertial acceleration of the tool's CoM, ``b_3`` the sensor's bias (a constant plus a slow
drift, in the SENSOR frame: it turns with the joints). :meth:`WristFt.update` returns the
contact force ``F_env_hat = f_read - load_hat - R_frd_3 b_hat``.

Tool load (``compensate_tool``). With ``s`` the specific force at the vehicle CoM (FRD,
the accelerometer as the controller low-passes it: ``a_cm - g``), ``omega``/``omegadot`` the
body rate and its derivative, ``r`` the tool CoM relative to the vehicle CoM (FRD) and
``r'``, ``r''`` its derivatives in the body frame from the joint motion::

    g - a_c = -(s + omegadot x r + omega x (omega x r) + 2 omega x r' + r'')
    r'  = sum_j qdot_j z_j x (r - o_j)
    r'' = sum_j qddot_j z_j x (r - o_j) + qdot_j ((W_{j-1} x z_j) x (r - o_j) + z_j x (r' - o'_j))

(joint j turns about ``z_j`` through ``o_j``, FRD; ``W_{j-1} = sum_{k<j} qdot_k z_k``,
``o'_j = sum_{k<j} qdot_k z_k x (o_j - o_k)``), computed as the RNEA (Eqs. 3-4) of the
arm carrying only the tool, whose force on the vehicle is that load. ``qdot`` is the measured joint rate,
``qddot`` the controller's joint acceleration reference, ``omegadot`` the backward
difference of the body rate between two updates, low-passed (time constant ``tau_s`` of
the caller's force filter). Sizes on mission 2 (tool 0.04 kg at 0.3 m; truth, 100 Hz):
weight 0.39 N; ``m omegadot x r`` 10 mN RMS (p99 34 mN); ``m r''`` 11-15 mN RMS (p99 44 mN);
``m omega x (omega x r)`` 0.2 mN; ``m 2 omega x r'`` 0.5 mN. Neglected: the tool's rotational
inertia (it enters only the torque channels, which are not used); the lag between the force
sample and the IMU (a few ms; the load changes at the arm's pace); the accelerometer bias
(``m_tool b_a``: 2 mN at 0.05 m/s^2, and its constant part is tared away); the servo's lag
behind ``qddot`` (``m r''`` is 15 mN RMS in all).

Tare (``tare``). On the ground before take-off (the flight controller passes ``step`` -1
there: the start-up zero, which a flight without contact steps keeps), and while a contact
step is armed (its ``ContactTask``, from the approach on)
and no plane is commanded, the force reading is good, every joint turns slower than
``tare_max_joint_speed`` and (once this step has a tare) no contact is detected, the
residual ``R_frd_3^T (f_read - load_hat)`` (sensor frame) is averaged in blocks of
``tare_guard`` s. A block counts if its residual spans less than ``tare_max_spread`` N on
every axis; the first block of each free run is dropped (the tool may still be leaving a
surface), and so is the newest complete block (the onset of a contact the detector has not
yet seen stays out). The bias is the mean of the counted blocks within the ``tare_window``
s before that: free air right before the contact. It is held while pressing and between
steps (it lives in the sensor frame, so it stays right when the joints move).

Bias tracking (``track_bias``). While pressing, the vehicle itself weighs the contact
force: the I&I estimate ``d_hat`` (N, NED) sees every force the position law's model does
not explain, so against its free-air value ``d_0`` (averaged over the same blocks as the
tare) the environment's force on the tool is ``F_hat = (d_hat - d_0) + [R f_ff]`` (``f_ff``
the wrist force the arm feedforward fed in, when ``contact_feedforward`` is on). The bias
estimate moves along the plane normal ``n`` by ``track_rate ((R f - F_hat) . n)`` N/s,
rate-limited to ``track_max_rate`` N/s and to ``track_max`` N from the tare; ``d_hat``
lags its force by ``1 / estimator_rate`` (0.67 s), so ``track_rate`` stays well below that
rate. Only the normal part is tracked: in the plane the same residual carries the
friction, path accelerations and wind. Tracking pays where the bias drifts and costs a
little where it does not; a faster ``track_rate`` narrows the margin to the I&I rate.

Pure: no I/O, clocks, globals or logging; plain floats on the hot path (docs/conventions.md).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..config import LinkParams, WristParams
from ..model.arm import Arm
from .param_table import section_dataclass

__all__ = ["WristFtParams", "WristFtStatus", "WristFt"]


@dataclass(frozen=True, slots=True)
@section_dataclass("wrist_ft")
class WristFtParams:
    """Wrist force sensor handling (see the module docstring).

    ``compensate_tool``: subtract the tool's predicted weight and inertia; ``tare``: take the
    sensor bias from free air before each contact; ``track_bias``: correct it along the
    plane normal while pressing from the I&I force estimate. Tare: ``tare_window`` (s) of
    averaging, in blocks of ``tare_guard`` (s, also the newest stretch left out), joints
    below ``tare_max_joint_speed`` (rad/s), blocks spanning less than ``tare_max_spread`` (N).
    Tracking: ``track_rate`` (1/s), ``track_max_rate`` (N/s), ``track_max`` (N from the tare).
    """

    compensate_tool: bool
    tare: bool
    track_bias: bool
    tare_window: float
    tare_guard: float
    tare_max_joint_speed: float
    tare_max_spread: float
    track_rate: float
    track_max_rate: float
    track_max: float


@dataclass(frozen=True, slots=True)
class WristFtStatus:
    """Internals after the last update. ``load_frd`` (N): predicted tool load; ``bias_sensor``
    (N, sensor frame) and ``bias_frd`` (N, FRD): the bias subtracted; ``tare_blocks``: blocks
    behind the tare in effect (0: none this step); ``tared``: a tare was taken this step;
    ``track_n`` (N): the tracked correction along the normal since the tare; ``free``: this
    update fed the tare."""

    load_frd: tuple
    bias_sensor: tuple
    bias_frd: tuple
    tare_blocks: int
    tared: bool
    track_n: float
    free: bool


_Z3 = (0.0, 0.0, 0.0)


class WristFt:
    """See the module docstring. ``wrist``: the controller's ``vehicle.arm.wrist`` (None: a
    massless tool: nothing to compensate); ``arm``: the controller's arm model."""

    def __init__(self, params: WristFtParams, wrist: WristParams | None, arm: Arm):
        self.arm = arm
        self._m = 0.0 if wrist is None else float(wrist.tool_mass)
        self._tool_arm = None  # the arm's kinematics carrying only the tool (None: no tool mass)
        if self._m > 0.0:
            ap = arm.params
            tool = LinkParams(
                self._m, np.asarray(wrist.tool_com, dtype=float), np.asarray(wrist.tool_inertia, dtype=float)
            )
            links = (dataclasses.replace(ap.links[0], mass=0.0), dataclasses.replace(ap.links[1], mass=0.0), tool)
            self._tool_arm = Arm(dataclasses.replace(ap, links=links))
        self.set_params(params)
        self.reset()

    @property
    def tool_mass(self) -> float:
        """The tool's mass the reading is compensated for (kg; 0 for a massless tool)."""
        return self._m

    def set_params(self, params: WristFtParams) -> None:
        self.params = params
        self._block_s = float(params.tare_guard)
        self._n_blocks = max(1, int(round(params.tare_window / params.tare_guard)))

    def reset(self) -> None:
        """Forget the bias, the tare blocks and the rate history."""
        self._bias = [0.0, 0.0, 0.0]  # sensor frame
        self._bias_tare = [0.0, 0.0, 0.0]
        self._load = None  # (tool load FRD, sensor frame) of the last update that computed them
        self._d0 = None  # free-air I&I force of the tare in effect, NED
        self._step = None
        self._tared = False
        self._tare_blocks = 0
        self._track_n = 0.0
        self._blocks: list = []  # complete blocks: (mean residual (3), mean d_hat (3))
        self._acc = None  # the block being filled: [t, n, sum r(3), sum d(3), min r(3), max r(3)]
        self._run_blocks = 0  # complete blocks of the current free run
        self._omega_prev = None
        self._omegadot = [0.0, 0.0, 0.0]
        self._status = WristFtStatus(_Z3, _Z3, _Z3, 0, False, 0.0, False)

    def status(self) -> WristFtStatus:
        return self._status

    # ------------------------------------------------------------------------------
    def tool_load(self, q, qdot, qddot, omega_frd, omegadot_frd, specific_force_frd) -> tuple:
        """``m_tool (g - a_c)`` in FRD (N) and ``R_frd_3`` (row-major 9-tuple) for joint angles
        ``q``, rates ``qdot``, accelerations ``qddot`` (rad, rad/s, rad/s^2), body rate
        ``omega_frd`` (rad/s), its derivative ``omegadot_frd`` (rad/s^2) and the specific force
        at the vehicle CoM ``specific_force_frd`` (m/s^2, FRD). Sequences of 3 floats.

        The RNEA (Eqs. 3-4) of the arm carrying nothing but the tool (links 1-2 massless, link
        3 the tool): the force it exerts on the vehicle is the tool's load on what holds it,
        the formula of the module docstring (``tests/test_wrist_ft.py`` checks it against that
        formula written out in the body frame)."""
        q = tuple(float(v) for v in q)
        M = self.arm._chain(q)[0][2]
        if self._tool_arm is None:
            return _Z3, M
        w = self._tool_arm.inverse_dynamics_tuple(q, qdot, qddot, omega_frd, omegadot_frd, specific_force_frd)
        return (w[3], w[4], w[5]), M

    # ------------------------------------------------------------------------------
    def update(
        self,
        t_s: float,
        f_read_frd,
        q,
        qdot,
        qddot,
        omega_frd,
        specific_force_frd,
        *,
        force_ok: bool,
        step: int | None,
        pressing: bool,
        in_contact: bool,
        d_hat_ned=None,
        R_ned_frd=None,
        normal_ned=None,
        f_ff_frd=None,
        tau_s: float = 0.02,
        dt: float = 0.01,
        refresh_load: bool = True,
    ) -> tuple:
        """The contact force (FRD, N, 3 floats): ``f_read_frd - load - R_frd_3 b``.

        ``t_s`` s; ``f_read_frd`` the wrist reading (FRD, N; the last good one if
        ``force_ok`` is False: then nothing is learnt from it); ``q``, ``qdot`` the arm state,
        ``qddot`` the joint acceleration reference; ``omega_frd`` rad/s; ``specific_force_frd``
        m/s^2. ``step``: the armed contact step (``ContactTask.step``) or None; ``pressing``:
        a plane is commanded; ``in_contact``: the controller's detector (last tick).
        Tracking inputs (None: no tracking this update): ``d_hat_ned`` (N) the I&I force
        estimate, ``R_ned_frd`` (row-major 9-tuple), ``normal_ned`` (unit, out of the
        surface), ``f_ff_frd`` (N) the wrist force the feedforward uses (None: not fed
        forward). ``tau_s`` s: low-pass of the body-rate derivative; ``dt`` s since the last
        update. ``refresh_load`` False: the tool load (and sensor frame) of the last update
        that computed them is reused (the wrist's samples between arm ticks: the load's inverse
        dynamics at the arm rate, the reading at the sensor's)."""
        p = self.params
        w = [float(v) for v in omega_frd]
        if self._omega_prev is not None and dt > 0.0:
            k = min(1.0, dt / max(tau_s, 1e-6))
            op, od = self._omega_prev, self._omegadot
            self._omegadot = [od[i] + k * ((w[i] - op[i]) / dt - od[i]) for i in range(3)]
        self._omega_prev = w
        if not refresh_load and self._load is not None:
            load, M = self._load
        elif p.compensate_tool:
            load, M = self._load = self.tool_load(q, qdot, qddot, w, self._omegadot, specific_force_frd)
        else:
            load, M = self._load = _Z3, self.arm._chain(tuple(float(v) for v in q))[0][2]
        f = [float(v) for v in f_read_frd]
        res_frd = (f[0] - load[0], f[1] - load[1], f[2] - load[2])
        if step != self._step:  # a new contact step (or none): a new tare before its contact
            self._step = step
            self._tared = False
            self._d0 = None
            self._blocks = []
            self._acc = None
            self._run_blocks = 0
        qd = [abs(float(v)) for v in qdot]
        free = (
            step is not None
            and not pressing
            and force_ok
            and max(qd) <= p.tare_max_joint_speed
            and not (self._tared and in_contact)
        )
        if free:
            # residual in the sensor frame: R_frd_3^T res
            rs = (
                M[0] * res_frd[0] + M[3] * res_frd[1] + M[6] * res_frd[2],
                M[1] * res_frd[0] + M[4] * res_frd[1] + M[7] * res_frd[2],
                M[2] * res_frd[0] + M[5] * res_frd[1] + M[8] * res_frd[2],
            )
            self._accumulate(t_s, rs, d_hat_ned)
        else:
            self._acc = None
            self._run_blocks = 0
        # tracking while pressing
        if (
            p.track_bias
            and pressing
            and in_contact
            and force_ok
            and self._tared
            and self._d0 is not None
            and d_hat_ned is not None
            and R_ned_frd is not None
            and normal_ned is not None
        ):
            R = R_ned_frd
            n = [float(v) for v in normal_ned]
            b = self._bias
            bf = (
                M[0] * b[0] + M[1] * b[1] + M[2] * b[2],
                M[3] * b[0] + M[4] * b[1] + M[5] * b[2],
                M[6] * b[0] + M[7] * b[1] + M[8] * b[2],
            )
            fc = (res_frd[0] - bf[0], res_frd[1] - bf[1], res_frd[2] - bf[2])  # this update's force
            fn = [
                R[0] * fc[0] + R[1] * fc[1] + R[2] * fc[2],
                R[3] * fc[0] + R[4] * fc[1] + R[5] * fc[2],
                R[6] * fc[0] + R[7] * fc[1] + R[8] * fc[2],
            ]
            d0 = self._d0
            est = [float(d_hat_ned[i]) - d0[i] for i in range(3)]
            if f_ff_frd is not None:
                g = [float(v) for v in f_ff_frd]
                est = [est[i] + R[3 * i] * g[0] + R[3 * i + 1] * g[1] + R[3 * i + 2] * g[2] for i in range(3)]
            e_n = sum((fn[i] - est[i]) * n[i] for i in range(3))
            step_n = p.track_rate * e_n * dt
            lim = p.track_max_rate * dt
            step_n = min(max(step_n, -lim), lim)
            new = min(max(self._track_n + step_n, -p.track_max), p.track_max)
            step_n = new - self._track_n
            self._track_n = new
            # the normal in the sensor frame: R_frd_3^T R^T n
            nf = (
                R[0] * n[0] + R[3] * n[1] + R[6] * n[2],
                R[1] * n[0] + R[4] * n[1] + R[7] * n[2],
                R[2] * n[0] + R[5] * n[1] + R[8] * n[2],
            )
            ns = (
                M[0] * nf[0] + M[3] * nf[1] + M[6] * nf[2],
                M[1] * nf[0] + M[4] * nf[1] + M[7] * nf[2],
                M[2] * nf[0] + M[5] * nf[1] + M[8] * nf[2],
            )
            self._bias = [b[0] + step_n * ns[0], b[1] + step_n * ns[1], b[2] + step_n * ns[2]]
        b = self._bias
        bf = (
            M[0] * b[0] + M[1] * b[1] + M[2] * b[2],
            M[3] * b[0] + M[4] * b[1] + M[5] * b[2],
            M[6] * b[0] + M[7] * b[1] + M[8] * b[2],
        )
        out = (res_frd[0] - bf[0], res_frd[1] - bf[1], res_frd[2] - bf[2])
        self._status = WristFtStatus(load, tuple(b), bf, self._tare_blocks, self._tared, self._track_n, free)
        return out

    def _accumulate(self, t_s: float, rs, d_hat_ned) -> None:
        """One free sample into the current block; a complete block may give a new tare."""
        d = None if d_hat_ned is None else tuple(float(v) for v in d_hat_ned)
        acc = self._acc
        if acc is None:
            self._acc = [t_s, 1, list(rs), None if d is None else list(d), list(rs), list(rs)]
            return
        acc[1] += 1
        if d is None:
            acc[3] = None  # a block without the I&I force all through gives no d_0
        elif acc[3] is not None:
            acc[3] = [acc[3][0] + d[0], acc[3][1] + d[1], acc[3][2] + d[2]]
        for i in range(3):
            acc[2][i] += rs[i]
            acc[4][i] = min(acc[4][i], rs[i])
            acc[5][i] = max(acc[5][i], rs[i])
        if t_s - acc[0] < self._block_s - 1e-9:
            return
        self._acc = None
        self._run_blocks += 1
        n = acc[1]
        quiet = all(acc[5][i] - acc[4][i] <= self.params.tare_max_spread for i in range(3))
        if self._run_blocks == 1 or not quiet:
            return  # a free run's first block (maybe leaving a surface), or a bump
        self._blocks.append((tuple(v / n for v in acc[2]), None if acc[3] is None else tuple(v / n for v in acc[3])))
        keep = self._n_blocks + 1
        if len(self._blocks) > keep:
            del self._blocks[0]
        used = self._blocks[:-1]  # the newest complete block stays out
        if not used:
            return
        k = len(used)
        mean_r = [sum(b[0][i] for b in used) / k for i in range(3)]
        if all(b[1] is not None for b in used):
            self._d0 = [sum(b[1][i] for b in used) / k for i in range(3)]
        else:
            self._d0 = None  # no free-air I&I force to track against
        self._tare_blocks = k
        self._tared = True
        self._track_n = 0.0
        if self.params.tare:
            self._bias = mean_r
            self._bias_tare = list(mean_r)
