"""Keep numba's on-disk cache honest across modules, and the folder of generated kernels.

numba caches a compiled function keyed on its own source file only: when a kernel it calls
changes in another file (a new element model in ``components/``), the cached engine would still
hold the old code. Before the engine, the rig driver, the kernel dispatch and the identification
kernels are first compiled, this module hashes the sources of every module their kernels depend
on and removes their cache entries when the hash changed since the cache was written, in the
folder numba caches them in (beside the sources, ``NUMBA_CACHE_DIR``, or the user-wide cache of
a read-only install).

:func:`cache_dir` is the folder of code truckdyn generates from its registries (the element
dispatch of :mod:`truckdyn.components.dispatch`): ``$TRUCKDYN_CACHE_DIR``, else
``$XDG_CACHE_HOME/truckdyn`` (``~/.cache/truckdyn``), else a folder in the temporary directory.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from functools import lru_cache
from pathlib import Path

_ROOT = Path(__file__).resolve().parent
_DEPS = ["components", "control/kernels.py", "solve/engine.py", "solve/etd.py", "rig/drive.py",
         "structure/kernels.py", "structure/data.py"]


@lru_cache(maxsize=1)
def digest() -> str:
    """Hash of the sources every compiled loop over the element kernels depends on."""
    h = hashlib.sha256()
    for dep in _DEPS:
        p = _ROOT / dep
        files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in files:
            h.update(f.name.encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def numba_cache_path(module_file: str | Path) -> Path | None:
    """The folder numba caches the compiled functions of ``module_file`` in: the first of its
    cache locators that takes the file, in numba's order (``NUMBA_CACHE_DIR`` if set, else
    the ``__pycache__`` beside the file if writable, else the user-wide cache folder: a
    read-only install's), or None if none does (numba then does not cache it)."""
    from numba.core import caching

    src = str(Path(module_file).resolve())
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    if impl is None:  # another numba: its in-tree folder, as numba picks first when writable
        return Path(src).parent / "__pycache__"
    for cls in impl._locator_classes:
        try:
            loc = cls.from_function(refresh, src)
        except Exception:  # a locator for other sources (IPython cells, zip files)
            continue
        if loc is not None:
            return Path(loc.get_cache_path())
    return None


def refresh(module_file: str) -> None:
    """Drop stale numba cache files of ``module_file`` (call at import, before compiling),
    wherever numba keeps them (:func:`numba_cache_path`): the stamp of the dependencies' hash
    sits beside them."""
    src = Path(module_file).resolve()
    try:
        cache = numba_cache_path(src)
        if cache is None:
            return
        stamp = cache / f"{src.stem}.deps-stamp"
        dig = digest()
        if stamp.exists() and stamp.read_text() == dig:
            return
        if cache.is_dir():
            for f in cache.glob(f"{src.stem}.*.nb[ic]"):
                f.unlink(missing_ok=True)
        cache.mkdir(parents=True, exist_ok=True)
        stamp.write_text(dig)
    except OSError:
        pass  # no writable cache folder: numba then does not cache either


def _writable(d: Path) -> bool:
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
        return True
    except OSError:
        return False


@lru_cache(maxsize=1)
def cache_dir() -> Path:
    """A writable folder for generated kernel modules (see the module docstring)."""
    env = os.environ.get("TRUCKDYN_CACHE_DIR")
    candidates = [Path(env)] if env else []
    xdg = os.environ.get("XDG_CACHE_HOME")
    candidates.append((Path(xdg) if xdg else Path.home() / ".cache") / "truckdyn")
    uid = os.getuid() if hasattr(os, "getuid") else 0
    candidates.append(Path(tempfile.gettempdir()) / f"truckdyn-cache-{uid}")
    for c in candidates:
        if _writable(c):
            return c
    raise OSError("no writable folder for truckdyn's generated kernels; set TRUCKDYN_CACHE_DIR")


def stored_json(rel: str) -> object | None:
    """The JSON document ``rel`` (a path inside :func:`cache_dir`), or None when it is not
    there or unreadable (a cache is only ever a shortcut: callers check what they read)."""
    try:
        return json.loads((cache_dir() / rel).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def store_json(rel: str, obj: object, keep: int | None = None) -> None:
    """Write ``obj`` as the JSON document ``rel`` in :func:`cache_dir`, atomically (a temporary
    file renamed over it); floats keep their repr, so they read back exactly. ``keep``: at most
    that many documents stay in the folder of ``rel`` (the least recently written go), so that
    a study of many vehicle variants cannot fill the disk. No cache folder is no error."""
    try:
        path = cache_dir() / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(obj), encoding="utf-8")
        os.replace(tmp, path)
        if keep is not None:
            docs = [e for e in os.scandir(path.parent)
                    if e.name.endswith(".json") and not e.name.startswith(".")]
            if len(docs) > keep:
                docs.sort(key=lambda e: e.stat().st_mtime_ns)
                for e in docs[: len(docs) - keep]:
                    with contextlib.suppress(OSError):
                        os.unlink(e.path)
    except OSError:
        pass
