"""The keys of the caches of computed numbers, and the settled-state cache itself.

The settled SPH states and the validation results are keyed by the bytes of
every module their numbers depend on, found by following the imports from the
entry modules (wavegym.fingerprint).  Each test edits a copy of the package.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import wavegym
from wavegym.fingerprint import BOOKKEEPING, source_fingerprint, source_modules
from wavegym.validation.cache import TIER_ENTRIES

PKG = Path(wavegym.__file__).resolve().parent
SPH_ENTRY = "wavegym.sph.tank"


@pytest.fixture()
def copy(tmp_path):
    dst = tmp_path / "wavegym"
    shutil.copytree(PKG, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc", "data"))
    return dst


def _edit(path: Path, text: str = "\n# an edit\n") -> None:
    path.write_text(path.read_text(encoding="utf-8") + text, encoding="utf-8")


def test_the_sph_sources_are_found_by_their_imports():
    found = source_modules(SPH_ENTRY)
    # every solver module, the backends included (imported inside functions), and the package
    for name in ("tank", "solver", "stages", "kernels", "state", "cpu", "gpu", "backends", "geometry", "config"):
        assert f"wavegym.sph.{name}" in found, name
    assert {"wavegym", "wavegym.sph", "wavegym.wavemodel", "wavegym.errors"} <= set(found)
    # and nothing the numbers cannot depend on
    assert not any(m.startswith(("wavegym.env", "wavegym.validation", "wavegym.cli")) for m in found)
    assert "wavegym.sph.checks" not in found


def test_editing_any_solver_module_changes_both_keys(copy):
    """The settled-state key and the SPH validation key change with every module they
    depend on -- sph/stages.py (the integrators) among them -- but the bookkeeping ones."""
    modules = {name: path for name, path in source_modules(SPH_ENTRY, root=copy).items() if name not in BOOKKEEPING}
    assert "wavegym.sph.stages" in modules
    seen_settle, seen_valid = {source_fingerprint(SPH_ENTRY, root=copy)}, {
        source_fingerprint(*TIER_ENTRIES["sph"], root=copy)}
    for name, path in modules.items():
        _edit(path)
        seen_settle.add(source_fingerprint(SPH_ENTRY, root=copy))
        seen_valid.add(source_fingerprint(*TIER_ENTRIES["sph"], root=copy))
    # a new key after every edit
    assert len(seen_settle) == len(modules) + 1
    assert len(seen_valid) == len(modules) + 1


def test_the_validation_keys_follow_the_runner(copy):
    """The runner's own modules (plan, scene, analysis, outputs) are in both tiers' keys;
    the linear tier's key changes with the linear model."""
    for tier in ("linear", "sph"):
        found = source_modules(*TIER_ENTRIES[tier], root=copy)
        for name in ("plan", "scene", "analysis", "outputs", "motion", "theory", "models.linear"):
            assert f"wavegym.{name}" in found, (tier, name)
    before = source_fingerprint(*TIER_ENTRIES["linear"], root=copy)
    _edit(copy / "models" / "linear.py")
    assert source_fingerprint(*TIER_ENTRIES["linear"], root=copy) != before


def test_an_unrelated_module_leaves_the_sph_key(copy):
    before = source_fingerprint(SPH_ENTRY, root=copy)
    for rel in ("env/wave_tank.py", "cli.py", "replay.py", "validation/table5.py"):
        _edit(copy / rel)
    assert source_fingerprint(SPH_ENTRY, root=copy) == before


def test_a_bookkeeping_edit_leaves_every_key_and_an_import_it_adds_does_not(copy):
    """An edit of a module that holds no step of a computation (where files go, how they are written,
    the exception types) keeps the records of the run engine, the SPH tank and the validation tiers; a
    computing module it comes to import is hashed like any other."""
    from wavegym.outputs import RUN_ENTRY

    entries = (RUN_ENTRY, SPH_ENTRY, *TIER_ENTRIES["sph"])
    keys = lambda: [source_fingerprint(e, root=copy) for e in entries]
    before = keys()
    assert BOOKKEEPING <= set(source_modules(RUN_ENTRY, root=copy))
    for name in sorted(BOOKKEEPING):
        _edit(copy.joinpath(*name.split(".")[1:]).with_suffix(".py"), "\n# where the cache lives, reworded\n")
    assert keys() == before
    (copy / "damping.py").write_text("RATE = 1.0\n", encoding="utf-8")
    _edit(copy / "errors.py", "\nfrom .damping import RATE\n")
    assert "wavegym.damping" in source_modules(SPH_ENTRY, root=copy)
    after = keys()
    assert all(a != b for a, b in zip(after, before))
    _edit(copy / "damping.py", "RATE = 2.0\n")
    assert all(a != b for a, b in zip(keys(), after))


