r"""The push map (issue #15), ROS-free: which push impulse the robot survives, per direction and gait instant.

``bench/bench_push_map.py`` (``make bench BENCH_ARGS=push_map``) runs the walks; this module is
its pure logic, so each piece is unit-tested without a node: the cells, their push times from the
plan's timing, the bisection, the classification of one ``walk.py`` run, the key names and the
aggregation.

Cells
-----
A *walking* cell is (gait instant, direction): the 4-step table 7.1 walk pushed once in step
``k = PUSH_STEP`` (= 2) on base_link for the sim's ``push_duration`` T (0.1 s), so the impulse is
J = F T [N s].  Step k is SS_k followed by DS_k (:mod:`heeltoe_planner.gait`, section 2.3:
SS_k = [T_k, T_k + t_ss), DS_k = [T_k + t_ss, T_k + t_s), T_k = t_start + (k - 1) t_s in plan
time); the instants, in sim time (the walk starts at ``start_delay``)::

    ss25, ss50, ss75:  t = start_delay + T_k + f t_ss            f = 0.25, 0.5, 0.75
    ds:                t = start_delay + T_k + t_ss + t_ds / 2   (the middle of DS_k)

rounded to the sim's 1 ms physics grid.  Table 7.1 (t_start 0.7 s, t_s 1.0 s, DSR 0.1) with
start_delay = 3.0 s: ss25 4.925 s, ss50 5.15 s, ss75 5.375 s, ds 5.65 s.  In SS_2 the right
foot is in stance and the left one swings.

A *standing* cell is a direction only: the robot stands (controller IDLE, at rest since the
approach ended) and is pushed at ``STAND_PUSH_TIME`` (3.0 s of sim time); the walk's start is
delayed to ``STAND_PUSH_TIME + STAND_WATCH`` so that the robot stands for ``STAND_WATCH`` (3 s)
after the push.  A fall in that window is a fall; a fall during the short walk after it is not
counted against the standing cell (it is reported: ``Outcome.fell_after_watch``).

Directions are angles in the base_link x-y plane, counter-clockwise from forward: 0° forward
(+x), 90° to the left (+y), 180° backward, 270° to the right; F = (J / T) (cos a, sin a).

Bisection
---------
:class:`Bisection` finds, to ``resolution`` (1.25 N s), the largest impulse survived: ``lo`` is
survived (0: the unpushed walk, checked once per configuration), the bracket's upper end ``hi``
is a guess, not a test.  It halves [lo, top] where top is the smallest fall found, or ``hi`` while
none is; once [lo, hi] is narrower than the resolution without a fall, ``hi`` itself is tested and,
survived, the bracket doubles (up to ``cap``).  With hi = 40 N s the map costs 5 walks per cell
when the cell's limit is below 40 N s (40 / 2^5 = 1.25).  A run that still says nothing about the
push after its retries counts as not survived (as a fall).

With a ``guess`` (the cell's result of an earlier run, bench/results.json) the search starts at it
instead: the guess and guess + 1.25 N s first, then galloping away from the guess (steps of 1, 2,
4, ... resolutions) until the limit is bracketed, then bisecting on the 1.25 N s grid: 2 walks when
the limit has not moved, ~2 + 2 log2(k) when it moved by k resolutions.  Both searches give the
limit to the resolution if survival is monotonic in J; where it is not (a chaotic fall), they may
stop at different sides of a non-monotonic stretch.

Keys
----
``<prefix>.walk_min_Ns`` (worst walking cell), ``<prefix>.walk_median_Ns``, ``<prefix>.stand_min_Ns``,
the same in m/s (``_mps``: J / M, M = ``total_mass`` of config/robot.yaml), and per cell
``<prefix>.walk.<instant>.dir<deg>_Ns`` / ``_mps`` and ``<prefix>.stand.dir<deg>_Ns`` / ``_mps``.
``<prefix>`` is ``push`` for the first configuration of the run and ``push.<config>`` for the
others; a ``--quick`` run inserts ``quick`` (``push.quick...``) so it never overwrites the map.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from heeltoe_planner.gait import Gait

PUSH_STEP = 2  # k: the step of the 4-step walk the push falls in
WALK_STEPS = 4
STAND_STEPS = 2  # the shortest walk the planner plans (n_steps >= 2), after the standing window
DIRECTIONS_DEG = (0, 45, 90, 135, 180, 225, 270, 315)
QUICK_DIRECTIONS_DEG = (0, 90, 180, 270)
INSTANTS = ("ds", "ss25", "ss50", "ss75")
QUICK_INSTANTS = ("ss50",)
SS_FRACTIONS = {"ss25": 0.25, "ss50": 0.5, "ss75": 0.75}
STAND_PUSH_TIME = 3.0  # [s] sim time of a standing push (the robot has stood since the 1 s approach)
STAND_WATCH = 3.0  # [s] the robot must stand this long after a standing push
RESOLUTION = 1.25  # [N s]
WALK_BRACKET = 40.0  # [N s] bisection's upper end while walking (40 / 2^5 = 1.25)
STAND_BRACKET = 80.0  # [N s] ... standing (80 / 2^6 = 1.25)
CAP_FACTOR = 4.0  # the bracket doubles at most up to CAP_FACTOR x its upper end
TIME_GRID = 1e-3  # [s] the sim's physics period: push times are rounded to it

WALK, STAND = "walk", "stand"
SURVIVED, FELL, INVALID = "survived", "fell", "invalid"


class PushMapError(ValueError):
    """A push-map input that names no cell, instant, direction or impulse the map can use."""


@dataclass(frozen=True)
class Cell:
    """One cell of the map: ``mode`` 'walk' (with ``instant``) or 'stand' (instant None), direction [deg]."""

    mode: str
    direction_deg: int
    instant: str | None = None

    def __post_init__(self) -> None:
        if self.mode not in (WALK, STAND):
            raise PushMapError(f"cell mode = {self.mode!r} must be {WALK!r} or {STAND!r}")
        if self.mode == WALK and self.instant not in INSTANTS:
            raise PushMapError(f"walking cell instant = {self.instant!r} must be one of {INSTANTS}")
        if self.mode == STAND and self.instant is not None:
            raise PushMapError(f"a standing cell has no gait instant (got {self.instant!r})")
        if not (isinstance(self.direction_deg, int) and 0 <= self.direction_deg < 360):
            raise PushMapError(f"direction_deg = {self.direction_deg!r} must be an integer in [0, 360)")

    @property
    def name(self) -> str:
        """'walk.ss50.dir045', 'stand.dir270'."""
        mid = f".{self.instant}" if self.instant else ""
        return f"{self.mode}{mid}.dir{self.direction_deg:03d}"


def cells(quick: bool = False, only: str | None = None) -> list[Cell]:
    """The map's cells: 8 directions x 4 instants walking, plus 8 standing (``quick``: 4
    directions x mid single support, no standing cells); ``only`` 'walk' or 'stand': those alone."""
    if only not in (None, WALK, STAND):
        raise PushMapError(f"only = {only!r} must be None, {WALK!r} or {STAND!r}")
    dirs = QUICK_DIRECTIONS_DEG if quick else DIRECTIONS_DEG
    instants = QUICK_INSTANTS if quick else INSTANTS
    out = [] if only == STAND else [Cell(WALK, d, i) for i in instants for d in dirs]
    if only != WALK and not quick:
        out += [Cell(STAND, d) for d in dirs]
    return out


def _on_grid(t: float) -> float:
    return round(round(t / TIME_GRID) * TIME_GRID, 6)


def push_time(gait: Gait, instant: str, start_delay: float, step: int = PUSH_STEP) -> float:
    """Sim time [s] of the push at ``instant`` of step ``step`` of ``gait`` (module docstring;
    plan time 0 = sim time ``start_delay``), on the 1 ms grid."""
    if instant not in INSTANTS:
        raise PushMapError(f"instant = {instant!r} must be one of {INSTANTS}")
    if not 1 <= step <= gait.n_steps:
        raise PushMapError(f"step = {step} must be in [1, n_steps = {gait.n_steps}]")
    kind = "ds" if instant == "ds" else "ss"
    ph = next(p for p in gait.phases if p.kind == kind and p.step_index == step)
    frac = 0.5 if kind == "ds" else SS_FRACTIONS[instant]
    return _on_grid(start_delay + ph.t0 + frac * (ph.t1 - ph.t0))


def stand_start_delay() -> float:
    """start_delay [s] of a standing trial: the walk starts STAND_WATCH after the push."""
    return STAND_PUSH_TIME + STAND_WATCH


def push_force(impulse_Ns: float, direction_deg: float, duration_s: float) -> tuple[float, float]:
    """(F_x, F_y) [N] on base_link giving ``impulse_Ns`` [N s] over ``duration_s`` [s] at
    ``direction_deg`` (counter-clockwise from +x): F = J / T (cos a, sin a)."""
    if not (math.isfinite(impulse_Ns) and impulse_Ns >= 0.0):
        raise PushMapError(f"impulse = {impulse_Ns} N s must be finite and >= 0")
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise PushMapError(f"push duration = {duration_s} s must be finite and > 0")
    a = math.radians(direction_deg)
    f = impulse_Ns / duration_s
    fx, fy = f * math.cos(a), f * math.sin(a)
    # exact zeros on the axes (cos 90° is 6e-17): the walk.py argument reads cleanly
    return (0.0 if abs(fx) < 1e-9 * max(1.0, f) else fx, 0.0 if abs(fy) < 1e-9 * max(1.0, f) else fy)


@dataclass(frozen=True)
class Outcome:
    """What one walk.py run says about its push: ``result`` survived / fell / invalid, and for a
    standing trial whether it fell only in the walk after the standing window."""

    result: str
    fell_after_watch: bool = False


def classify(ok: bool, line: str, t_push: float | None, start_delay: float, exact: bool = True,
             watch_until: float | None = None) -> Outcome:
    """Classify one ``walk.py`` run from its exit status ``ok`` and its last line ``line``.

    'fell' if walk.py says ``fell at t = X s into the walk`` with sim time start_delay + X at or
    after ``t_push`` (walk.py notices a fall after it happens, so a time before the push means the
    robot fell before it: 'invalid'); 'survived' if ``ok``; otherwise 'invalid' (a node died, a
    timeout, a refused start) -- and 'invalid' whenever the run was not tick-exact (``exact``
    False: walk.py noted a late start or push).  ``t_push`` None: the unpushed run.
    ``watch_until`` [s sim time] (standing trials): a fall after it came in the walk after the
    standing window: 'survived' for the standing push, ``fell_after_watch`` True.
    """
    if not exact:
        return Outcome(INVALID)
    marker = "fell at t = "
    if marker in line:
        try:
            t_fall = start_delay + float(line.split(marker, 1)[1].split()[0])
        except ValueError:
            return Outcome(INVALID)
        if t_push is not None and t_fall < t_push - 1e-9:
            return Outcome(INVALID)
        if watch_until is not None and t_fall >= watch_until - 1e-9:
            return Outcome(SURVIVED, fell_after_watch=True)
        return Outcome(FELL)
    return Outcome(SURVIVED if ok else INVALID)


class Bisection:
    """Largest survived impulse to ``resolution`` (module docstring): ask :meth:`next` for the
    impulse to try, :meth:`record` its result, until :meth:`next` returns None."""

    def __init__(self, hi: float, resolution: float = RESOLUTION, lo: float = 0.0, cap: float | None = None,
                 guess: float | None = None):
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise PushMapError(f"resolution = {resolution} N s must be finite and > 0")
        if not (math.isfinite(lo) and lo >= 0.0):
            raise PushMapError(f"lo = {lo} N s must be finite and >= 0")
        if not (math.isfinite(hi) and hi > lo):
            raise PushMapError(f"bracket upper end hi = {hi} N s must be finite and > lo = {lo} N s")
        cap = CAP_FACTOR * hi if cap is None else cap
        if not (math.isfinite(cap) and cap >= hi):
            raise PushMapError(f"cap = {cap} N s must be finite and >= hi = {hi} N s")
        self.resolution = float(resolution)
        self.lo = float(lo)  # largest impulse survived (lo itself: given, e.g. the unpushed walk)
        self.hi = float(hi)  # bracket's upper end (untested unless == fell)
        self.cap = float(cap)
        self.fell: float | None = None  # smallest impulse that fell
        self.trials: list[tuple[float, bool]] = []
        self._pending: float | None = None
        self._guess: float | None = None
        if guess is not None:
            if not math.isfinite(guess):
                raise PushMapError(f"guess = {guess} N s must be finite")
            # on the resolution grid above lo, at most cap
            g = self.lo + self.resolution * max(1, round((guess - self.lo) / self.resolution))
            self._guess = min(g, self.cap)
        self._step = 1  # galloping step from the guess [resolutions], doubled after each gallop trial

    @property
    def top(self) -> float:
        """The bracket's upper end: the smallest fall, or ``hi`` while none is found."""
        return self.hi if self.fell is None else self.fell

    @property
    def done(self) -> bool:
        """True when the bracket is resolved (or lo reached cap): :meth:`next` returns None."""
        return self._pending is None and self._candidate() is None

    @property
    def unbounded(self) -> bool:
        """True when no fall was found up to ``cap`` (lo is then a lower bound only)."""
        return self.fell is None and self.lo >= self.cap - 1e-9

    def next(self) -> float | None:
        """The impulse [N s] to try next, or None when the bracket is resolved (or lo reached cap)."""
        if self._pending is None:
            self._pending = self._candidate()
        return self._pending

    def _candidate(self) -> float | None:
        eps = 1e-9
        if self._guess is not None:
            return self._candidate_from_guess()
        if self.fell is not None:
            if self.fell - self.lo <= self.resolution + eps:
                return None
            return 0.5 * (self.lo + self.fell)
        if self.lo >= self.cap - eps:
            return None
        if self.hi - self.lo <= self.resolution + eps:
            return self.hi  # resolved below hi without a fall: test hi itself
        return 0.5 * (self.lo + self.hi)

    def _candidate_from_guess(self) -> float | None:
        eps, res = 1e-9, self.resolution
        assert self._guess is not None
        if not self.trials:
            return self._guess
        if self.fell is None:  # every trial survived: gallop up
            if self.lo >= self.cap - eps:
                return None
            return min(self.lo + self._step * res, self.cap)
        if self.fell - self.lo <= res + eps:
            return None
        if not any(ok for _, ok in self.trials):  # every trial fell: gallop down towards lo
            j = self.fell - self._step * res
            if j > self.lo + eps:
                return j
        n = int(round((self.fell - self.lo) / res))  # bisect [lo, fell] on the grid
        return self.lo + res * max(1, n // 2)

    def record(self, impulse: float, survived: bool) -> None:
        """The result of trying ``impulse`` (must be the one :meth:`next` gave)."""
        if self._pending is None or abs(impulse - self._pending) > 1e-9:
            raise PushMapError(f"impulse = {impulse} N s is not the pending trial {self._pending}")
        self._pending = None
        galloping = self._guess is not None and bool(self.trials) and (
            (survived and self.fell is None) or (not survived and not any(ok for _, ok in self.trials)))
        self.trials.append((impulse, bool(survived)))
        if galloping:
            self._step *= 2
        if survived:
            self.lo = max(self.lo, impulse)
            if self.fell is None and impulse >= self.hi - 1e-9:  # survived the bracket's top: double it
                self.hi = min(2.0 * self.hi, self.cap)
        else:
            self.fell = impulse if self.fell is None else min(self.fell, impulse)


def config_prefix(config: str, primary: bool, quick: bool = False) -> str:
    """'push' (the run's first configuration), 'push.<config>' (the others); 'push.quick[...]' for --quick."""
    if not config or not all(ch.isalnum() or ch == "_" for ch in config):
        raise PushMapError(f"configuration name {config!r} must be a non-empty [A-Za-z0-9_] word")
    parts = ["push"] + (["quick"] if quick else []) + ([] if primary else [config])
    return ".".join(parts)


def cell_key(prefix: str, cell: Cell, unit: str = "Ns") -> str:
    """'push.walk.ss50.dir045_Ns' (unit 'Ns' or 'mps')."""
    if unit not in ("Ns", "mps"):
        raise PushMapError(f"unit = {unit!r} must be 'Ns' or 'mps'")
    return f"{prefix}.{cell.name}_{unit}"


def aggregate(prefix: str, survived_Ns: Mapping[Cell, float], total_mass_kg: float) -> dict[str, float]:
    """The keys of one configuration (module docstring) from its cells' survived impulses [N s].

    Per cell J and J / M; ``walk_min`` / ``walk_median`` over the walking cells and ``stand_min``
    over the standing ones (each only when such cells were measured), in N s and m/s.
    """
    if not (math.isfinite(total_mass_kg) and total_mass_kg > 0.0):
        raise PushMapError(f"total mass = {total_mass_kg} kg must be finite and > 0")
    out: dict[str, float] = {}
    for cell, j in survived_Ns.items():
        out[cell_key(prefix, cell, "Ns")] = round(float(j), 3)
        out[cell_key(prefix, cell, "mps")] = round(float(j) / total_mass_kg, 4)
    walk = [float(j) for c, j in survived_Ns.items() if c.mode == WALK]
    stand = [float(j) for c, j in survived_Ns.items() if c.mode == STAND]
    figs: dict[str, float] = {}
    if walk:
        figs["walk_min"] = min(walk)
        figs["walk_median"] = float(statistics.median(walk))
    if stand:
        figs["stand_min"] = min(stand)
    for name, j in figs.items():
        out[f"{prefix}.{name}_Ns"] = round(j, 3)
        out[f"{prefix}.{name}_mps"] = round(j / total_mass_kg, 4)
    return out


def table_markdown(results: Mapping[str, Mapping[Cell, float]], total_mass_kg: float,
                   unbounded: Mapping[str, Mapping[Cell, bool]] | None = None) -> str:
    """A markdown table per configuration: rows = gait instants (+ 'stand'), columns = directions,
    each entry 'J N s (v m/s)'; an entry with no fall found up to the cap is marked '>='."""
    lines: list[str] = []
    for config, res in results.items():
        dirs = sorted({c.direction_deg for c in res})
        rows: list[tuple[str, str | None, str]] = [(i, i, WALK) for i in INSTANTS if any(c.instant == i for c in res)]
        if any(c.mode == STAND for c in res):
            rows.append(("stand", None, STAND))
        lines.append(f"**{config}** (survived impulse, N s (m/s); 0° forward, 90° left)")
        lines.append("")
        lines.append("| instant | " + " | ".join(f"{d}°" for d in dirs) + " |")
        lines.append("|---|" + "---|" * len(dirs))
        for label, instant, mode in rows:
            entries = []
            for d in dirs:
                c = Cell(mode, d, instant)
                if c not in res:
                    entries.append("-")
                    continue
                j = res[c]
                unb = bool(unbounded and unbounded.get(config, {}).get(c, False))
                entries.append(f"{'>=' if unb else ''}{j:.2f} ({j / total_mass_kg:.2f})")
            lines.append(f"| {label} | " + " | ".join(entries) + " |")
        lines.append("")
    return "\n".join(lines)


def polar_series(res: Mapping[Cell, float], instants: Iterable[str | None]) -> dict[str, tuple[list[float], list[float]]]:
    """Per instant (None: standing) the closed polygon (angles [rad], impulses [N s]) of its cells,
    directions in increasing order, for a polar plot."""
    out: dict[str, tuple[list[float], list[float]]] = {}
    for instant in instants:
        mode = STAND if instant is None else WALK
        pts = sorted((c.direction_deg, j) for c, j in res.items() if c.mode == mode and c.instant == instant)
        if not pts:
            continue
        ang = [math.radians(d) for d, _ in pts]
        val = [float(j) for _, j in pts]
        out["stand" if instant is None else instant] = (ang + ang[:1], val + val[:1])
    return out

