"""Which solver backend an SPH tank runs on: "cpu", "cuda" or "auto".

Importing this module imports nothing from numba-cuda; only asking about the
"cuda" or "auto" backend does.
"""
from __future__ import annotations

import warnings

BACKENDS = ("cpu", "cuda", "auto")


class BackendUnavailable(ValueError):
    """The requested backend cannot run here (no numba-cuda, no GPU or no driver)."""


def cuda_status() -> tuple[bool, str]:
    """(usable, why not): usable is True on a working GPU and under NUMBA_ENABLE_CUDASIM=1."""
    try:
        from numba import config as nb_config
        from numba import cuda
    except Exception as e:  # numba-cuda missing or broken
        return False, f"numba-cuda cannot be imported ({e}); install it with: pip install 'wavegym[cuda]'"
    if getattr(nb_config, "ENABLE_CUDASIM", 0):
        return True, "Numba CUDA simulator (NUMBA_ENABLE_CUDASIM=1)"
    try:
        if cuda.is_available():
            return True, "GPU"
    except Exception as e:
        return False, f"the CUDA driver failed: {e}"
    return False, "numba-cuda found no usable NVIDIA GPU/driver on this machine"


def resolve_backend(backend: str) -> str:
    """The backend that will run: "cpu" or "cuda".

    "cuda" without a GPU raises :class:`BackendUnavailable` (a ValueError);
    "auto" takes the GPU where there is one and otherwise falls back to the
    CPU with a RuntimeWarning that says so.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "cpu":
        return "cpu"
    ok, why = cuda_status()
    if ok:
        return "cuda"
    if backend == "cuda":
        raise BackendUnavailable(
            f"backend='cuda' needs an NVIDIA GPU: {why}. Use backend='cpu' (or 'auto', which falls back "
            f"to the CPU), or set NUMBA_ENABLE_CUDASIM=1 to run the CUDA kernels in Numba's slow simulator.")
    warnings.warn(f"backend='auto': no GPU ({why}); running the SPH tank on the CPU", RuntimeWarning,
                  stacklevel=3)
    return "cpu"
