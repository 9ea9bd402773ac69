"""Keys that keep numba's on-disk cache honest across files.

numba's cache (``cache=True``) keys each compiled function on the contents of its own
source file. A kernel that inlines or calls compiled code from another file (the event
loop inlines ``engine/queue.py``, ``engine/prediction.py`` and ``collisions.py``) is not
recompiled when only that other file changes: the stale code runs, silently, from the
cache of a developer's checkout or from the ``__pycache__`` a previous version left in
site-packages. So every module with compiled functions that imports other modules with
compiled functions carries a line::

    _COMPILED_DEPS = "<fingerprint>"

the fingerprint of the compiled modules it imports, directly or not. A change in any of
them changes the line, hence the module's own contents, hence its cache key.
``tests/test_cache_keys.py`` checks the lines; ``python tests/cache_keys.py`` rewrites
them.
"""

from __future__ import annotations

import ast
import hashlib
import re
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "granflow"
KEY_LINE = re.compile(r'^_COMPILED_DEPS = "([0-9a-f]*)".*$', re.M)


def _compiled(path: Path) -> bool:
    """Whether the module defines numba-compiled functions (or intrinsics, or overloads),
    or constants that compiled code inlines (``_COMPILED_CONSTANTS = True``)."""
    text = path.read_text()
    return (
        "@njit" in text
        or "@intrinsic" in text
        or "@overload(" in text
        or "\n_COMPILED_CONSTANTS = True" in text
    )


def _module_file(package_dir: Path, dotted: str) -> Path | None:
    p = package_dir.joinpath(*dotted.split(".")) if dotted else package_dir
    if p.with_suffix(".py").is_file():
        return p.with_suffix(".py")
    if (p / "__init__.py").is_file():
        return p / "__init__.py"
    return None


def imports(path: Path) -> set[Path]:
    """The granflow modules ``path`` imports (relative or absolute imports, anywhere)."""
    out: set[Path] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            base = path.parent
            for _ in range(node.level - 1):
                base = base.parent
            dotted = node.module or ""
        elif node.module and node.module.split(".")[0] == "granflow":
            base = PACKAGE
            dotted = node.module.partition(".")[2]
        else:
            continue
        f = _module_file(base, dotted)
        if f is not None:
            out.add(f)
        for alias in node.names:  # from . import profiles
            g = _module_file(base, f"{dotted}.{alias.name}" if dotted else alias.name)
            if g is not None:
                out.add(g)
    return out


def compiled_deps(path: Path) -> list[Path]:
    """The compiled modules ``path`` imports, directly or through other modules."""
    seen: set[Path] = set()
    todo = list(imports(path))
    while todo:
        f = todo.pop()
        if f in seen or f == path:
            continue
        seen.add(f)
        todo.extend(imports(f))
    return sorted(f for f in seen if _compiled(f))


def fingerprint(path: Path) -> str:
    """sha256 (16 hex digits) of the dependencies' contents, their own key lines left out
    (so that keys never depend on each other in a cycle)."""
    h = hashlib.sha256()
    for f in compiled_deps(path):
        h.update(str(f.relative_to(PACKAGE)).encode())
        h.update(KEY_LINE.sub("", f.read_text()).encode())
    return h.hexdigest()[:16]


def expected() -> dict[Path, str]:
    """Every compiled module with compiled dependencies, and the key it must carry."""
    return {
        f: fingerprint(f)
        for f in sorted(PACKAGE.rglob("*.py"))
        if _compiled(f) and compiled_deps(f)
    }


def write() -> list[Path]:
    """Rewrite (or add, after the imports) every module's key line; returns those changed."""
    changed = []
    for f, key in expected().items():
        text = f.read_text()
        line = f'_COMPILED_DEPS = "{key}"  # numba cache key: tests/cache_keys.py'
        if KEY_LINE.search(text):
            new = KEY_LINE.sub(line, text, count=1)
        else:
            tree = ast.parse(text)
            last = max(
                n.end_lineno for n in tree.body if isinstance(n, ast.Import | ast.ImportFrom)
            )
            lines = text.splitlines(keepends=True)
            new = "".join(lines[:last]) + "\n" + line + "\n" + "".join(lines[last:])
        if new != text:
            f.write_text(new)
            changed.append(f)
    return changed


if __name__ == "__main__":
    for f in write():
        print(f"updated {f.relative_to(PACKAGE.parent)}", file=sys.stderr)
