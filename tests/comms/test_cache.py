"""Compiled caches are dropped when any source they may depend on changes."""

import os

from comms._cache import drop_stale


def test_caches_are_dropped_when_a_dependency_changes_and_kept_otherwise(tmp_path):
    pkg, dep = tmp_path / "pkg", tmp_path / "dep"
    for d in (pkg / "__pycache__", pkg / "sub" / "__pycache__", dep):
        d.mkdir(parents=True)
    (pkg / "mod.py").write_text("x = 1\n")
    (dep / "callee.py").write_text("y = 1\n")
    cached = [pkg / "__pycache__" / "mod.f-1.py311.nbi", pkg / "sub" / "__pycache__" / "m.g-2.py311.1.nbc"]

    def fill():
        for c in cached:
            c.write_bytes(b"compiled")

    fill()
    drop_stale(pkg, [pkg, dep])  # no stamp yet: whatever is there may be stale
    assert not any(c.exists() for c in cached)
    fill()
    drop_stale(pkg, [pkg, dep])
    assert all(c.exists() for c in cached)  # nothing changed: kept
    st = (dep / "callee.py").stat()
    os.utime(dep / "callee.py", ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # the callee's file changed
    drop_stale(pkg, [pkg, dep])
    assert not any(c.exists() for c in cached)
    assert (pkg / "mod.py").exists() and (dep / "callee.py").exists()


def test_caches_under_numba_cache_dir_are_dropped_too(tmp_path, monkeypatch):
    """With ``NUMBA_CACHE_DIR`` numba keeps a package's caches there, a folder per folder of
    sources (numba's own naming), and the stamp with them."""
    from numba.core import config
    from numba.core.caching import UserProvidedCacheLocator

    pkg, dep, where = tmp_path / "pkg", tmp_path / "dep", tmp_path / "cache"
    for d in (pkg / "sub", dep):
        d.mkdir(parents=True)
    (pkg / "mod.py").write_text("x = 1\n")
    (pkg / "sub" / "m.py").write_text("x = 2\n")
    (dep / "callee.py").write_text("y = 1\n")
    monkeypatch.setattr(config, "CACHE_DIR", str(where))
    folder = UserProvidedCacheLocator.get_suitable_cache_subpath  # (of a source file's folder)
    cached = [where / folder(str(pkg / "mod.py")) / "mod.f-1.py311.nbi",
              where / folder(str(pkg / "sub" / "m.py")) / "m.g-2.py311.1.nbc"]

    def fill():
        for c in cached:
            c.parent.mkdir(parents=True, exist_ok=True)
            c.write_bytes(b"compiled")

    drop_stale(pkg, [pkg, dep])
    fill()
    drop_stale(pkg, [pkg, dep])
    assert all(c.exists() for c in cached) and not (pkg / "__pycache__").exists()
    (dep / "callee.py").write_text("y = 22\n")  # the callee changed
    drop_stale(pkg, [pkg, dep])
    assert not any(c.exists() for c in cached)
