"""Probe descriptions shared by the SPH tank, the linear tier and the outputs."""
from __future__ import annotations

from dataclasses import dataclass

ELEVATION = "elevation"
PRESSURE = "pressure"
KINDS = (ELEVATION, PRESSURE)


@dataclass(frozen=True)
class Probe:
    """A wave gauge (``kind="elevation"``, reads eta in m at x) or a pressure
    sensor (``kind="pressure"``, reads gauge pressure in Pa at (x, z)).

    x is measured from the piston's rest position, z upward from the tank bottom.
    """

    name: str
    kind: str
    x: float
    z: float = 0.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"probe {self.name!r}: kind must be one of {KINDS}, got {self.kind!r}")
        if not self.name or not str(self.name).replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"probe name {self.name!r} must be non-empty and alphanumeric (with _ or -)")

    def as_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "x": float(self.x), "z": float(self.z)}
