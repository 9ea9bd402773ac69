"""numba's cache keys a compiled function on its own file's contents only; modules whose
kernels use compiled code from other files carry a key of those files
(tests/cache_keys.py). These tests check that the keys are current, and that they cover
the case that once ran stale code: the event loop inlining a changed ``engine/queue.py``."""

from __future__ import annotations

from tests import cache_keys as K

ENGINE = K.PACKAGE / "engine"


def test_every_key_is_current():
    stale = []
    for f, key in K.expected().items():
        m = K.KEY_LINE.search(f.read_text())
        if m is None or m.group(1) != key:
            stale.append(f"{f.relative_to(K.PACKAGE)}: {m.group(1) if m else 'no key'} != {key}")
    assert not stale, (
        "numba cache keys out of date (run `python tests/cache_keys.py`): " + "; ".join(stale)
    )


def test_the_loop_is_keyed_on_what_it_inlines():
    deps = {f.relative_to(K.PACKAGE).as_posix() for f in K.compiled_deps(ENGINE / "loop.py")}
    assert {"engine/queue.py", "engine/prediction.py", "collisions.py"} <= deps


def test_a_change_in_an_inlined_file_changes_the_key(tmp_path, monkeypatch):
    # a copy of the package in which queue.py differs by one comparison
    import shutil

    pkg = tmp_path / "src" / "granflow"
    shutil.copytree(K.PACKAGE, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    before = K.fingerprint(K.PACKAGE / "engine" / "loop.py")
    q = pkg / "engine" / "queue.py"
    q.write_text(q.read_text().replace("if qt[rgt] < qt[lft]:", "if qt[rgt] <= qt[lft]:"))
    monkeypatch.setattr(K, "PACKAGE", pkg)
    after = K.fingerprint(pkg / "engine" / "loop.py")
    assert after != before
    assert (
        K.write() and K.KEY_LINE.search((pkg / "engine" / "loop.py").read_text()).group(1) == after
    )
    assert not K.write()  # a fixed point: writing the keys does not change the keys
