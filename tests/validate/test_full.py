"""The full-size suite (N = 4096 boxes, longer chute average, more cooling replicas),
run lengths scaled by GRANFLOW_SLOW_SCALE."""

from __future__ import annotations

import pytest

from granflow.validate import CHECKS, _core
from tests.conftest import SLOW_SCALE

SIZE_DEPENDENT = [c for c in CHECKS if c.group in ("elastic box", "cooling", "chute", "spheres")]


@pytest.mark.slow
@pytest.mark.parametrize("check", SIZE_DEPENDENT, ids=[c.key for c in SIZE_DEPENDENT])
def test_full_size(check):
    with _core.scaled_full_suite(SLOW_SCALE):
        r = check.run(quick=False)
    if r.status == "skip":
        pytest.skip(r.note)
    assert r.passed, r
