"""MAVLink mission items into a uam-fc :class:`~uam_fc.mission.MissionPlan`.

Pure: no I/O, no clocks. :func:`items_to_plan` turns a flight plan, the
:class:`~uam_fc.gcs.mission_wire.MissionItem` list of an upload, into the steps
:class:`uam_fc.trajectory.MissionSequencer` flies, in the local NED frame whose origin is
``home`` (see :mod:`uam_fc.gcs.geo`).

Supported items (PX4 multicopter semantics, ``src/modules/navigator/mission.cpp``):

* ``MAV_CMD_NAV_TAKEOFF``: climb vertically to ``z`` (NaN or 0: ``commander.takeoff_alt``
  above home); then, if the item has a horizontal position (``x, y`` not both 0) more than
  the acceptance radius away, or a yaw (``param4`` deg, NaN = keep), fly there. Flown while
  airborne (mission started in the air) it is a waypoint, as in PX4.
* ``MAV_CMD_NAV_WAYPOINT``: goto ``(x, y, z)``; ``param1`` hold time (s) -> a hold after the
  goto; ``param2`` acceptance radius (m, <= 0 or NaN: ``commander.acceptance_radius``);
  ``param4`` yaw (deg, NaN: keep the current yaw).
* ``MAV_CMD_NAV_LOITER_TIME``: goto the position (``x, y`` both 0: stay where the vehicle is),
  then hold ``param1`` s. ``param4`` (xtrack) is not used as a yaw.
* ``MAV_CMD_NAV_LAND``: with a horizontal position, fly there at the current altitude first;
  then descend to the ground: the z the last takeoff started from (``LandStep.ground_z``
  None), or home (z = 0) when the plan has no takeoff before it.
* ``MAV_CMD_NAV_RETURN_TO_LAUNCH``: climb vertically to ``max(current, commander.rtl_alt)``,
  fly home horizontally, land at home: on the z the last takeoff started from when it started
  within the acceptance radius of home (``ground_z`` None: robust to where the CoM rests),
  else at z = 0.
* ``MAV_CMD_NAV_DELAY`` (MAVSDK's ``loiter_time_s``): hold ``param1`` s while airborne.
* ``MAV_CMD_DO_CHANGE_SPEED``: ``param1`` 0/1 horizontal (air/ground) speed, 2 climb, 3
  descent speed; ``param2`` m/s (-1 or NaN: no change, -2: back to the commander default),
  for the legs that follow.
* "No-op" DO items that MAVSDK's mission plugin emits only when a gimbal field is set are
  accepted and ignored when their parameters are unset: ``DO_MOUNT_CONTROL`` with NaN pitch
  and yaw, ``DO_GIMBAL_MANAGER_PITCHYAW`` with NaN pitch and yaw,
  ``DO_GIMBAL_MANAGER_CONFIGURE`` with params 1-4 all -1/NaN, and any other ``MAV_CMD_DO_*``
  whose params 1-4 are all NaN. Anything else is refused (``MAV_MISSION_UNSUPPORTED``).

On the ground (mission start with ``start_on_ground``, or after a land) a flying item that is
not a takeoff gets an implicit takeoff first, to the item's altitude but at least
``commander.takeoff_alt`` above the ground (PX4 ``calculate_takeoff_altitude``). Land, RTL and
delay items on the ground are refused (``MAV_MISSION_INVALID``). ``autocontinue`` is not
honoured (every item continues, as PX4 multicopters do); ``current`` is ignored.

Frames: ``MAV_FRAME_GLOBAL[_INT]`` (``z`` AMSL), ``MAV_FRAME_GLOBAL_RELATIVE_ALT[_INT]``
(``z`` above home), ``MAV_FRAME_LOCAL_NED`` (``x, y`` north/east m*1e4, ``z`` down m, origin
home), ``MAV_FRAME_MISSION`` for items without a position. ``x, y`` of every global frame are
read as degE7 (what PX4 does for MISSION_ITEM_INT, whatever the ``_INT`` suffix).

Every leg is a straight min-jerk :class:`~uam_fc.mission.GotoStep` at the cruise speed,
capped so that its vertical component stays within the climb / descent speed, with peak
acceleration ``commander.accel``, a ``tolerance`` of the acceptance radius and a
``timeout`` of :data:`SETTLE_TIMEOUT_S`: a step ends once its profile has ended and the
vehicle is within the radius.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from ..control.params import CommanderParams
from ..mission import GotoStep, HoldStep, LandStep, MissionPlan, TakeoffStep
from .geo import GeoHome, ned_from_global
from .mission_wire import MissionItem, MissionItemError, command_name, frame_name, item_error

__all__ = [
    "MissionConversion",
    "items_to_plan",
    "MAX_DISTANCE_M",
    "MIN_ALT_BELOW_HOME_M",
    "MAX_SPEED_M_S",
    "SETTLE_TIMEOUT_S",
]

MAX_DISTANCE_M = 10_000.0  # horizontal distance from home beyond which an item is refused
MIN_ALT_BELOW_HOME_M = 1.0  # targets lower than home - this are refused
MAX_SPEED_M_S = 10.0  # DO_CHANGE_SPEED limit (the commander's cruise_speed limit)
SETTLE_TIMEOUT_S = 10.0  # s a leg waits for the acceptance radius before moving on

_GLOBAL_AMSL = frozenset((mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT))
_GLOBAL_REL = frozenset((mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT))
_LOCAL_NED = frozenset((mavlink.MAV_FRAME_LOCAL_NED,))
_POSITION_FRAMES = _GLOBAL_AMSL | _GLOBAL_REL | _LOCAL_NED


@dataclass(frozen=True, slots=True)
class MissionConversion:
    """A converted flight plan.

    ``plan``: the steps to fly; ``step_seq[i]``: the seq of the mission item plan step ``i``
    belongs to (the flight mode reports ``MISSION_CURRENT = step_seq[i]`` while step ``i``
    runs and ``MISSION_ITEM_REACHED(seq)`` when an item's last step completes, see
    :meth:`completed_item`); ``item_count``: number of mission items converted.
    """

    plan: MissionPlan
    step_seq: tuple[int, ...]
    item_count: int

    def completed_item(self, step_index: int) -> int | None:
        """The seq of the item whose last step is ``step_index`` (report it reached when that
        step ends), or None when the item has further steps."""
        if not 0 <= step_index < len(self.step_seq):
            raise IndexError(f"step_index must be in [0, {len(self.step_seq)}), got {step_index}")
        seq = self.step_seq[step_index]
        last = step_index + 1 == len(self.step_seq) or self.step_seq[step_index + 1] != seq
        return seq if last else None


def _frozen_vec(p) -> np.ndarray:
    a = np.array([float(p[0]), float(p[1]), float(p[2])])
    a.setflags(write=False)
    return a


class _Converter:
    """Walks the items keeping where the vehicle is (reference position at the end of the
    previous step: ``ne`` (n, e) or None if unknown, ``d`` or None) and whether it flies."""

    def __init__(self, home: GeoHome, cp: CommanderParams, start_on_ground: bool, start_p_ned):
        self.home, self.cp = home, cp
        if start_p_ned is None and start_on_ground:
            start_p_ned = (0.0, 0.0, 0.0)
        if start_p_ned is not None:
            p = [float(v) for v in start_p_ned]
            if len(p) != 3 or not all(math.isfinite(v) for v in p):
                raise ValueError(f"start_p_ned must be 3 finite numbers (m, NED from home), got {start_p_ned!r}")
            self.ne, self.d = (p[0], p[1]), p[2]
        else:
            self.ne, self.d = None, None
        self.airborne = not start_on_ground
        self.took_off = False  # a takeoff step exists (LandStep.ground_z None is then defined)
        self.landed = False  # a land step exists
        self.takeoff_ground_d = self.d  # NED down of the ground the last takeoff started from
        self.takeoff_ne = None  # (n, e) where it started, None if unknown
        self.cruise, self.climb, self.descent = cp.cruise_speed, cp.climb_speed, cp.land_speed
        self.steps: list = []
        self.step_seq: list[int] = []

    # -- item fields --------------------------------------------------------------------
    def horizontal_given(self, it: MissionItem) -> bool:
        return it.x != 0 or it.y != 0

    def horizontal(self, it: MissionItem) -> tuple[float, float]:
        """(n, e) of the item, validated: frame, lat/lon range, distance from home."""
        self.check_frame(it)
        if it.frame in _LOCAL_NED:
            n, e = it.x * 1e-4, it.y * 1e-4
        else:
            if abs(it.x) > 900_000_000:
                raise item_error(
                    it.seq,
                    it.command,
                    mavlink.MAV_MISSION_INVALID_PARAM5_X,
                    f"x (latitude) must be within +-90 deg, got {it.x * 1e-7:.7f} deg",
                )
            if abs(it.y) > 1_800_000_000:
                raise item_error(
                    it.seq,
                    it.command,
                    mavlink.MAV_MISSION_INVALID_PARAM6_Y,
                    f"y (longitude) must be within +-180 deg, got {it.y * 1e-7:.7f} deg",
                )
            n, e, _ = ned_from_global(self.home, it.x * 1e-7, it.y * 1e-7, self.home.alt_m)
        dist = math.hypot(n, e)
        if dist > MAX_DISTANCE_M:
            which, result = (
                ("x", mavlink.MAV_MISSION_INVALID_PARAM5_X)
                if abs(n) >= abs(e)
                else ("y", mavlink.MAV_MISSION_INVALID_PARAM6_Y)
            )
            raise item_error(
                it.seq,
                it.command,
                result,
                f"{which}: the position is {dist:.0f} m from home (n {n:.0f} m, e {e:.0f} m), "
                f"more than the allowed {MAX_DISTANCE_M:.0f} m",
            )
        return n, e

    def down(self, it: MissionItem) -> float:
        """NED down (m) of the item's z, validated: finite, not below home - 1 m."""
        self.check_frame(it)
        if not math.isfinite(it.z):
            raise item_error(
                it.seq, it.command, mavlink.MAV_MISSION_INVALID_PARAM7, f"z (altitude) must be finite, got {it.z!r}"
            )
        if it.frame in _GLOBAL_AMSL:
            d = self.home.alt_m - it.z
        elif it.frame in _GLOBAL_REL:
            d = -it.z
        else:
            d = it.z
        if d > MIN_ALT_BELOW_HOME_M:
            what = "down" if it.frame in _LOCAL_NED else "altitude"
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_INVALID_PARAM7,
                f"z ({what} {it.z:g} m, {frame_name(it.frame)}) is {d:.2f} m below home; "
                f"at most {MIN_ALT_BELOW_HOME_M:g} m below home is allowed",
            )
        return d

    def check_frame(self, it: MissionItem) -> None:
        if it.frame not in _POSITION_FRAMES:
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
                f"frame {frame_name(it.frame)} is not supported for a position; use MAV_FRAME_GLOBAL_INT, "
                "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (or their float variants) or MAV_FRAME_LOCAL_NED",
            )

    def check_nonposition_frame(self, it: MissionItem) -> None:
        if it.frame != mavlink.MAV_FRAME_MISSION and it.frame not in _POSITION_FRAMES:
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
                f"frame {frame_name(it.frame)} is not supported; use MAV_FRAME_MISSION",
            )

    @staticmethod
    def yaw(it: MissionItem) -> float | None:
        return math.radians(it.param4) if math.isfinite(it.param4) else None

    def seconds(self, it: MissionItem, value: float, nan_ok: bool) -> float:
        if math.isnan(value) and nan_ok:
            return 0.0
        if not (math.isfinite(value) and value >= 0.0):
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_INVALID_PARAM1,
                f"param1 (time, s) must be finite and >= 0, got {value!r}",
            )
        return float(value)

    def need_air(self, it: MissionItem, what: str) -> None:
        if not self.airborne:
            where = "after a land item" if self.landed else "at the mission start (start_on_ground)"
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_INVALID,
                f"the vehicle is on the ground {where}: {what} needs it airborne",
            )

    def need_position(self, it: MissionItem, what: str, need_ne: bool = True) -> None:
        if (need_ne and self.ne is None) or self.d is None:
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_INVALID,
                f"{what} needs the vehicle position, unknown for a mission started in the air without start_p_ned",
            )

    # -- steps --------------------------------------------------------------------------
    def add(self, step, seq: int) -> None:
        self.steps.append(step)
        self.step_seq.append(seq)

    def takeoff(self, seq: int, climb: float) -> None:
        self.add(
            TakeoffStep(
                altitude=float(climb),
                speed=self.climb,
                duration=None,
                accel=self.cp.accel,
                tolerance=self.cp.acceptance_radius,
                timeout=SETTLE_TIMEOUT_S,
            ),
            seq,
        )
        self.takeoff_ground_d, self.takeoff_ne = self.d, self.ne
        self.d = self.d - climb
        self.airborne, self.took_off = True, True

    def implicit_takeoff(self, seq: int, d_target: float | None) -> None:
        """Take off before a flying item: to its altitude, at least takeoff_alt above ground."""
        climb = self.cp.takeoff_alt if d_target is None else max(self.d - d_target, self.cp.takeoff_alt)
        self.takeoff(seq, climb)

    def goto(self, seq: int, n: float, e: float, d: float, yaw: float | None, tolerance: float) -> None:
        speed = self.cruise
        if self.ne is not None and self.d is not None:
            dz = d - self.d
            length = math.sqrt((n - self.ne[0]) ** 2 + (e - self.ne[1]) ** 2 + dz * dz)
            if dz != 0.0 and length > 0.0:
                vz = self.climb if dz < 0.0 else self.descent
                speed = min(speed, vz * length / abs(dz))
        self.add(
            GotoStep(
                position_ned=_frozen_vec((n, e, d)),
                yaw=yaw,
                speed=speed,
                duration=None,
                accel=self.cp.accel,
                yaw_rate=self.cp.yaw_rate,
                tolerance=float(tolerance),
                timeout=SETTLE_TIMEOUT_S,
            ),
            seq,
        )
        self.ne, self.d = (n, e), d

    def hold(self, seq: int, duration: float) -> None:
        self.add(HoldStep(duration=float(duration)), seq)

    def land(self, seq: int, ground_z: float | None) -> None:
        self.add(
            LandStep(
                speed=self.descent,
                duration=None,
                accel=self.cp.accel,
                ground_z=ground_z,
                tolerance=None,
                timeout=SETTLE_TIMEOUT_S,
            ),
            seq,
        )
        self.d = ground_z if ground_z is not None else self.takeoff_ground_d
        self.airborne, self.landed = False, True

    # -- items --------------------------------------------------------------------------
    def item(self, it: MissionItem) -> None:
        cmd = it.command
        handler = _HANDLERS.get(cmd)
        if handler is not None:
            handler(self, it)
            return
        if _is_noop(it):
            self.check_nonposition_frame(it)
            return
        raise item_error(
            it.seq,
            cmd,
            mavlink.MAV_MISSION_UNSUPPORTED,
            "command not supported (supported: NAV_TAKEOFF, NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, "
            "NAV_RETURN_TO_LAUNCH, NAV_DELAY, DO_CHANGE_SPEED and DO items whose params 1-4 are unset)",
        )

    def nav_takeoff(self, it: MissionItem) -> None:
        yaw = self.yaw(it)
        if math.isnan(it.z) or it.z == 0.0:
            self.check_frame(it)
            d_target = -self.cp.takeoff_alt
        else:
            d_target = self.down(it)
        ne_target = self.horizontal(it) if self.horizontal_given(it) else None
        tol = self.cp.acceptance_radius
        if self.airborne:  # PX4: a takeoff item flown in the air is a waypoint
            if ne_target is None:
                self.need_position(it, "a takeoff item without a position flown in the air")
                ne_target = self.ne
            self.goto(it.seq, ne_target[0], ne_target[1], d_target, yaw, tol)
            return
        climb = self.d - d_target
        if not climb > 0.0:
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_INVALID_PARAM7,
                f"z (takeoff altitude {it.z:g} m, {frame_name(it.frame)}) is not above the ground "
                f"(NED down {self.d:g} m)",
            )
        self.takeoff(it.seq, climb)
        far = ne_target is not None and (
            self.ne is None or math.hypot(ne_target[0] - self.ne[0], ne_target[1] - self.ne[1]) > tol
        )
        if far:
            self.goto(it.seq, ne_target[0], ne_target[1], d_target, yaw, tol)
        elif yaw is not None and self.ne is not None:
            self.goto(it.seq, self.ne[0], self.ne[1], d_target, yaw, tol)

    def fly_to(self, it: MissionItem, n: float, e: float, d: float, yaw, tol: float) -> None:
        if not self.airborne:
            self.implicit_takeoff(it.seq, d)
        self.goto(it.seq, n, e, d, yaw, tol)

    def nav_waypoint(self, it: MissionItem) -> None:
        n, e = self.horizontal(it)
        d = self.down(it)
        hold = self.seconds(it, it.param1, nan_ok=True)
        tol = it.param2 if math.isfinite(it.param2) and it.param2 > 0.0 else self.cp.acceptance_radius
        self.fly_to(it, n, e, d, self.yaw(it), tol)
        if hold > 0.0:
            self.hold(it.seq, hold)

    def nav_loiter_time(self, it: MissionItem) -> None:
        duration = self.seconds(it, it.param1, nan_ok=False)
        if self.horizontal_given(it):
            n, e = self.horizontal(it)
            if math.isfinite(it.z):
                d = self.down(it)
            else:
                self.need_position(it, "a loiter without altitude", need_ne=False)
                d = self.d if self.airborne else self.d - self.cp.takeoff_alt
            self.fly_to(it, n, e, d, None, self.cp.acceptance_radius)
        elif not self.airborne:
            self.implicit_takeoff(it.seq, None)
        self.hold(it.seq, duration)

    def nav_delay(self, it: MissionItem) -> None:
        self.check_nonposition_frame(it)
        if math.isfinite(it.param1) and it.param1 == -1.0:
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_INVALID_PARAM1,
                "param1 (delay) -1 selects a time-of-day delay, which is not supported; give seconds >= 0",
            )
        duration = self.seconds(it, it.param1, nan_ok=False)
        self.need_air(it, "a delay")
        self.hold(it.seq, duration)

    def nav_land(self, it: MissionItem) -> None:
        self.need_air(it, "a land item")
        if self.horizontal_given(it):
            n, e = self.horizontal(it)
            self.need_position(it, "a land item with a position", need_ne=False)
            self.goto(it.seq, n, e, self.d, self.yaw(it), self.cp.acceptance_radius)
        else:
            self.check_nonposition_frame(it)
        self.land(it.seq, None if self.took_off else 0.0)

    def nav_rtl(self, it: MissionItem) -> None:
        self.check_nonposition_frame(it)
        self.need_air(it, "return to launch")
        self.need_position(it, "return to launch", need_ne=False)
        tol = self.cp.acceptance_radius
        d_return = min(self.d, -self.cp.rtl_alt)
        if self.d > d_return:
            self.need_position(it, "the return climb")
            self.goto(it.seq, self.ne[0], self.ne[1], d_return, None, tol)
        self.goto(it.seq, 0.0, 0.0, d_return, None, tol)
        at_home = self.took_off and self.takeoff_ne is not None and math.hypot(*self.takeoff_ne) <= tol
        self.land(it.seq, None if at_home else 0.0)

    def do_change_speed(self, it: MissionItem) -> None:
        self.check_nonposition_frame(it)
        kind = it.param1
        if not (math.isfinite(kind) and kind in (0.0, 1.0, 2.0, 3.0)):
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_INVALID_PARAM1,
                f"param1 (speed type) must be 0 (air), 1 (ground), 2 (climb) or 3 (descent), got {kind!r}",
            )
        speed = it.param2
        if math.isnan(speed) or speed == -1.0:
            return
        attr = {0.0: "cruise", 1.0: "cruise", 2.0: "climb", 3.0: "descent"}[kind]
        if speed == -2.0:
            default = {"cruise": self.cp.cruise_speed, "climb": self.cp.climb_speed, "descent": self.cp.land_speed}
            setattr(self, attr, default[attr])
            return
        if not (math.isfinite(speed) and 0.0 < speed <= MAX_SPEED_M_S):
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_INVALID_PARAM2,
                f"param2 (speed) must be in (0, {MAX_SPEED_M_S:g}] m/s, -1 (no change) or -2 (default), got {speed!r}",
            )
        setattr(self, attr, float(speed))


