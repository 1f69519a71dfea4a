"""The ZMP error the preview law is closed on, and the law's step (step 4 of the controller tick).

With the plan's trunk X_ref producing the plan's ZMP, the controller corrects the trunk by δ per
axis; the model error is ``e_model[k] = D δ[k] - ε[k]`` with ``D = (d0, 0, d2)`` and
``ε = p_ref - p_plan``, and the model ZMP ``p_model = p_ctrl + e_model``.  With
``zmp_feedback`` the error is the measured one, compared with the model ZMP of the tick the
measurement is ``zmp_delay_ticks`` = d old: ``e[k] = e_model[k] + g f[k]``, ``f`` the
disagreement ``p_meas - p_model[k-d]`` low-passed with time constant ``zmp_filter_time``
(heel-strike impacts make the measured ZMP jump by decimetres for a few ms) and ``g`` the
``zmp_feedback_gain``, clipped to ``zmp_error_limit`` per axis.  The law then steps (incremental
eq. 5.16, :class:`heeltoe_controller.preview_control.PreviewLaw`) with per-axis anti-windup while
|δ| is at ``max_correction`` and δ clipped to it.  Ticks missed between two observations are
propagated with the model error (no measurement for them), at most ``MAX_CATCH_UP_STEPS``.

The delayed measurement is used for the model mismatch only: ``p_model = p_ctrl + e_model``, so
for d = 0 (gain 1, no filter) ``e[k]`` is exactly ``p_meas[k] - p_ctrl[k]``, and for d > 0 the
fast, known part (the reference moving during the delay) is not mistaken for an error.
``zmp_error_limit`` defaults to 1 m (off, the thesis' loop): in PyBullet the load rocks between
the feet at heel strike and the measured ZMP jumps by decimetres for a few ticks.

The per-axis algebra runs on Python floats: element by element the same IEEE operations as the
(2,) numpy expressions, faster on the tick.
"""

from __future__ import annotations

import numpy as np

from heeltoe_controller.controller_config import MAX_CATCH_UP_STEPS, ControllerConfig
from heeltoe_controller.preview_control import PreviewLaw


def propagate_missed(
    law: PreviewLaw, d: np.ndarray, eps: np.ndarray, deps: np.ndarray, zc: np.ndarray, hist: np.ndarray,
    start: int, k: int, n: int,
) -> None:
    """Step ``law`` through the missed ticks ``start .. k-1`` (the last ``MAX_CATCH_UP_STEPS``) on
    the model error, recording each tick's model ZMP in the ring buffer ``hist`` (row j mod its length)."""
    for j in range(max(start, k - MAX_CATCH_UP_STEPS), k):
        e_model = d[0] * law.X[0] + d[2] * law.X[2] - eps[j]
        hist[j % hist.shape[0]] = zc[j] + e_model
        law.step(e_model, deps[j + 1 : j + 1 + n])


def zmp_error(
    law: PreviewLaw, d: np.ndarray, eps: np.ndarray, zc: np.ndarray, hist: np.ndarray, k: int,
    cfg: ControllerConfig, zmp_meas: np.ndarray | None, meas_filt: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(e[k], p_model[k], f[k]) of tick ``k`` (see the module docstring); ``meas_filt`` is f[k-1]
    (returned unchanged without a measurement or with ``zmp_feedback`` off); p_model[k] goes into
    ``hist``."""
    d0, d2 = float(d[0]), float(d[2])
    (X0x, X0y), _, (X2x, X2y) = law.X.tolist()
    ekx, eky = eps[k].tolist()
    emx = d0 * X0x + d2 * X2x - ekx  # e_model = d0 X[0] + d2 X[2] - ε[k]
    emy = d0 * X0y + d2 * X2y - eky
    zcx, zcy = zc[k].tolist()
    zmp_model = np.array([zcx + emx, zcy + emy])
    hist[k % hist.shape[0]] = zmp_model
    if cfg.zmp_feedback and zmp_meas is not None:
        kd = k - cfg.zmp_delay_ticks
        mtx, mty = (hist[kd % hist.shape[0]] if kd >= 0 else zc[0] - eps[0]).tolist()
        # the measurement's disagreement with the model, low-passed (time constant
        # zmp_filter_time): heel-strike impacts make the measured ZMP jump by decimetres for a
        # few ms, which the integral must not wind up on
        zmx, zmy = zmp_meas.tolist()
        rx, ry = zmx - mtx, zmy - mty
        if cfg.zmp_filter_time > 0.0:
            a = cfg.dt / (cfg.zmp_filter_time + cfg.dt)
            fx, fy = meas_filt.tolist()
            fx += a * (rx - fx)
            fy += a * (ry - fy)
        else:
            fx, fy = rx, ry
        meas_filt = np.array([fx, fy])
        gain = cfg.zmp_feedback_gain
        ex, ey = emx + gain * fx, emy + gain * fy
        e = np.array([ex, ey])
        lim_e = cfg.zmp_error_limit
        if abs(ex) > lim_e or abs(ey) > lim_e:
            e = np.clip(e, -lim_e, lim_e)
    else:
        e = np.array([emx, emy])
    return e, zmp_model, meas_filt


def saturating_step(law: PreviewLaw, e: np.ndarray, dwindow: np.ndarray, lim: float) -> bool:
    """One law step on the error ``e`` with the preview window Δε[k+1 .. k+N] ``dwindow``; an axis
    whose δ is at ±``lim`` does not integrate (anti-windup), and a δ beyond it is clipped (its
    outward velocity, its acceleration and that axis' u zeroed).  True when δ was clipped."""
    x0, y0 = law.X[0].tolist()
    if abs(x0) >= lim or abs(y0) >= lim:  # saturated, per axis (x, y): hold that axis' integral
        law.step(e, dwindow, integrate=np.array([not abs(x0) >= lim, not abs(y0) >= lim]))
    else:
        law.step(e, dwindow)
    X = law.X
    x0, y0 = X[0].tolist()
    if abs(x0) > lim or abs(y0) > lim:
        over = np.abs(X[0]) > lim
        X[0] = np.clip(X[0], -lim, lim)
        out_vel = over & (X[1] * X[0] > 0.0)
        X[1, out_vel] = 0.0
        X[2, over] = 0.0
        law.u[over] = 0.0
        return True
    return False
