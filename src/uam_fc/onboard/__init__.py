"""``uam-fc``: the onboard process, what would run on the vehicle's companion computer.

* :mod:`.loop`: :class:`Onboard`, the lockstep and real-time loops and the tick, with its
  :class:`OnboardOptions`;
* :mod:`.lockstep`: the pure microsecond tick grid and the arm-command alignment;
* :mod:`.gcs_bridge`: ground-station requests, events and snapshots;
* :mod:`.result`: events, statistics, the result, the log and summary files, exit codes;
* :mod:`.cli`: the command line (:func:`main`, the ``uam-fc`` console script and
  ``python -m uam_fc.onboard``).

The failsafes are :mod:`uam_fc.failsafe`.
"""

from .cli import main
from .loop import Onboard, OnboardOptions
from .result import (
    EXIT_CONFIG,
    EXIT_INCOMPLETE,
    EXIT_INTERNAL,
    EXIT_LINK,
    EXIT_OK,
    EXIT_PLANT_LOST,
    OnboardEvent,
    OnboardResult,
    OnboardStats,
    TimingStats,
)

__all__ = [
    "EXIT_OK",
    "EXIT_INCOMPLETE",
    "EXIT_CONFIG",
    "EXIT_PLANT_LOST",
    "EXIT_LINK",
    "EXIT_INTERNAL",
    "OnboardEvent",
    "TimingStats",
    "OnboardStats",
    "OnboardResult",
    "Onboard",
    "OnboardOptions",
    "main",
]
