"""The walk aids of heeltoe_controller.stabilizer on their own, against their laws' closed forms
(one Euler step), on small hand-made contact tables; the controller-level tests are in
test_walk_aids.py."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from heeltoe_controller.stabilizer.ankle_damping import ANKLE_LIMIT, AnkleDamping, AnkleDampingConfig, cop_in_foot_axes
from heeltoe_controller.stabilizer.contact_geometry import SWING_TOLERANCE, ContactGeometry, load_share_right
from heeltoe_controller.stabilizer.force_difference import ForceDifferenceConfig, ForceDifferenceControl
from heeltoe_controller.stabilizer.swing_feedback import SwingFeedbackConfig, SwingFootFeedback
from heeltoe_controller.stabilizer.touchdown import TOUCHDOWN_LEAK, TouchdownAdaptation, TouchdownConfig
from heeltoe_model.rotations import rotate

DT = 0.005
K = 6


def _geometry(**kw) -> ContactGeometry:
    """K ticks of flat feet side by side in contact, reference between them; override any table."""
    sole_p = np.zeros((K, 2, 3))
    sole_p[:, 0, 1], sole_p[:, 1, 1] = 0.1, -0.1
    grid = SimpleNamespace(
        contact=np.ones((K, 2), dtype=bool), sole_p=sole_p, sole_R=np.tile(np.eye(3), (K, 2, 1, 1)), zmp=np.zeros((K, 2))
    )
    tables = dict(
        grid=grid, lowest_edge=np.zeros((K, 2)), in_swing=np.zeros((K, 2), dtype=bool),
        segments=np.zeros((K, 2, 2, 2)), both_flat=np.zeros(K, dtype=bool), share_right=np.full(K, 0.5),
        cop_s=np.zeros((K, 2)), cop_t=np.zeros((K, 2)),
    )
    tables.update(kw)
    return ContactGeometry(**tables)  # type: ignore[arg-type]


def replace_grid(**kw) -> SimpleNamespace:
    """The default grid of :func:`_geometry` with some fields replaced."""
    return SimpleNamespace(**{**vars(_geometry().grid), **kw})


# ---- force difference control -----------------------------------------------------------------------
def test_force_difference_is_one_euler_step_of_its_law():
    """dΔz/dt = K_f ((2 α_r - 1) F - (F_r - F_l)) - Δz / T_f: from Δz = 1 mm with α_r = 0.75 and
    F_l, F_r = 300, 100 N the next Δz is 1e-3 + Δt (K_f 400 - 1e-3 / T_f); the sole shifts are
    ±Δz/2 (l up, r down)."""
    cfg = ForceDifferenceConfig(gain=2e-5, time=0.5, limit=0.01, contact_force=20.0, dt=DT)
    fd = ForceDifferenceControl()
    fd.prepare(cfg, _geometry(share_right=np.full(K, 0.75)))
    fd.dz = 1e-3
    fd.update(1, np.array([300.0, 100.0]))
    err = (2 * 0.75 - 1) * 400.0 - (100.0 - 300.0)
    assert fd.dz == pytest.approx(1e-3 + DT * (2e-5 * err - 1e-3 / 0.5), rel=1e-12)
    assert fd.sole_z_shift(0) == 0.5 * fd.dz and fd.sole_z_shift(1) == -0.5 * fd.dz


def test_force_difference_lifts_an_early_swing_foot_leaks_on_flat_feet_and_is_limited():
    """Only r planned in contact and 200 N on l (an early touchdown): α_r = 1, so Δz grows by
    Δt K_f 2 F_l, lifting l (+Δz/2); both feet flat: Δz only leaks; unloaded (<= contact_force in
    all): nothing; a lasting error is clipped to the limit; gain 0: off."""
    contact = np.array([[False, True]] * K)
    cfg = ForceDifferenceConfig(gain=1e-5, time=1.0, limit=0.004, dt=DT)
    fd = ForceDifferenceControl()
    fd.prepare(cfg, _geometry(grid=replace_grid(contact=contact)))
    fd.update(0, np.array([200.0, 500.0]))
    assert fd.dz == pytest.approx(DT * 1e-5 * (700.0 - 300.0))  # α_r = 1: ΔF_d - ΔF = 2 F_l
    fd.prepare(cfg, _geometry(both_flat=np.ones(K, dtype=bool)))
    before = fd.dz
    fd.update(0, np.array([200.0, 500.0]))
    assert fd.dz == pytest.approx(before * (1 - DT / 1.0))
    before = fd.dz
    fd.update(0, np.array([5.0, 5.0]))
    assert fd.dz == before
    fd.prepare(cfg, _geometry(grid=replace_grid(contact=contact)))
    for _ in range(1000):
        fd.update(0, np.array([600.0, 0.0]))
    assert fd.dz == pytest.approx(0.004)
    off = ForceDifferenceControl()
    off.prepare(replace(cfg, gain=0.0), _geometry())
    off.update(0, np.array([600.0, 0.0]))
    assert off.dz == 0.0


# ---- touchdown adaptation ---------------------------------------------------------------------------
def test_touchdown_takes_the_height_an_armed_foot_is_loaded_at_once_and_lets_it_leak():
    """A swing foot planned 5 mm up (armed), loaded at h_c = 0.2 mm: offset h_c (1 - Δt/T_leak),
    the sole command h_c (1 - Δt/T_leak) - h(k+1) higher; not taken again while still loaded
    (fired once); a foot loaded without having been armed (in swing, but never more than
    ARM_HEIGHT = 1 mm up) gets nothing."""
    low = np.array([[5e-3, 0.0], [2e-4, 0.0], [1e-4, 0.0], [0.0, 0.0], [5e-4, 0.0], [4e-4, 0.0]])
    geo = _geometry(lowest_edge=low, in_swing=low > SWING_TOLERANCE)
    td = TouchdownAdaptation()
    td.prepare(TouchdownConfig(enabled=True, contact_force=20.0, dt=DT), geo)
    td.update(0, np.array([0.0, 500.0]))
    assert td.armed[0] and td.offset[0] == 0.0
    td.update(1, np.array([100.0, 400.0]))
    h = 2e-4 * (1 - DT / TOUCHDOWN_LEAK)
    assert td.offset[0] == pytest.approx(h) and not td.armed[0]
    assert td.sole_z_shift(0, 2) == pytest.approx(h - 1e-4)
    assert td.sole_z_shift(0, 3) == pytest.approx(h)
    td.update(2, np.array([100.0, 400.0]))
    assert td.offset[0] == pytest.approx(h * (1 - DT / TOUCHDOWN_LEAK))
    fresh = TouchdownAdaptation()
    fresh.prepare(TouchdownConfig(enabled=True, dt=DT), geo)
    for k in (4, 5):
        fresh.update(k, np.array([100.0, 400.0]))
    assert fresh.offset[0] == 0.0 and fresh.sole_z_shift(0, 5) == 0.0


# ---- ankle damping ----------------------------------------------------------------------------------
def test_ankle_damping_is_one_euler_step_of_its_pitch_and_roll_laws():
    """Foot l loaded with 400 N, its CoP 2 cm ahead and 1 cm left of targets (s_d, t_d) =
    (1 cm, 0): θ = -Δt F 0.02 / D, φ = +Δt F 0.01 / D_r (then the leak); the unloaded or swing
    foot only leaks; both are limited to ANKLE_LIMIT."""
    geo = _geometry(cop_s=np.full((K, 2), 0.01), in_swing=np.array([[False, True]] * K))
    ad = AnkleDamping()
    ad.prepare(AnkleDampingConfig(pitch_damping=1000.0, roll_damping=500.0, time=1.0, dt=DT), geo)
    ankle = {"l_": (np.eye(3), np.zeros(3)), "r_": (np.eye(3), np.array([0.0, -0.2, 0.0]))}
    cop = {"l_": np.array([0.03, 0.01, 0.0]), "r_": np.array([0.05, -0.2, 0.0])}
    ad.roll[1] = 0.01
    ad.update(0, np.array([400.0, 400.0]), cop, ankle)
    assert ad.pitch[0] == pytest.approx(-DT * 400 * 0.02 / 1000 * (1 - DT))
    assert ad.roll[0] == pytest.approx(DT * 400 * 0.01 / 500 * (1 - DT))
    assert ad.pitch[1] == 0.0 and ad.roll[1] == pytest.approx(0.01 * (1 - DT))  # in swing: only the leak
    for _ in range(2000):
        ad.update(0, np.array([400.0, 0.0]), {"l_": np.array([0.3, 0.2, 0.0])}, ankle)
    assert ad.pitch[0] == -ANKLE_LIMIT and ad.roll[0] == ANKLE_LIMIT


def test_ankle_damping_turns_the_sole_about_its_cop_target_point():
    """The turned sole keeps its CoP target point s_d x_f where it was (1e-15), is pitched by θ
    about y and then rolled by φ about its own x axis."""
    geo = _geometry(cop_s=np.full((K, 2), 0.04))
    ad = AnkleDamping()
    ad.prepare(AnkleDampingConfig(pitch_damping=1.0, dt=DT), geo)
    ad.pitch[0], ad.roll[0] = 0.03, -0.02
    R0 = rotate(np.array([0.0, 0.0, 0.3]), np.eye(3))
    p0 = np.array([0.05, 0.1, -0.5])
    p, R = ad.turn_sole(0, 1, tuple(p0), R0)
    sd = np.array([0.04, 0.0, 0.0])
    np.testing.assert_allclose(np.asarray(p) + R @ sd, p0 + R0 @ sd, atol=1e-15)
    c, s, cr, sr = math.cos(0.03), math.sin(0.03), math.cos(-0.02), math.sin(-0.02)
    Ry = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    np.testing.assert_allclose(R0.T @ R, Ry @ Rx, atol=1e-15)
    p1, R1 = AnkleDamping().turn_sole(0, 1, tuple(p0), R0)  # nothing to turn: the same pose, untouched
    assert p1 == tuple(p0) and R1 is R0


def test_the_measured_cop_is_taken_along_the_foots_horizontal_axes():
    """A foot yawed by 90 deg with its CoP 3 cm along world y from the ankle: s = 0.03 along the
    foot's x, t = 0; no CoP: nan."""
    Rz = rotate(np.array([0.0, 0.0, math.pi / 2]), np.eye(3))
    s, t = cop_in_foot_axes(np.array([1.0, 2.03, 0.0]), Rz, np.array([1.0, 2.0, 0.1]))
    assert s == pytest.approx(0.03) and t == pytest.approx(0.0, abs=1e-15)
    assert all(math.isnan(v) for v in cop_in_foot_axes(None, Rz, np.zeros(3)))