_HANDLERS = {
    mavlink.MAV_CMD_NAV_TAKEOFF: _Converter.nav_takeoff,
    mavlink.MAV_CMD_NAV_WAYPOINT: _Converter.nav_waypoint,
    mavlink.MAV_CMD_NAV_LOITER_TIME: _Converter.nav_loiter_time,
    mavlink.MAV_CMD_NAV_LAND: _Converter.nav_land,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: _Converter.nav_rtl,
    mavlink.MAV_CMD_NAV_DELAY: _Converter.nav_delay,
    mavlink.MAV_CMD_DO_CHANGE_SPEED: _Converter.do_change_speed,
}


def _unset(v: float) -> bool:
    return math.isnan(v)


def _is_noop(it: MissionItem) -> bool:
    """DO items that change nothing on this vehicle: MAVSDK's gimbal items with unset angles,
    and any DO item whose params 1-4 are all NaN."""
    p = (it.param1, it.param2, it.param3, it.param4)
    if it.command == mavlink.MAV_CMD_DO_MOUNT_CONTROL:
        return _unset(it.param1) and _unset(it.param3)  # pitch, yaw (param2 roll is sent as 0)
    if it.command == mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
        return _unset(it.param1) and _unset(it.param2)
    if it.command == mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE:
        return all(_unset(v) or v == -1.0 for v in p)
    return command_name(it.command).startswith("MAV_CMD_DO_") and all(_unset(v) for v in p)


