"""Flights as ULog files, the log format of PX4's tools (Flight Review, PlotJuggler, pyulog).

:mod:`~uam_fc.ulog.writer` writes the format, :mod:`~uam_fc.ulog.topics` declares the topics,
:mod:`~uam_fc.ulog.recorder` fills them from the controller's ticks (``docs/logs.md``).
"""

from .recorder import FlightUlog, controller_param_values
from .topics import TOPIC_BY_NAME, TOPICS
from .writer import UlogWriter

__all__ = ["FlightUlog", "UlogWriter", "TOPICS", "TOPIC_BY_NAME", "controller_param_values"]