def test_a_module_imported_inside_a_function_is_found(copy):
    """Discovery is by the code, not a list: a new module imported only inside a
    function of a solver module joins the key."""
    (copy / "sph" / "extra_term.py").write_text("COEFFICIENT = 1.0\n", encoding="utf-8")
    before = source_fingerprint(SPH_ENTRY, root=copy)
    _edit(copy / "sph" / "stages.py",
          "\n\ndef _extra():\n    from .extra_term import COEFFICIENT\n    return COEFFICIENT\n")
    assert "wavegym.sph.extra_term" in source_modules(SPH_ENTRY, root=copy)
    after = source_fingerprint(SPH_ENTRY, root=copy)
    _edit(copy / "sph" / "extra_term.py")
    assert len({before, after, source_fingerprint(SPH_ENTRY, root=copy)}) == 3


def test_the_tank_keys_its_settled_states_by_the_fingerprint():
    from wavegym.sph import tank

    assert tank.code_fingerprint() == source_fingerprint(SPH_ENTRY)


# ------------------------------------------------------------------------------
# the settled-state cache
# ------------------------------------------------------------------------------
def _tank(cache_dir):
    from wavegym.sph.config import SPHConfig
    from wavegym.sph.tank import SPHTank

    cfg = SPHConfig(length=0.3, depth=0.1, dp=0.01, settle_time=0.05)
    return SPHTank(cfg, cache_dir=cache_dir)


def test_a_settled_state_is_written_once_and_loaded(tmp_path):
    first = _tank(tmp_path)
    first.settle()
    assert first.settle_steps > 0
    folder = tmp_path / "settled"
    files = sorted(p.name for p in folder.iterdir())
    assert files == [f"{first.settle_key()}.npz"]  # no temporary file left behind
    second = _tank(tmp_path)
    second.settle()
    assert second.settle_steps == 0  # loaded, not settled again
    a, b = first.particles(), second.particles()
    for k in ("x", "z", "u", "w", "rho", "kind"):
        assert np.array_equal(a[k], b[k]), k


@pytest.mark.parametrize("damage", ["truncated", "nan", "particles", "foreign temporary file"])
def test_a_damaged_cache_file_is_rebuilt(tmp_path, damage):
    first = _tank(tmp_path)
    first.settle()
    path = tmp_path / "settled" / f"{first.settle_key()}.npz"
    with np.load(path) as f:
        data = {k: f[k] for k in f.files}
    if damage == "truncated":
        path.write_bytes(path.read_bytes()[:200])
    elif damage == "nan":
        data["x"][3] = np.nan
        np.savez(path, **data)
    elif damage == "particles":
        np.savez(path, **{k: (v[:-1] if v.ndim else v) for k, v in data.items()})
    else:  # another writer's half-written file beside it does not matter
        (path.parent / f".{path.stem}.abc123.tmp.npz").write_bytes(b"half")
    second = _tank(tmp_path)
    second.settle()
    if damage == "foreign temporary file":
        assert second.settle_steps == 0
    else:
        assert second.settle_steps == first.settle_steps  # settled again, and the file rewritten
        with np.load(path) as f:
            assert np.all(np.isfinite(f["x"])) and f["x"].shape == (second.n_particles,)


# ------------------------------------------------------------------------------
# Numba's on-disk cache of the CPU kernels
# ------------------------------------------------------------------------------
_EOS_SCRIPT = """
import sys, numpy as np
from wavegym.sph import cpu
from wavegym.sph.state import Constants, Particles
n = 8
rho = np.full(n, 1010.0)
P = Particles(*(np.zeros(n) for _ in range(4)), rho, np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n, np.int8))
cpu.equation_of_state(P, Constants(1.0, 0.01, 1.0, 1000.0, 20.0, 57142.857, 7.0, 0.01, 0.1, 2, 9.81))
st = cpu.equation_of_state.stats
print(repr(float(P.p_rho[0])), sum(st.cache_hits.values()), sum(st.cache_misses.values()))
"""


def test_cached_cpu_kernels_go_stale_with_the_modules_they_compile(copy, tmp_path):
    """A cached kernel of cpu.py is reloaded while nothing changed, and compiled again
    after an edit of kernels.py alone (Numba on its own checks only cpu.py)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(copy.parent), NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    env.pop("NUMBA_ENABLE_CUDASIM", None)

    def run():
        r = subprocess.run([sys.executable, "-c", _EOS_SCRIPT], env=env, capture_output=True, text=True,
                           timeout=300, cwd=str(tmp_path))
        assert r.returncode == 0, r.stderr[-3000:]
        p, hits, misses = r.stdout.split()
        return float(p), int(hits), int(misses)

    p0, hits, misses = run()
    assert (hits, misses) == (0, 1)
    assert run() == (p0, 1, 0)  # loaded from the cache
    src = copy / "sph" / "kernels.py"
    text = src.read_text(encoding="utf-8")
    assert "return B * (s2 * s2 * s2 * s - 1.0)" in text
    src.write_text(text.replace("return B * (s2 * s2 * s2 * s - 1.0)", "return 2.0 * B * (s2 * s2 * s2 * s - 1.0)"),
                   encoding="utf-8")
    p1, hits, misses = run()
    assert (hits, misses) == (0, 1) and p1 == pytest.approx(2.0 * p0, rel=1e-12)
