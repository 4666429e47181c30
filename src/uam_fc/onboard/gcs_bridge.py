"""The onboard loop's side of the ground-station link: requests in, snapshots out.

:class:`GcsBridge` runs at a tick boundary, on the ticks that read setpoints, after the
actuator command went out (``docs/gcs.md``): it applies what the ground station asked
(commands to the :class:`~uam_fc.commander.Commander`, parameters, uploaded missions, the
newest offboard setpoint), forwards the commander's events, and publishes a telemetry
:class:`~uam_fc.gcs.telemetry.Snapshot` every ``_SNAPSHOT_PERIOD_US`` of wall time. The
link itself (``GcsLink`` in a thread or ``GcsProcess``) stays off the control path behind
bounded queues.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from ..commander import CommanderEvent, Disarm, Mode, Reply, Result

if TYPE_CHECKING:
    from ..gcs.station import GroundStation
    from .loop import Onboard

__all__ = ["GcsBridge"]

_SNAPSHOT_PERIOD_US = 20_000  # wall time between two telemetry snapshots for the GCS link
_GCS_REQUESTS_PER_TICK = 8


class GcsBridge:
    """Services ``gcs`` for ``onboard`` (which owns both); ``converter`` turns uploaded
    mission items into a plan: ``(items, on_ground, p_ned, commander_params) -> conversion``
    with ``.plan`` and ``.step_seq``, or None (uploads are then ignored)."""

    def __init__(self, gcs: GroundStation, onboard: Onboard, converter=None) -> None:
        self.gcs = gcs
        self.ob = onboard
        self._convert = converter
        self._offboard_seen: float | None = None
        self._next_snapshot_us = 0

    def service(self, t: float) -> None:
        """At a tick boundary (controller time ``t``): apply what the ground station asked,
        publish a snapshot."""
        gcs, ob = self.gcs, self.ob
        cm = ob.commander
        wall_us = time.monotonic_ns() // 1000
        wall = wall_us * 1e-6
        reqs = gcs.take_requests(_GCS_REQUESTS_PER_TICK)  # first: it also brings the newest offboard setpoint
        off = gcs.offboard
        if off is not None and off[1] != self._offboard_seen:
            self._offboard_seen = off[1]
            cm.offboard(off[0], off[1])
        if reqs:
            ob.refresh_tool()
            for r in reqs:
                self._request(r, t, wall)
        if cm.events:
            events = cm.take_events()
            gcs.post_events(events)
            for e in events:
                if e.kind in ("mode", "armed", "disarmed", "landed", "mission_done"):
                    ob.event(t, "gcs_" + e.kind, e.text)
                    if e.kind == "armed":
                        ob.fc.new_flight()
        if wall_us >= self._next_snapshot_us:
            self._next_snapshot_us = wall_us + _SNAPSHOT_PERIOD_US
            gcs.publish(self._snapshot(t))

    def _request(self, r, t: float, wall: float) -> None:
        ob = self.ob
        cm = ob.commander
        if r.kind == "command":
            if not ob.started:
                reply = Reply(Result.TEMPORARILY_REJECTED, "no vehicle state yet")
            elif ob.failsafe.active and not isinstance(r.payload, Disarm):
                reply = Reply(Result.DENIED, "failsafe descent active")
            else:
                reply = cm.request(r.payload, t, wall, ob.nav_input())
            self.gcs.reply(r.token, reply)
        elif r.kind == "params":
            ob.set_params(r.payload)
            ob.event(t, "param_set", str(r.token))
        elif r.kind == "mission":
            if not r.payload:
                cm.set_mission(None)
                ob.event(t, "mission_cleared")
            elif self._convert is not None:
                items, convert = r.payload, self._convert

                def remake(on_ground: bool, p_ned: tuple):
                    conv = convert(items, on_ground, p_ned, ob.cp.commander)
                    return conv.plan, conv.step_seq

                try:
                    plan, step_seq = remake(True, tuple(ob.fc.nav.p_ned))
                except ValueError as exc:  # validated on upload; a late failure is reported
                    self.gcs.post_events([CommanderEvent(t, "statustext", f"Mission refused: {exc}", "critical")])
                    return
                cm.set_mission(plan, step_seq, converter=remake)
                ob.event(t, "mission_uploaded", f"{len(items)} items, {len(plan.steps)} steps")
        elif r.kind == "set_current":
            cm.mission_current = int(r.payload)

    def _snapshot(self, t: float):
        from ..gcs.telemetry import Snapshot

        ob = self.ob
        fc, cm, fs = ob.fc, ob.commander, ob.failsafe
        fb = fc.feedback
        nav = fc.nav
        arm = ob.arm_state
        return Snapshot(
            t_s=t,
            armed=cm.armed,
            mode=cm.mode,
            landed_state=cm.landed_state,
            p_ned=tuple(nav.p_ned),
            v_ned=tuple(nav.v_ned),
            q_wxyz=tuple(nav.q_wxyz),
            omega_frd=tuple(nav.omega_frd),
            home_ned=cm.home_ned,
            q_arm=tuple(float(v) for v in arm.q) if arm is not None else (0.0, 0.0, 0.0),
            ee_est_ned=tuple(float(v) for v in fb.ee_est_ned),
            contact_force_meas_n=float(fb.contact_force_n),
            yaw_headroom=float(fb.yaw_headroom),
            guard_reason=int(fb.guard_reason),
            imu_ok=nav.initialized,
            odometry_ok=ob.odometry_ok,
            arm_ok=ob.arm_ok,
            nav_ok=nav.initialized,
            armable=cm.landed and nav.initialized and not fs.odometry_lost and ob.arm_ok and not fs.active,
            failsafe=fs.active,
            thrust=fb.thrust_fraction,
            load=ob.last_update_s * ob.cp.rates.inner_hz,
            mission_seq=cm.mission_current,
            mission_total=cm.mission_total,
            mission_active=cm.mode is Mode.MISSION and cm.armed and not cm.mission_done,
            mission_done=cm.mission_done,
        )
