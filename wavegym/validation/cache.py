"""A resumable per-case JSON cache: one file per case, keyed by the case's
parameters and the version of the code that produces its numbers.

A cache file is trusted only if it parses, is an object, carries the key it is
filed under and a ``result``; anything else (a half-written file, another
code version, hand edits that broke it) is reported as stale and the case is
run again.  Files are written atomically (temporary file, then rename), so an
interrupted sweep leaves either the old file or the new one.
"""
from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Iterable, Optional

from ..files import write_text_atomic
from ..fingerprint import source_fingerprint

#: bump when the layout of a cached result, or how the runner derives it from a run, changes
CACHE_FORMAT = 1


#: the runner that plans, runs and analyses a case: its imports (plan, scene,
#: motion, analysis, outputs, ...) are part of every tier's numbers
RUNNER = "wavegym.validation.table5"
#: per tier, the modules whose imports reach every source its results depend on
TIER_ENTRIES = {
    "linear": ("wavegym.models.linear", RUNNER),
    "sph": ("wavegym.sph.tank", RUNNER),
    "coupled": ("wavegym.models.coupled", RUNNER),
}


def code_version(tier: str, entries: Iterable[str] = ()) -> str:
    """Hash of the package version and the sources that produce a ``tier``'s results:
    every module the tier's entries (and ``entries``, dotted names) import, found by
    :func:`wavegym.fingerprint.source_modules`."""
    return source_fingerprint(*TIER_ENTRIES[tier], *entries, salt=f"cache {CACHE_FORMAT} tier {tier}")


def cache_key(params: dict, version: str) -> str:
    """Key of a case: its parameters (JSON, sorted keys) and the code version."""
    blob = json.dumps({"params": params, "code": version}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def read_record(path: Path, key: str, fmt: int, log=print) -> Optional[dict]:
    """The ``result`` of a record file (JSON with ``format``, ``key``, ``result``) when its key and format
    match; None (and a line to ``log`` saying why) when it is missing, stale or unreadable."""
    path = Path(path)
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("key") == key and data.get("format") == fmt:
            log(f"{path.name}: cached")
            return data["result"]
        log(f"{path.name}: stale (other code or parameters); running again")
    except (OSError, ValueError, AttributeError, KeyError):
        log(f"{path.name}: unreadable; running again")
    return None


def _finite_json(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): _finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_json(v) for v in obj]
    return obj


class CaseCache:
    """``folder/<key>.json`` per case."""

    def __init__(self, folder):
        self.folder = Path(folder)

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.json"

    def load(self, key: str) -> tuple[Optional[dict], Optional[str]]:
        """(the cached result, None) or (None, why it was not used; None if there was no file)."""
        p = self.path(key)
        if not p.exists():
            return None, None
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            return None, f"{p.name}: unreadable ({e.__class__.__name__}: {e}); running the case again"
        if not isinstance(data, dict) or data.get("key") != key or data.get("format") != CACHE_FORMAT \
                or not isinstance(data.get("result"), dict):
            return None, f"{p.name}: not a cache entry of this key and format; running the case again"
        return data["result"], None

    def store(self, key: str, result: dict, params: dict) -> Path:
        self.folder.mkdir(parents=True, exist_ok=True)
        p = self.path(key)
        data = {"format": CACHE_FORMAT, "key": key, "params": params, "result": result}
        text = json.dumps(_finite_json(data), indent=1, sort_keys=True, allow_nan=False) + "\n"
        # a temporary file of this writer's own (threads of one process too), then a rename
        return write_text_atomic(p, text)

    def entries(self) -> list[dict]:
        """Every readable entry (for reports); stale ones included - check ``code_version``."""
        out = []
        for p in sorted(self.folder.glob("*.json")):
            try:
                data = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if isinstance(data, dict) and isinstance(data.get("result"), dict):
                r = data["result"]
                scene = (data.get("params") or {}).get("scene") if isinstance(data.get("params"), dict) else None
                if isinstance(scene, dict) and isinstance(scene.get("numerics"), dict):
                    # the numerics the case ran with (a shipped scene's may have changed since)
                    r = dict(r, scene_numerics=scene["numerics"])
                out.append(r)
        return out
