"""A hash of the wavegym sources a result depends on, found by following the imports.

Caches of computed numbers (settled SPH states, validation results) are keyed
by :func:`source_fingerprint` of their entry modules: every wavegym module
reachable from them through ``import`` statements -- at module level or inside
functions, read from the source with :mod:`ast`, transitively, with the
packages whose ``__init__`` runs on the way -- is hashed byte for byte with
the package version.  A change to any of them makes a new key; a module that
nothing on the way imports (the environment, for the SPH tank) leaves it alone,
and so does an edit of the few modules in :data:`BOOKKEEPING`, which hold no
step of any computation (their imports are still followed).
"""
from __future__ import annotations

import ast
import hashlib
from pathlib import Path
from typing import Optional

from . import __version__

PACKAGE = __name__.partition(".")[0]
_ROOT = Path(__file__).resolve().parent

#: modules that cannot change a computed number, so their bytes are not hashed: this one, where the cache
#: folder is, how a file is written whole, when signals are delivered, the exception types and exit
#: statuses, and the benchmark's throughput file (the planner's costs, never its dp or a result)
BOOKKEEPING = frozenset(f"{PACKAGE}.{m}" for m in ("fingerprint", "cachedir", "files", "interrupts", "errors",
                                                    "throughput"))


def _module_file(name: str, root: Path) -> Optional[Path]:
    """The source file of module ``name`` (``wavegym.a.b``) under the package folder ``root``."""
    p = root.joinpath(*name.split(".")[1:])
    if p.with_suffix(".py").is_file():
        return p.with_suffix(".py")
    if (p / "__init__.py").is_file():
        return p / "__init__.py"
    return None


#: (package, source bytes) -> the package modules that source imports: a file is parsed again only
#: when its bytes change (a fingerprint reads every file it hashes; parsing them is most of its cost)
_IMPORTS: dict[tuple[str, bytes], frozenset[str]] = {}


def _imported(name: str, path: Path) -> frozenset[str]:
    """Names of the package's modules (and candidates: ``from m import x`` may name a submodule) ``path`` imports."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    source = path.read_bytes()
    key = (package, source)
    if key not in _IMPORTS:
        if len(_IMPORTS) >= 1024:
            _IMPORTS.clear()
        _IMPORTS[key] = _parse_imports(package, source, path)
    return _IMPORTS[key]


def _parse_imports(package: str, source: bytes, path: Path) -> frozenset[str]:
    found = set()
    for node in ast.walk(ast.parse(source, filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = parts[:len(parts) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.add(module)
            found.update(f"{module}.{a.name}" for a in node.names)
    return frozenset(m for m in found if m == PACKAGE or m.startswith(PACKAGE + "."))


def source_modules(*entries: str, root: Optional[Path] = None) -> dict[str, Path]:
    """Every package module the ``entries`` (dotted names) import, transitively: name -> source file."""
    root = _ROOT if root is None else Path(root)
    todo = list(entries)
    seen: dict[str, Path] = {}
    while todo:
        name = todo.pop()
        # importing a.b.c runs a/__init__ and a/b/__init__ first
        parts = name.split(".")
        for k in range(1, len(parts) + 1):
            sub = ".".join(parts[:k])
            if sub in seen:
                continue
            path = _module_file(sub, root)
            if path is None:
                continue
            seen[sub] = path
            todo.extend(_imported(sub, path))
    missing = [e for e in entries if e not in seen]
    if missing:
        raise ValueError(f"no source for {', '.join(missing)} under {root}")
    return dict(sorted(seen.items()))


def source_fingerprint(*entries: str, root: Optional[Path] = None, salt: str = "") -> str:
    """Hash (16 hex digits) of the package version, ``salt`` and the bytes of every
    module :func:`source_modules` finds from ``entries`` but the :data:`BOOKKEEPING` ones."""
    h = hashlib.sha256(f"{PACKAGE} {__version__} {salt}".encode())
    for name, path in source_modules(*entries, root=root).items():
        h.update(name.encode() + b"\0")
        if name not in BOOKKEEPING:
            h.update(path.read_bytes() + b"\0")
    return h.hexdigest()[:16]
