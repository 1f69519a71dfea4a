"""Sampling-based leg IK (thesis 6.4.3, Algorithm 1): :class:`SamplingLegIK`.

A database of seeded joint-space samples binned into fixed-resolution position cells, with a
6-D kD-tree (position + modified Rodrigues parameters, eq. 6.10-6.11, weighted per eq. 6.7)
in each cell; candidates are re-ranked by the exact eq. 6.7 distance and optionally refined
by the numerical solver (6.4.1).  Databases are cached on disk and in process.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.spatial import cKDTree

from heeltoe_model.ik_common import (
    _CACHE_VERSION,
    IKError,
    LegIK,
    _as_target,
    _as_targets,
    _fmt_target,
    _mirror_joints,
    _mirror_pose,
)
from heeltoe_model.ik_numerical import NumericalLegIK
from heeltoe_model.ik_orientation import mrp_from_quat, se3_distance
from heeltoe_model.joints import LEG_JOINTS
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import RobotParams, generate_urdf
from heeltoe_model.rotations import quat_from_matrix, quat_from_matrix_many

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SamplingSettings:
    """What the database is built from (part of its cache key).

    Joint-space region: ``hip_yaw``, ``hip_roll``, ``ankle_roll`` uniform in ±their half range,
    ``hip_pitch``, ``knee`` uniform in their ranges, and the *foot pitch* ``φ = q3 + q4 + q5``
    uniform in ±``foot_pitch`` (``q5 = φ - q3 - q4``; a unit-determinant shear of
    (q3, q4, q5), so the samples are still uniform in joint space, restricted to the walking
    workspace).  Samples with ankle pitch outside its limits or a sole position (relative to
    the hip point) outside ``workspace`` are rejected.  Ranges [rad], lengths [m].
    """

    n_samples: int = 250_000
    seed: int = 7
    resolution: float = 0.02  # cell edge [m]
    hip_yaw: float = 0.05
    hip_roll: float = 0.1
    ankle_roll: float = 0.1
    hip_pitch: tuple[float, float] = (-2.0, 1.2)
    knee: tuple[float, float] = (0.0, 2.6)
    foot_pitch: float = 0.75
    workspace: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = (
        (-0.38, 0.38),
        (-0.06, 0.06),
        (-0.71, -0.30),
    )
    w_t: float = 1.0  # eq. 6.7 translation weight [-]
    w_r: float | None = None  # eq. 6.7 rotation weight [m]; None: foot_length (see SamplingLegIK)
    candidates: int = 8  # kD-tree neighbours re-ranked by the exact eq. 6.7 distance


_DATABASES: dict[str, dict[tuple[int, int, int], _Cell]] = {}
"""Databases built in this process, by cache path (shared between SamplingLegIK instances)."""


def clear_memory_cache() -> None:
    """Forget the databases built in this process (the next SamplingLegIK reads the disk cache)."""
    _DATABASES.clear()


@dataclass
class _Cell:
    q: np.ndarray  # (n, 6) left-leg joints
    p: np.ndarray  # (n, 3) sole position relative to the hip point
    quat: np.ndarray  # (n, 4) sole orientation (x, y, z, w), w >= 0
    tree: cKDTree = field(repr=False)


class SamplingLegIK(LegIK):
    """Sampling-based IK database (thesis 6.4.3, Algorithm 1).

    Build (the joint samples are cached as ``.npz`` under ``$TMPDIR/heeltoe_ik_cache``, keyed
    by the URDF hash and the :class:`SamplingSettings`): draw ``n_samples`` seeded joint
    vectors of the left leg in the walking-workspace region, compute the sole pose by FK, and
    insert each pair (p, q) into the cell ``floor(p / resolution)`` of a dict of
    fixed-resolution cells (an octomap's leaf level); inside each cell a ``cKDTree`` over the 6-D keys::

        k = [w_t p, 2 w_r r],   r = MRP of the sole orientation (eq. 6.10)

    The factor 2 makes the key metric match eq. (6.7) with eq. (6.8) to first order: an MRP has
    ``|r| = tan(θ/4) ≈ θ/4`` while eq. (6.8) is ``θ/2``.  The tree's Euclidean norm of the key
    difference lies within a factor √2 of eq. (6.7)'s sum ``w_t |Δp| + w_r ρ_r``, so the
    ``candidates`` nearest keys are re-ranked with the exact eq. (6.7) and the best is returned.

    Default ``w_r = l_f`` [m]: ``w_r ρ_r = l_f θ / 2`` is the displacement of the toe (or heel)
    edge by the orientation error, comparable with the position error.

    Query: locate the target's cell; an empty or missing cell means "not in the reachable
    database" -> :class:`IKError` at once (the thesis' reachability test); else the nearest
    sample of that cell.  The raw answer is within the cell of the target, so
    ``|FK(q) - p| <= resolution √3`` (``position_tolerance``); its orientation error is
    whatever the sampling density gives (measured in the bench).  ``refine=True`` (what
    :func:`make_ik`, hence the planner, uses) takes the raw answer as the initial guess of one
    local damped-least-squares run (:class:`NumericalLegIK`), as the thesis does, which makes it
    exact to 1e-10 where the joint limits allow; in a trajectory (:meth:`solve_many`) a run that
    stalls is retried from the previous sample's solution, and a target in an empty cell takes
    as its seed the database's nearest sample (a kD-tree over all cells; the raw database
    refuses it: table 7.1's trunk sway puts the feet up to ~0.1 m sideways of the hips, beyond
    the sampled ±0.06 m workspace).  The planner checks FK(q) against the targets after any method.

    One database serves both legs: the right leg is the mirror image of the left through the
    xz plane (:func:`_mirror_pose`), which requires the sampled yaw/roll ranges to be
    symmetric (they are ± half ranges).
    """

    method = "sampling"

    def __init__(
        self,
        robot: RobotParams,
        settings: SamplingSettings | None = None,
        *,
        refine: bool = False,
        kinematics: RobotKinematics | None = None,
        cache_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        super().__init__(robot)
        self.settings = settings if settings is not None else SamplingSettings()
        s = self.settings
        if s.n_samples < 1 or s.resolution <= 0.0 or s.candidates < 1:
            raise IKError(
                f"sampling settings need n_samples >= 1, resolution > 0, candidates >= 1; got "
                f"{s.n_samples}, {s.resolution}, {s.candidates}"
            )
        self.w_t = float(s.w_t)
        self.w_r = float(s.w_r) if s.w_r is not None else float(robot.foot_length)
        self.position_tolerance = s.resolution * math.sqrt(3.0)
        self.orientation_tolerance = math.inf  # raw accuracy depends on the sample density
        self.refine = bool(refine)
        self._refiner = NumericalLegIK(robot, kinematics) if refine else None
        if self._refiner is not None:
            self.position_tolerance = 1e-6
            self.orientation_tolerance = 1e-6
        self.cache_dir = Path(cache_dir) if cache_dir else Path(os.environ.get("TMPDIR", "/tmp")) / "heeltoe_ik_cache"
        self.build_seconds = 0.0
        self.loaded_from_cache = False
        self._cells = self._load_or_build()
        self.n_cells = len(self._cells)
        self._global: tuple[np.ndarray, cKDTree] | None = None  # refine mode: seeds outside the cells

    # ---- database ----------------------------------------------------------------------
    def cache_key(self) -> str:
        """Hash of the URDF text, the settings and the weights (the cache file name)."""
        text = generate_urdf(self.robot) + repr(self.settings) + repr((self.w_t, self.w_r)) + _CACHE_VERSION
        return hashlib.sha1(text.encode()).hexdigest()[:16]

    def cache_path(self) -> Path:
        return self.cache_dir / f"sampling_ik_{self.robot.name}_{self.cache_key()}.npz"

    def _load_or_build(self) -> dict[tuple[int, int, int], _Cell]:
        """The cells from the cached joint samples if present, else sample (and cache) them.

        Only the joint samples are cached (``.npz``, no pickle): drawing them is the slow part
        (rejection sampling); FK, binning and the per-cell trees are rebuilt in ~0.1 s.
        """
        path = self.cache_path()
        memo = _DATABASES.get(str(path))
        if memo is not None:  # this process already built it: cells are read-only, share them
            self.loaded_from_cache = True
            return memo
        t0 = time.perf_counter()
        q: np.ndarray | None = None
        if path.is_file():
            try:
                with np.load(path, allow_pickle=False) as data:
                    q = np.asarray(data["q"], dtype=float)
                if q.shape != (self.settings.n_samples, 6) or not np.all(np.isfinite(q)):
                    q = None
            except Exception as err:  # noqa: BLE001 - any broken cache file is rebuilt
                _log.warning("sampling IK cache %s unreadable (%s); rebuilding", path, err)
                q = None
        self.loaded_from_cache = q is not None
        if q is None:
            q = self.sample_joints()
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(path.name + f".tmp{os.getpid()}.npz")
                np.savez(tmp, q=q)
                os.replace(tmp, path)
            except OSError as err:
                _log.warning("cannot write sampling IK cache %s: %s", path, err)
        cells = self.cells_from_samples(q)
        self.build_seconds = time.perf_counter() - t0
        _DATABASES[str(path)] = cells
        return cells

    def sample_joints(self) -> np.ndarray:
        """The seeded joint samples (n_samples, 6) of the left leg (Algorithm 1's loop)."""
        s = self.settings
        rng = np.random.default_rng(s.seed)
        lo, hi = self.lower["l_"], self.upper["l_"]

        def rng_range(a: float, b: float, i: int) -> tuple[float, float]:
            return max(a, lo[i]), min(b, hi[i])

        ranges = [
            rng_range(-s.hip_yaw, s.hip_yaw, 0),
            rng_range(-s.hip_roll, s.hip_roll, 1),
            rng_range(*s.hip_pitch, 2),
            rng_range(*s.knee, 3),
            (-s.foot_pitch, s.foot_pitch),  # φ, mapped to q5 below
            rng_range(-s.ankle_roll, s.ankle_roll, 5),
        ]
        for i in (0, 1, 5):
            if abs(ranges[i][0] + ranges[i][1]) > 1e-12:
                raise IKError(f"sampled range of {LEG_JOINTS[i]} {ranges[i]} must be symmetric (mirror)")
        a = np.array([r[0] for r in ranges])
        b = np.array([r[1] for r in ranges])
        ws = np.array(s.workspace)
        hip = self.geometry.hip_point("l_")
        kept: list[np.ndarray] = []
        n_kept = 0
        while n_kept < s.n_samples:
            m = max(1024, 3 * (s.n_samples - n_kept))
            u = a + (b - a) * rng.random((m, 6))
            u[:, 4] = u[:, 4] - u[:, 2] - u[:, 3]  # q5 = φ - q3 - q4
            ok = (u[:, 4] >= lo[4]) & (u[:, 4] <= hi[4])
            u = u[ok]
            _, p = self.geometry.fk_many("l_", u)
            rel = p - hip
            ok = np.all((rel >= ws[:, 0]) & (rel <= ws[:, 1]), axis=1)
            u = u[ok][: s.n_samples - n_kept]
            kept.append(u)
            n_kept += len(u)
        return np.concatenate(kept)

    def _keys(self, p_rel: np.ndarray, quat: np.ndarray) -> np.ndarray:
        return np.concatenate([self.w_t * p_rel, 2.0 * self.w_r * mrp_from_quat(quat)], axis=-1)

    def _cell_index(self, p_rel: np.ndarray) -> np.ndarray:
        return np.floor(p_rel / self.settings.resolution).astype(np.int64)

    def build(self) -> dict[tuple[int, int, int], _Cell]:
        """Algorithm 1 from scratch (no cache): sample, FK, insert into cells, kD-tree per cell."""
        return self.cells_from_samples(self.sample_joints())

    def cells_from_samples(self, q: np.ndarray) -> dict[tuple[int, int, int], _Cell]:
        """FK of the joint samples (n, 6), binned into cells with a kD-tree each."""
        R, p = self.geometry.fk_many("l_", q)
        p_rel = p - self.geometry.hip_point("l_")
        quat = quat_from_matrix_many(R)
        keys = self._keys(p_rel, quat)
        idx = self._cell_index(p_rel)
        order = np.lexsort((idx[:, 2], idx[:, 1], idx[:, 0]))
        idx_sorted = idx[order]
        change = np.flatnonzero(np.any(np.diff(idx_sorted, axis=0) != 0, axis=1)) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [len(order)]])
        cells: dict[tuple[int, int, int], _Cell] = {}
        for a, b in zip(starts, ends):
            sel = order[a:b]
            key = (int(idx_sorted[a, 0]), int(idx_sorted[a, 1]), int(idx_sorted[a, 2]))
            cells[key] = _Cell(q[sel].copy(), p_rel[sel].copy(), quat[sel].copy(), cKDTree(keys[sel]))
        return cells

    @property
    def n_samples(self) -> int:
        return int(sum(len(c.q) for c in self._cells.values()))

    # ---- queries -------------------------------------------------------------------------
    def _to_left(self, side: str, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p_rel = p - self.geometry.hip_point(side)
        if side == "r_":
            return _mirror_pose(R, p_rel)
        return R, p_rel

    def _best(self, cell: _Cell, p_rel: np.ndarray, quat: np.ndarray) -> np.ndarray:
        """Indices (m,) into the cell of the eq. (6.7)-nearest sample for (m,) queries."""
        k = min(self.settings.candidates, len(cell.q))
        _, cand = cell.tree.query(self._keys(p_rel, quat), k=k)
        cand = np.asarray(cand).reshape(len(p_rel), k)
        rho = se3_distance(cell.p[cand], cell.quat[cand], p_rel[:, None, :], quat[:, None, :], self.w_t, self.w_r)
        return cand[np.arange(len(p_rel)), np.argmin(np.asarray(rho).reshape(len(p_rel), k), axis=1)]

    def _empty_cell_error(self, side: str, p: np.ndarray, cell: tuple[int, int, int]) -> IKError:
        return IKError(
            f"{_fmt_target(side, p)} is not in the reachable database: cell {cell} "
            f"(resolution {self.settings.resolution} m, relative to the hip) holds no sample"
        )

    def solve(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        R, p = _as_target(side, R, p)
        Rl, pl = self._to_left(side, R, p)
        key = tuple(int(v) for v in self._cell_index(pl))
        cell = self._cells.get(key)  # type: ignore[arg-type]
        quat = quat_from_matrix(Rl)[None]
        if cell is None:
            seed = self._seed_near(pl, quat[0], key) if self._refiner is not None else None  # type: ignore[arg-type]
            if seed is None:
                raise self._empty_cell_error(side, p, key)  # type: ignore[arg-type]
            q = seed
        else:
            i = int(self._best(cell, pl[None], quat)[0])
            q = cell.q[i].copy()
        if side == "r_":
            q = _mirror_joints(q)
        if self._refiner is not None:
            q = self._refine_one(side, R, p, q, None)
        return q

    def _refine_one(self, side: str, R: np.ndarray, p: np.ndarray, q0: np.ndarray, q_prev: np.ndarray | None) -> np.ndarray:
        """The thesis' use of the database (6.4.3): its answer ``q0`` is the initial guess of a
        local numerical solve.  If that run stalls, the previous sample's solution ``q_prev`` (a
        trajectory's warm start) is tried; the best iterate is returned (the caller checks FK)."""
        assert self._refiner is not None
        q, err, _ = self._refiner._attempt(side, pin.SE3(R, p), q0)  # noqa: SLF001 - same module
        if err >= self._refiner.tolerance and q_prev is not None:
            q2, err2, _ = self._refiner._attempt(side, pin.SE3(R, p), q_prev)  # noqa: SLF001
            if err2 < err:
                q = q2
        return q

    def _seed_near(self, pl: np.ndarray, quat: np.ndarray, key: tuple[int, int, int]) -> np.ndarray | None:
        """For a target in an empty cell (refine mode only): the left-leg joints of the database
        sample whose key is nearest (one kD-tree over the whole database, built on first use),
        i.e. the closest pose the database holds, usually on its workspace's boundary; None if
        the database is empty.  ``key`` (the empty cell) is unused but kept for the message."""
        del key
        if self._global is None:
            cells = list(self._cells.values())
            if not cells:
                return None
            qs = np.concatenate([c.q for c in cells])
            keys = np.concatenate([self._keys(c.p, c.quat) for c in cells])
            self._global = (qs, cKDTree(keys))
        qs, tree = self._global
        _, i = tree.query(self._keys(pl[None], quat[None])[0])
        return qs[int(i)].copy()

    def solve_many(self, side: str, R: Any, p: Any, q_seed: Any = None) -> np.ndarray:
        R, p = _as_targets(side, R, p)
        Rl, pl = self._to_left(side, R, p)
        quat = quat_from_matrix_many(Rl)
        idx = self._cell_index(pl)
        out = np.empty((len(p), 6))
        uniq, inverse = np.unique(idx, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        for u in range(len(uniq)):
            key = (int(uniq[u, 0]), int(uniq[u, 1]), int(uniq[u, 2]))
            sel = np.flatnonzero(inverse == u)
            cell = self._cells.get(key)
            if cell is None:
                seeds = [self._seed_near(pl[k], quat[k], key) for k in sel] if self._refiner is not None else [None]
                missing = [int(k) for k, sd in zip(sel, seeds) if sd is None]
                if missing:
                    k = missing[0]
                    raise IKError(f"sample {k} of {len(p)}: {self._empty_cell_error(side, p[k], key)}")
                out[sel] = np.array(seeds)
                continue
            out[sel] = cell.q[self._best(cell, pl[sel], quat[sel])]
        if side == "r_":
            out = _mirror_joints(out)
        if self._refiner is not None:
            prev: np.ndarray | None = None
            for k in range(len(p)):
                out[k] = self._refine_one(side, R[k], p[k], out[k], prev)
                prev = out[k]
        return out