def items_to_plan(
    items: Sequence[MissionItem] | Iterable[MissionItem],
    home: GeoHome,
    *,
    commander: CommanderParams,
    start_on_ground: bool,
    name: str = "gcs",
    start_p_ned: Sequence[float] | None = None,
) -> MissionConversion:
    """Convert a MAVLink flight plan into a :class:`~uam_fc.mission.MissionPlan` (NED about
    ``home``) that the mission reader's rules (``mission_reader.read_plan``) accept and
    ``MissionSequencer`` flies.

    ``items`` must be the whole mission, seq 0..N-1 in order (else ``MissionItemError`` with
    ``MAV_MISSION_INVALID_SEQUENCE``) and of mission_type MISSION. ``commander`` gives speeds,
    acceleration, takeoff/RTL altitudes and the default acceptance radius.
    ``start_on_ground``: the mission starts landed (plan ``start = "ground"``), at
    ``start_p_ned`` (default home, (0, 0, 0)); otherwise it starts in the air at ``start_p_ned``
    (m, NED from home) or an unknown position (None), in which case items that need it (a
    takeoff without a position, a land with a position, RTL first) are refused.
    Raises :class:`MissionItemError` naming the first bad item (see the module docstring for
    the results).
    """
    items = list(items)
    for i, it in enumerate(items):
        if not isinstance(it, MissionItem):
            raise TypeError(f"items[{i}] must be a MissionItem, got {type(it).__name__}")
        if it.seq != i:
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_INVALID_SEQUENCE,
                f"seq {it.seq} found at index {i}; items must be numbered 0..{len(items) - 1} in order",
            )
        if it.mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
            raise item_error(
                it.seq,
                it.command,
                mavlink.MAV_MISSION_INVALID,
                f"mission_type must be MAV_MISSION_TYPE_MISSION (0), got {it.mission_type}",
            )
    conv = _Converter(home, commander, bool(start_on_ground), start_p_ned)
    for it in items:
        conv.item(it)
    if not conv.steps:
        seq = items[-1].seq if items else 0
        raise MissionItemError(
            seq, mavlink.MAV_MISSION_INVALID, f"the mission ({len(items)} items) has no navigation item to fly"
        )
    plan = MissionPlan(
        name=name,
        description=f"converted from {len(items)} MAVLink mission items",
        start="ground" if start_on_ground else "air",
        vehicle_path=None,
        steps=tuple(conv.steps),
    )
    return MissionConversion(plan=plan, step_seq=tuple(conv.step_seq), item_count=len(items))
