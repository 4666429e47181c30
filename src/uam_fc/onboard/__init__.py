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
from .loop import Onboard
from .options import OnboardOptions
from .result import *  # noqa: F403  (the exit codes and the result types)
from .result import __all__ as _result_names

__all__ = ["Onboard", "OnboardOptions", "main", *_result_names]
