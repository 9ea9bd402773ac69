"""House rules that keep the code carriable: one owner per fact, checked on the tree."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import granflow.errors as E

SRC = Path(__file__).resolve().parents[1] / "src" / "granflow"
ERROR_CLASS = re.compile(r"^class (\w+(?:Error|Interrupted|Terminated))\(", re.M)


def _sources():
    return sorted(SRC.rglob("*.py"))


def test_every_exception_users_see_lives_in_granflow_errors():
    elsewhere = [f"{p.relative_to(SRC)}: {m}" for p in _sources() if p.name != "errors.py"
                 or p.parent != SRC for m in ERROR_CLASS.findall(p.read_text())]
    assert elsewhere == [], "define user-facing exceptions in granflow/errors.py"
    for name in E.__all__:
        cls = getattr(E, name)
        assert inspect.isclass(cls) and issubclass(cls, BaseException)
        # a GranflowError, or an interruption (never caught by `except Exception`)
        assert issubclass(cls, E.GranflowError) != issubclass(cls, KeyboardInterrupt), name
