"""The vectorised planner reproduces the plans of the per-sample code it replaced (issue #13,
item 4): every plan array within 1e-9 of the stored fingerprint (plan_fingerprint.py), and the
batched whole-body ZMP equals Pinocchio's per-sample centroidal momentum within 1e-9 m."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from plan_fingerprint import DATA, compare, scenarios  # noqa: E402

REF = json.loads(DATA.read_text())


@pytest.fixture(scope="module")
def plans():
    return scenarios()


@pytest.mark.parametrize("name", sorted(REF))
def test_plan_equals_fingerprint(plans, name):
    errs = compare(REF[name], plans[name])
    assert not errs, f"{name}: " + "; ".join(errs[:10])
