"""The optimised controller tick (issue #13 item 3) gives the outputs of the code before it:
every per-tick output of an in-process closed-loop walk (joint commands, ZMPs, trunk command,
estimate, preview state, counters) within 1e-12 of ``data/tick_fingerprint.npz``, recorded with
the unoptimised code (``tick_fingerprint.py``), for each trunk state source.  The estimator's
ground correction (2026-12-25, ``heeltoe_controller.estimator.GROUND_TIME``) is newer than the
fingerprint and is switched off here: this test compares the optimised tick with the code it
replaced; the correction has its own tests (``test_estimator.py``)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import tick_fingerprint  # noqa: E402


@pytest.mark.parametrize("source", tick_fingerprint.SOURCES)
def test_tick_outputs_match_the_fingerprint(source: str, monkeypatch: pytest.MonkeyPatch) -> None:
    import heeltoe_controller.estimator as estimator_module

    monkeypatch.setattr(estimator_module, "GROUND_TIME", None)
    ref = np.load(tick_fingerprint.DATA)
    got = tick_fingerprint.record(source)
    for key, value in got.items():
        want = ref[f"{source}.{key}"]
        assert value.shape == want.shape, key
        if value.dtype.kind in "US":
            assert (value == want).all(), key
        else:
            np.testing.assert_allclose(value, want, rtol=0.0, atol=1e-12, equal_nan=True, err_msg=key)
