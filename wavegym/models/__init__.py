"""Model tiers behind one interface: advance the piston, read the probes."""
from ..wavemodel import Motion, ProbeRecorder, WaveModel

__all__ = ["Motion", "ProbeRecorder", "WaveModel"]