# ---- swing foot feedback ----------------------------------------------------------------------------
def test_swing_feedback_places_the_sole_in_odom_and_fades_its_offset_along_a_smoothstep():
    """In swing the sole target is R_bᵀ (p_odom - p_b) with R_bᵀ R_odom; after touchdown the frozen
    offset fades as s(w) = w² (3 - 2w), w falling by Δt / T per tick, to the plain target."""
    in_swing = np.zeros((K, 2), dtype=bool)
    in_swing[0, 0] = True
    geo = _geometry(in_swing=in_swing)
    T = 4 * DT  # four ticks of fade
    sf = SwingFootFeedback()
    sf.prepare(SwingFeedbackConfig(enabled=True, fade_time=T, dt=DT), geo)
    Rb = rotate(np.array([0.01, -0.02, 0.0]), np.eye(3))
    pb = np.array([0.01, 0.0, 0.6])
    target, R = np.array([0.0, 0.1, -0.6]), np.eye(3)
    p, Rs = sf.sole_target(0, 0, target, R, (Rb, pb))
    np.testing.assert_allclose(Rb @ p + pb, geo.grid.sole_p[0, 0], atol=1e-15)
    np.testing.assert_allclose(Rb @ Rs, geo.grid.sole_R[0, 0], atol=1e-15)
    off = p - target
    for k, w in ((1, 0.75), (2, 0.5), (3, 0.25), (4, 0.0)):
        pk, _ = sf.sole_target(0, k, target, R, (Rb, pb))
        np.testing.assert_allclose(pk, target + w * w * (3 - 2 * w) * off, atol=1e-15)
    assert sf.sole_target(0, 5, target, R, (Rb, pb))[0] is target  # faded out: untouched
    off_aid = SwingFootFeedback()
    off_aid.prepare(SwingFeedbackConfig(enabled=False, dt=DT), geo)
    assert off_aid.sole_target(0, 0, target, R, (Rb, pb))[0] is target


