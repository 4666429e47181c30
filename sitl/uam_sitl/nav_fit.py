"""Whether the controller's navigation settings fit the sensors the plant simulates.

In SITL the plant knows its sensors (``world.sensors``), so a mismatch with what the
controller's navigation filter assumes (``controller.nav``) can be said at load, before a
flight ends in ``nav_lost`` for it. The controller never reads this: it is the launcher's
check of two files against each other. The shipped overlays ``config/controller/vio.yaml``
and ``degraded.yaml`` fit the presets of the same names.
"""

from __future__ import annotations

import math
import sys

__all__ = ["nav_fit_warnings", "warn_nav_fit", "NAV_LOST_SHARE", "FLIGHT_S"]

NAV_LOST_SHARE = 0.05  # warn when more than this share of FLIGHT_S flights would lose navigation
FLIGHT_S = 60.0  # s: the flight the share is judged over
_RATE_BAND = (0.8, 1.25)  # the plant's odometry rate over the nav's, accepted
_NOISE_BAND = (0.5, 2.0)  # the plant's position noise over the nav's, accepted
_OVERLAYS = ("vio", "degraded")  # presets with a shipped overlay, config/controller/<name>.yaml


def nav_fit_warnings(sensors, nav) -> list[str]:
    """One line per mismatch between the plant's ``sensors``
    (:class:`~uam_sitl.world.SensorConfig`) and the controller's ``nav``
    (:class:`~uam_fc.nav.NavParams`), each naming the keys, the figures and a fix:

    * the odometry rate outside 0.8-1.25 times ``nav.odometry_rate``;
    * the odometry position noise outside 0.5-2 times ``nav.position_noise``;
    * dropouts that would outlive the dead-reckoning horizon: bursts start with probability
      ``p`` per odometry sample at rate ``f`` and last ``Exp(mean)``, so about
      ``p f exp(-nav.dead_reckoning_s / mean)`` of them per second end the navigation;
      warned when more than :data:`NAV_LOST_SHARE` of :data:`FLIGHT_S` s flights would;
    * odometry later (latency plus jitter) than the state history ``nav.history_s`` the
      delay compensation looks samples up in.
    """
    out = []
    if sensors.preset in _OVERLAYS:
        fix = f"--controller-overlay config/controller/{sensors.preset}.yaml"
    elif sensors.preset == "mocap":
        fix = "the controller file without a navigation overlay (its defaults are mocap's)"
    else:
        fix = "a controller overlay (config/controller/*.yaml) that fits the plant's sensors"
    f, f_nav = float(sensors.odometry_rate_hz), float(nav.odometry_rate)
    if not _RATE_BAND[0] <= f / f_nav <= _RATE_BAND[1]:
        out.append(
            f"the plant's odometry runs at {f:g} Hz (world.sensors.odometry_rate_hz), the controller's "
            f"navigation expects {f_nav:g} Hz (nav.odometry_rate): use {fix}"
        )
    s, s_nav = float(sensors.position_noise), float(nav.position_noise)
    if not _NOISE_BAND[0] <= s / s_nav <= _NOISE_BAND[1]:
        out.append(
            f"the plant's odometry position noise is {s * 1e3:g} mm (world.sensors.position_noise), the "
            f"controller's navigation assumes {s_nav * 1e3:g} mm (nav.position_noise): use {fix}"
        )
    p, mean = float(sensors.odometry_dropout_prob), float(sensors.odometry_dropout_mean_s)
    if p > 0.0 and mean > 0.0:
        h = float(nav.dead_reckoning_s)
        per_s = p * f * math.exp(-h / mean)
        share = 1.0 - math.exp(-per_s * FLIGHT_S)
        if share > NAV_LOST_SHARE:
            out.append(
                f"odometry dropouts of {mean:g} s mean (world.sensors.odometry_dropout_mean_s) outlive the "
                f"controller's {h:g} s of dead reckoning (nav.dead_reckoning_s): about {100 * share:.0f} % of "
                f"{FLIGHT_S:g} s flights would end in nav_lost; use {fix}"
            )
    late_ms = float(sensors.odometry_latency_ms) + float(sensors.odometry_jitter_ms)
    if nav.delay_compensation and late_ms > 1e3 * float(nav.history_s):
        out.append(
            f"odometry arrives up to {late_ms:g} ms late (world.sensors.odometry_latency_ms + jitter), "
            f"beyond the {1e3 * nav.history_s:g} ms of state history (nav.history_s): such samples are dropped"
        )
    return out


def warn_nav_fit(sensors, nav) -> list[str]:
    """:func:`nav_fit_warnings`, each also printed as one line on stderr (the launchers' use)."""
    out = nav_fit_warnings(sensors, nav)
    for w in out:
        print(f"uam-sitl: warning: {w}", file=sys.stderr)
    return out
