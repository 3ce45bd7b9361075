"""Numba's on-disk caches, dropped when the sources they were compiled from have changed.

Numba checks a cached function against its own file only. A compiled function that calls
one from another file (the env's step calls ``comms.flight``) keeps running the old callee
after that file changed, as after a ``git pull`` into an editable install. So each package
stamps its caches with the size and time of every source file they may depend on, and
drops them all when that stamp no longer matches: in the ``__pycache__`` folders beside
the sources, or where ``NUMBA_CACHE_DIR`` puts them.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

STAMP = "sources.stamp"


def _fingerprint(source_dirs: list[Path]) -> str:
    h = hashlib.sha256()
    for root in source_dirs:
        for path in sorted(root.rglob("*.py")):
            st = path.stat()
            h.update(f"{path.relative_to(root.parent)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()


def _cache_dirs(package_dir: Path) -> list[Path]:
    """Where numba keeps the caches of ``package_dir``'s sources, the package's own first:
    ``__pycache__`` beside each folder of sources, or its folder under ``NUMBA_CACHE_DIR``
    (named by numba's own rule)."""
    from numba.core import config
    from numba.core.caching import UserProvidedCacheLocator

    if config.CACHE_DIR:
        folders = sorted({p.parent for p in package_dir.rglob("*.py")} - {package_dir})
        return [Path(config.CACHE_DIR) / UserProvidedCacheLocator.get_suitable_cache_subpath(str(d / "_.py"))
                for d in [package_dir, *folders]]
    return [package_dir / "__pycache__", *sorted(set(package_dir.rglob("__pycache__")) - {package_dir / "__pycache__"})]


def drop_stale(package_dir: Path, source_dirs: list[Path]) -> None:
    """Delete ``package_dir``'s numba cache files if any of ``source_dirs``' sources changed."""
    dirs = _cache_dirs(package_dir)
    stamp = dirs[0] / STAMP
    now = _fingerprint(source_dirs)
    try:
        if stamp.read_text() == now:
            return
    except OSError:
        pass
    try:
        for d in dirs:
            for pattern in ("*.nbi", "*.nbc"):
                for cached in d.glob(pattern):
                    cached.unlink(missing_ok=True)
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(now)
    except OSError:  # a read-only install: numba caches elsewhere, and upgrades replace every file
        pass