def test_swing_feedback_fade_is_rate_limited_for_a_large_frozen_rotation():
    """max_rate ω_f: the fade takes T_i = max(T, |r_i| / ω_f) -- w falls by Δt / T_i per tick --, so
    a rotation of |r| = 0.1 rad with ω_f = 1.25 rad/s (|r| / ω_f = 16 Δt) fades in 16 ticks instead
    of T = 4 Δt; a small one (|r| / ω_f < T) in exactly T, bit for bit as without the limit."""
    T, rate = 4 * DT, 1.25
    n = 20
    in_swing = np.zeros((n, 2), dtype=bool)
    in_swing[0, 0] = True
    sole_p = np.zeros((n, 2, 3))
    grid = SimpleNamespace(contact=np.ones((n, 2), dtype=bool), sole_p=sole_p,
                           sole_R=np.tile(np.eye(3), (n, 2, 1, 1)), zmp=np.zeros((n, 2)))
    geo = replace(_geometry(), grid=grid, in_swing=in_swing)
    target, R = np.array([0.0, 0.1, -0.6]), np.eye(3)
    pb = np.array([0.0, 0.0, 0.6])

    def fade(angle: float, max_rate: float) -> list[np.ndarray]:
        sf = SwingFootFeedback()
        sf.prepare(SwingFeedbackConfig(enabled=True, fade_time=T, dt=DT, max_rate=max_rate), geo)
        Rb = rotate(np.array([0.0, angle, 0.0]), np.eye(3))  # the trunk pitched by `angle`
        out = [sf.sole_target(0, 0, target, R, (Rb, pb))[0]]
        assert float(np.linalg.norm(sf.rotation[0])) == pytest.approx(math.sin(angle), rel=1e-9)  # small-angle vector
        out += [np.asarray(sf.sole_target(0, k, target, R, (Rb, pb))[0]) for k in range(1, n)]
        return out

    big = fade(math.asin(0.1), rate)  # |r_i| = sin(angle) = 0.1 rad
    off = big[0] - target
    ticks = round(0.1 / rate / DT)
    assert ticks == 16 and 0.1 / rate == pytest.approx(ticks * DT)
    for k in range(1, ticks + 1):
        w = max(0.0, 1.0 - k * DT / (0.1 / rate))  # (the loop's w - Δt/T_i each tick, to rounding)
        np.testing.assert_allclose(big[k], target + w * w * (3 - 2 * w) * off, atol=1e-12)
    np.testing.assert_allclose(big[ticks], target, atol=1e-15)
    unlimited = fade(math.asin(0.1), 0.0)
    np.testing.assert_allclose(unlimited[4], target, atol=1e-15)  # today's: T = 4 ticks
    assert not np.allclose(big[4], target)
    small_limited, small_off = fade(0.004, rate), fade(0.004, 0.0)  # |r| / ω_f = 0.64 Δt < T
    for a, b in zip(small_limited, small_off):
        assert np.array_equal(a, b)  # bit-identical
    cfg = SwingFeedbackConfig(enabled=True, fade_time=T, dt=DT, max_rate=rate)
    assert cfg.fade_duration(np.array([0.0, 0.1, 0.0])) == pytest.approx(0.08)
    assert cfg.fade_duration(np.zeros(3)) == T and replace(cfg, max_rate=0.0).fade_duration(np.ones(3)) == T
    assert cfg.fade_duration(np.array([0.0, 0.0, 0.5])) == T  # yaw does not count, only the tilt
    assert cfg.fade_duration(np.array([0.06, 0.08, 0.5])) == pytest.approx(0.08)  # |r_xy| = 0.1 rad



