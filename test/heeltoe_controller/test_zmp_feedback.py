"""The ZMP error of tick step 4 (heeltoe_controller.zmp_feedback) against its closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from heeltoe_controller.controller_config import MAX_CATCH_UP_STEPS, ControllerConfig
from heeltoe_controller.preview_control import PreviewLaw, gain_synthesis
from heeltoe_controller.zmp_feedback import propagate_missed, saturating_step, zmp_error

D = np.array([0.8, 0.0, -0.05])  # one axis' row of D (eq. 5.10) [-, s, s²]
K = 200  # ticks of the test arrays


@pytest.fixture(scope="module")
def gains():
    return gain_synthesis(0.005, 50, D, 1.0, 1e-6)


def _arrays(seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    eps = rng.normal(0.0, 0.01, (K, 2))  # ε [m]
    zc = rng.normal(0.0, 0.05, (K, 2))  # p_ctrl [m]
    deps = np.diff(eps, axis=0, prepend=eps[:1])
    return eps, zc, deps


def _law(gains, seed: int = 1) -> PreviewLaw:
    law = PreviewLaw(gains)
    law.reset(np.random.default_rng(seed).normal(0.0, 0.01, (3, 2)))
    return law


def test_model_error_is_d_delta_minus_eps(gains) -> None:
    """zmp_feedback off (or no measurement): e = d0 X[0] + d2 X[2] - ε[k], p_model = p_ctrl + e."""
    eps, zc, _ = _arrays()
    law = _law(gains)
    hist = np.zeros((5, 2))
    filt = np.array([0.3, -0.2])
    for cfg, meas in ((ControllerConfig(zmp_feedback=False), np.array([1.0, 1.0])), (ControllerConfig(), None)):
        e, p_model, f = zmp_error(law, D, eps, zc, hist, 7, cfg, meas, filt)
        want = D[0] * law.X[0] + D[2] * law.X[2] - eps[7]
        np.testing.assert_allclose(e, want, rtol=0.0, atol=1e-15)
        np.testing.assert_allclose(p_model, zc[7] + want, rtol=0.0, atol=1e-15)
        np.testing.assert_array_equal(hist[7 % 5], p_model)
        assert f is filt  # the filter state is untouched without feedback


def test_undelayed_unfiltered_error_is_measured_minus_aim(gains) -> None:
    """d = 0, gain 1, no filter: e[k] = p_meas[k] - p_ctrl[k] exactly (to rounding)."""
    eps, zc, _ = _arrays()
    law = _law(gains)
    meas = np.array([0.012, -0.034])
    e, _, f = zmp_error(law, D, eps, zc, np.zeros((3, 2)), 4, ControllerConfig(), meas, np.zeros(2))
    np.testing.assert_allclose(e, meas - zc[4], rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(f, meas - (zc[4] + D[0] * law.X[0] + D[2] * law.X[2] - eps[4]), atol=1e-15)


def test_delayed_filtered_error_and_clip(gains) -> None:
    """e = e_model + g f, f = f_prev + a (p_meas - p_model[k-d] - f_prev), a = Δt / (T + Δt); clipped."""
    eps, zc, _ = _arrays()
    law = _law(gains)
    cfg = ControllerConfig(zmp_delay_ticks=2, zmp_filter_time=0.02, zmp_feedback_gain=0.5)
    hist = np.zeros((cfg.zmp_delay_ticks + 3, 2))
    hist[(9 - 2) % hist.shape[0]] = [0.01, 0.02]  # the model ZMP of tick k - d
    meas, prev = np.array([0.05, -0.01]), np.array([0.002, 0.004])
    e, _, f = zmp_error(law, D, eps, zc, hist, 9, cfg, meas, prev)
    a = cfg.dt / (cfg.zmp_filter_time + cfg.dt)
    f_want = prev + a * (meas - np.array([0.01, 0.02]) - prev)
    e_model = D[0] * law.X[0] + D[2] * law.X[2] - eps[9]
    np.testing.assert_allclose(f, f_want, rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(e, e_model + 0.5 * f_want, rtol=0.0, atol=1e-15)
    tight = ControllerConfig(zmp_delay_ticks=2, zmp_error_limit=1e-4)
    e, _, _ = zmp_error(law, D, eps, zc, hist, 9, tight, np.array([1.0, -1.0]), prev)
    np.testing.assert_array_equal(np.abs(e), [1e-4, 1e-4])


def test_saturating_step_clips_and_holds_the_integral(gains) -> None:
    """δ beyond ±lim is clipped, its outward velocity and its acceleration zeroed; True when clipped."""
    _, _, deps = _arrays()
    law = _law(gains)
    assert saturating_step(law, np.array([50.0, 0.0]), deps[1:51], 1e-3)  # a huge x error saturates x
    assert abs(law.X[0, 0]) == pytest.approx(1e-3)
    assert law.X[2, 0] == 0.0 and law.u[0] == 0.0
    assert law.X[1, 0] * law.X[0, 0] <= 0.0
    free = _law(gains)
    assert not saturating_step(free, np.zeros(2), np.zeros((50, 2)), 1.0)


def test_propagate_missed_steps_at_most_the_catch_up_limit(gains) -> None:
    """Missed ticks start .. k-1 are stepped on the model error, the last MAX_CATCH_UP_STEPS only."""
    eps, zc, deps = _arrays()
    eps = np.concatenate([eps] * 3)
    zc = np.concatenate([zc] * 3)
    deps = np.concatenate([deps] * 3)
    k = MAX_CATCH_UP_STEPS + 10
    a, b = _law(gains), _law(gains)
    hist = np.zeros((k + 1, 2))
    propagate_missed(a, D, eps, deps, zc, hist, 0, k, 50)
    for j in range(k - MAX_CATCH_UP_STEPS, k):  # the same by hand
        b.step(D[0] * b.X[0] + D[2] * b.X[2] - eps[j], deps[j + 1 : j + 51])
    np.testing.assert_array_equal(a.X, b.X)
    assert not hist[: k - MAX_CATCH_UP_STEPS].any() and hist[k - MAX_CATCH_UP_STEPS : k].all()
