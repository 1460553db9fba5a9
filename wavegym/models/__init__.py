"""Model tiers behind one interface: advance the piston, read the probes."""
from .base import Motion, ProbeRecorder, WaveModel

__all__ = ["Motion", "ProbeRecorder", "WaveModel"]