def test_an_outward_roll_fades_at_the_roll_rate_and_an_inward_one_at_the_tilt_rate() -> None:
    """Issue #15, lateral pushes: foot i's frozen roll r_x that tilts the trunk over its own outer
    side (σ_i r_x > 0, σ = +1 left (0), -1 right (1)) fades at most at ROLL_RATE_SCALE ω_f:
    T_i = max(T, |r_xy| / ω_f, σ_i r_x / (ROLL_RATE_SCALE ω_f)); inward, pitch and yaw as before."""
    from heeltoe_controller.stabilizer.swing_feedback import ROLL_RATE_SCALE

    T, rate = 0.4, math.radians(10.0)
    cfg = SwingFeedbackConfig(enabled=True, fade_time=T, dt=DT, max_rate=rate)
    r = math.radians(6.2)  # the left foot's frozen roll after a 22.5 N s left push (in process)
    out_l, in_l = np.array([r, 0.0, 0.0]), np.array([-r, 0.0, 0.0])
    assert ROLL_RATE_SCALE == 0.5
    assert cfg.fade_duration(out_l, 0) == pytest.approx(r / (ROLL_RATE_SCALE * rate))  # 1.24 s
    assert cfg.fade_duration(-out_l, 1) == pytest.approx(r / (ROLL_RATE_SCALE * rate))  # the right foot, mirrored
    assert cfg.fade_duration(in_l, 0) == pytest.approx(r / rate)  # inward (a push towards the stance side): 0.62 s
    assert cfg.fade_duration(out_l, 1) == pytest.approx(r / rate)
    assert cfg.fade_duration(out_l) == pytest.approx(r / rate)  # no foot given: the tilt rule alone
    pitch = np.array([0.0, 0.1, 0.3])
    assert cfg.fade_duration(pitch, 0) == cfg.fade_duration(pitch, 1) == pytest.approx(0.1 / rate)
    small = np.array([math.radians(0.8), 0.0, 0.0])  # the un-pushed walk's largest frozen tilt: T stays
    assert cfg.fade_duration(small, 0) == T and cfg.fade_duration(-small, 1) == T
    assert replace(cfg, max_rate=0.0).fade_duration(out_l, 0) == T

