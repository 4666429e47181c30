"""Derived generators of a campaign: placeholder until they land (no generator yet)."""
from dataclasses import dataclass
from typing import Any
class ScenarioError(ValueError): ...
@dataclass(frozen=True)
class GenContext:
    vehicle: Any
    source: str
class Generator: ...
GENERATORS = {}
ORDER = ("surface", "path", "vehicle_errors", "payload", "wind", "sensors", "disturbance")
