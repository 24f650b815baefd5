"""Keep numba's on-disk cache honest across modules.

numba caches a compiled function keyed on its own source file only: when a kernel it calls
changes in another file (a new element model in ``components/``), the cached engine would still
hold the old code. Before the engine, the rig driver, the kernel dispatch and the identification
kernels are first compiled, this module hashes the sources of every module their kernels depend
on and removes their cache entries when the hash changed since the cache was written.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_ROOT = Path(__file__).resolve().parent
_DEPS = ["components", "solve/engine.py", "rig/drive.py"]


def _digest() -> str:
    h = hashlib.sha256()
    for dep in _DEPS:
        p = _ROOT / dep
        files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in files:
            h.update(f.name.encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def refresh(module_file: str) -> None:
    """Drop stale numba cache files of ``module_file`` (call at import, before compiling)."""
    src = Path(module_file).resolve()
    cache = src.parent / "__pycache__"
    stamp = cache / f"{src.stem}.deps-stamp"
    try:
        digest = _digest()
        if stamp.exists() and stamp.read_text() == digest:
            return
        if cache.is_dir():
            for f in cache.glob(f"{src.stem}.*.nb[ic]"):
                f.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass  # read-only install: numba then does not cache either
