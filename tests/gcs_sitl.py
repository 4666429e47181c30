"""An idle SITL vehicle for ground-station tests: :mod:`uam_sitl.idle` (bounded, cleans up).

GCS endpoints must be loopback; bind the vehicle side to ``127.0.0.1:0`` so parallel runs
cannot collide.
"""

from uam_sitl.idle import REPO, fc_summary, flood, free_udp_port, idle_sitl, wait_for_vehicle  # noqa: F401


def recv(m, kind, timeout, cond=lambda msg: True):
    """The next ``kind`` message on pymavlink connection ``m`` satisfying ``cond``, or None."""
    import time

    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        msg = m.recv_match(type=kind, blocking=True, timeout=0.5)
        if msg is not None and cond(msg):
            return msg
    return None


def command(m, cmd, *params):
    """Send COMMAND_LONG ``cmd`` to 1/1 and return its COMMAND_ACK (or None within 5 s)."""
    p = list(params) + [0.0] * (7 - len(params))
    m.mav.command_long_send(1, 1, cmd, 0, *p)
    return recv(m, "COMMAND_ACK", 5.0, lambda a: a.command == cmd)
