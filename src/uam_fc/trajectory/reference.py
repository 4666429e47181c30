"""What the reference generator starts from and hands out: the start state, the references
the controller tracks at one instant, and the sequencer's status and failures.

Frozen value types (docs/conventions.md for the frames and units): the controller, the
commander, the onboard loop and the logs keep them, so they hold numpy arrays, built once per
reference from the phases' tuples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..messages import ContactSetpoint, ContactTask, EndEffectorSetpoint, PositionSetpoint


@dataclass(frozen=True, slots=True)
class StartState:
    """The state the mission starts from (t = 0), e.g. the first measurements.

    ``p_ned`` (3,) vehicle CoM, m; ``yaw`` rad; ``tool_frd`` (3,) the tool point relative to
    the vehicle CoM in FRD, m (forward kinematics of the measured joint angles).
    """

    p_ned: np.ndarray
    yaw: float
    tool_frd: np.ndarray


@dataclass(frozen=True, slots=True)
class ArmTarget:
    """Body-fixed tool reference: FRD relative to the vehicle CoM; m, m/s, m/s^2."""

    p_frd: np.ndarray
    v_frd: np.ndarray
    a_frd: np.ndarray


@dataclass(frozen=True, slots=True)
class EeReference:
    """World-fixed tool reference in NED; m, m/s, m/s^2."""

    p_ned: np.ndarray
    v_ned: np.ndarray
    a_ned: np.ndarray

    def setpoint(self) -> EndEffectorSetpoint:
        return EndEffectorSetpoint(self.p_ned, self.v_ned)


@dataclass(frozen=True, slots=True)
class Reference:
    """Everything the controller tracks at mission time ``t_s`` (s).

    ``step_index`` (0-based; the last step's once done), ``step_type``, ``phase`` (``move``,
    ``wait``, ``hold``, ``transfer``, ``approach``, ``contact``, ``press``, ``dwell``,
    ``path``, ``release``, ``retract``, ``settle``, ``done``). ``vehicle``: CoM position/velocity/
    acceleration (NED) and yaw (rad), always set; ``yaw_rate`` rad/s. Tool: exactly one of
    ``arm_frd`` (body-fixed) and ``ee`` (NED). ``contact``: plane normal (NED, out of the
    surface) and normal force (N) to apply, from contact detection to the end of ``release``;
    else None. ``ee_tracking``: the tool follows a world-fixed reference (``ee`` is set), so its
    NED tracking error is meaningful. ``done``: the mission is complete (references frozen).
    ``task``: during an ``ee_path`` step, the step and its force for the contact guard.
    """

    t_s: float
    step_index: int
    step_type: str
    phase: str
    vehicle: PositionSetpoint
    yaw_rate: float
    arm_frd: ArmTarget | None
    ee: EeReference | None
    contact: ContactSetpoint | None
    ee_tracking: bool
    done: bool
    task: ContactTask | None = None

    @classmethod
    def vehicle_only(cls, t_s: float, vehicle: PositionSetpoint, kind: str, phase: str = "", step: int = -1):
        """A reference outside a mission plan (a mode's, or waiting): the vehicle's only, the
        arm held; ``step_type`` ``kind``, ``phase`` ``phase`` or ``kind``."""
        return cls(t_s, step, kind, phase or kind, vehicle, 0.0, None, None, None, False, False)


@dataclass(frozen=True, slots=True)
class SequencerFailure:
    """A mission task not done as planned, so that a run never skips one in silence: ``kind``
    ``contact_not_found`` (an ``ee_path`` approach reached ``search_depth`` without contact;
    the path was skipped) or ``timeout`` (a ``wait`` or ``settle`` ran out and the step's
    ``on_timeout`` is ``fail``); mission time ``t_s`` (s) when it was decided, ``step`` index
    and a ``detail`` that names the step (``steps[3] (ee_path): ...``)."""

    kind: str
    t_s: float
    step: int
    detail: str

    def to_dict(self) -> dict:
        """JSON-ready ``{"kind", "t_s", "step", "detail"}``."""
        return {"kind": self.kind, "t_s": float(self.t_s), "step": int(self.step), "detail": self.detail}


@dataclass(frozen=True, slots=True)
class SequencerStatus:
    """Internals for logs: current step/phase and their start times (s), the time contact was
    detected in the current ``ee_path`` (or None), and the warnings so far (e.g. a tolerance
    timeout or an approach that found no contact) and the failures among them."""

    step_index: int
    step_type: str
    phase: str
    step_start_s: float
    phase_start_s: float
    contact_s: float | None
    done: bool
    warnings: tuple[str, ...]
    aborts: tuple[tuple[float, int, str], ...] = ()  # (t_s, step, reason) of each guard abort
    failures: tuple[SequencerFailure, ...] = ()
