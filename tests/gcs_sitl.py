"""An idle SITL vehicle for ground-station tests: :mod:`uam_sitl.idle` (bounded, cleans up).

GCS endpoints must be loopback; bind the vehicle side to ``127.0.0.1:0`` so parallel runs
cannot collide.
"""

from uam_sitl.idle import REPO, fc_summary, flood, free_udp_port, idle_sitl, wait_for_vehicle  # noqa: F401
