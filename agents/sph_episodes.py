"""One episode of the agents' SPH evaluation (:mod:`agents.sph_evaluation`): what its record holds, what
it is keyed by, and how it is played.  Only this module and the ones an episode runs are in the record's
code key, so the evaluation's report can change without running any episode again."""
from __future__ import annotations

import hashlib
import json
import math
import time
from pathlib import Path

from agents.evaluate import run_evaluation
from wavegym.files import write_text_atomic

#: the record's format; a record of another is run again
FORMAT = 2
#: the agents' modules an episode's result depends on (beside the wavegym sources the env reaches)
AGENT_SOURCES = ("rollout.py", "baselines.py", "envs.py", "evaluate.py", "train.py", "sph_episodes.py")


def record_name(scene: str, controller: str, run: str, target: float) -> str:
    who = controller if not run else f"{controller}_{run}"
    return f"{Path(scene).stem}__{who}__{round(target * 1e4):04d}.json"


def code_version() -> str:
    """A hash of every source an episode's numbers come from: the wavegym modules the env reaches (the
    tiers, the solver, the planner) and the agents' own."""
    from wavegym.fingerprint import source_fingerprint

    h = hashlib.sha256(source_fingerprint("wavegym.env.tasks").encode())
    for name in AGENT_SOURCES:
        h.update((Path(__file__).resolve().parent / name).read_bytes())
    return h.hexdigest()[:16]


def scene_numerics(scene: str) -> dict:
    """The numerics the scene's SPH tier runs: its preset and every value."""
    from wavegym.scene import load_scene

    return load_scene(scene).to_dict()["numerics"]


def episode_settings(scene: str, controller: str, run: str, target: float, episode_seconds: float,
                     model_id: str = "", tier: str = "sph", code: str = "", numerics: dict | None = None) -> dict:
    """What an episode's result depends on (``model_id``: the policy file's hash; ``code``: :func:`code_version`;
    ``numerics``: the scene's): the record is reused only if these match."""
    return {"format": FORMAT, "scene": scene, "controller": controller, "run": run, "model": model_id,
            "target_m": float(target), "episode_seconds": float(episode_seconds), "tier": tier, "code": code,
            "numerics": numerics or {}}


def model_id(run_dir: Path) -> str:
    return hashlib.sha256((run_dir / "final_model.zip").read_bytes()).hexdigest()[:16]


def read_record(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None  # absent or torn: run again
    return data if isinstance(data, dict) and isinstance(data.get("episode"), dict) else None


def recorded(path: Path, settings: dict) -> dict | None:
    """The record at ``path`` if it holds an episode of exactly these settings."""
    old = read_record(path)
    return old if old is not None and old.get("settings") == settings else None


def play(cfg, controller: str, run: str, model, scene: str, target: float, episode_seconds: float, out: Path,
         mid: str = "", tier: str = "sph", log=print, settings: dict | None = None) -> tuple[dict, bool]:
    """(the episode's record, whether it was run now): read back if its settings match, else run and written.
    ``tier``: the SPH tier this module is for; the linear tier serves its tests.  ``settings``: the
    episode's, where the caller has them."""
    if settings is None:
        settings = episode_settings(scene, controller, run, target, episode_seconds, mid, tier, code_version(),
                                    scene_numerics(scene))
    path = out / record_name(scene, controller, run, target)
    old = recorded(path, settings)
    if old is not None:
        return old, False
    cpu0, wall0 = time.process_time(), time.perf_counter()
    results, env_settings = run_evaluation(cfg, [controller], [target], tier=tier, scene=scene,
                                           episode_seconds=episode_seconds, model=model, log=log)
    e = results[controller]["episodes"][0]
    episode = {"height_m": e.height, "rel_error": e.rel_error, "settle_time_s": None if not math.isfinite(
        e.settle_time) else e.settle_time, "reward": e.reward, "steps": e.steps, "diverged": e.diverged or "",
        "cpu_seconds": time.process_time() - cpu0, "wall_seconds": time.perf_counter() - wall0}
    rec = {"settings": settings, "env": env_settings, "episode": episode}
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(rec, indent=1))
    return rec, True