# ---- contact tables, configs --------------------------------------------------------------------------
def test_the_load_share_follows_the_reference_between_the_feet_and_stays_on_a_flat_foot():
    """Left segment x in [0, 0.2] at y = 0, right one a point (an edge) at x = 0.5: a reference on
    the left segment asks nothing of the right foot (α_r = 0), at the right edge everything (1),
    halfway between the segments' facing ends 0.5."""
    seg = np.zeros((4, 2, 2, 2))
    seg[:, 0, 1, 0] = 0.2
    seg[:, 1, :, 0] = 0.5
    zmp = np.array([[0.1, 0.0], [0.5, 0.0], [0.35, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(load_share_right(seg, zmp), [0.0, 1.0, 0.5, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: ForceDifferenceConfig(time=0.0), r"force difference control: time = 0\.0 is outside \(0\.0"),
        (lambda: AnkleDampingConfig(pitch_damping=-1.0), r"ankle damping: pitch_damping = -1\.0 is outside \[0\.0"),
        (lambda: SwingFeedbackConfig(fade_time=math.nan), r"swing foot feedback: fade_time = nan"),
        (lambda: SwingFeedbackConfig(max_rate=-0.1), r"swing foot feedback: max_rate = -0\.1 is outside \[0\.0"),
        (lambda: TouchdownConfig(enabled=1), r"touchdown adaptation: enabled = 1 must be a bool"),  # type: ignore[arg-type]
    ],
)
def test_an_aid_config_out_of_range_is_refused_naming_the_value_and_the_limit(make, match):
    with pytest.raises(ValueError, match=match):
        make()
