"""The walk's progress line: a one-line bar on a TTY, sparse lines otherwise (CI logs)."""

from __future__ import annotations

import math
import sys
import time


class Progress:
    """One-line progress bar on a TTY; sparse lines otherwise (CI logs)."""

    def __init__(self, label: str, total_s: float, n_steps: int, start_time: float, step_time: float, quiet: bool):
        self.label, self.total_s, self.n_steps = label, total_s, n_steps
        self.start_time, self.step_time, self.quiet = start_time, step_time, quiet
        self.tty = sys.stdout.isatty()
        self._last_print = 0.0

    def step_of(self, t: float) -> int:
        if t < self.start_time:
            return 0
        return int(min(self.n_steps, math.floor((t - self.start_time) / self.step_time) + 1))

    def update(self, t: float, rtf: float, zmp_err_mm: float | None, state: str, final: bool = False) -> None:
        if self.quiet:
            return
        frac = max(0.0, min(1.0, t / self.total_s)) if self.total_s > 0 else 0.0
        width = 28
        bar = "#" * int(frac * width) + "." * (width - int(frac * width))
        err = f"{zmp_err_mm:5.1f} mm" if zmp_err_mm is not None else "   -   "
        line = (f"[{self.label}] [{bar}] step {self.step_of(t):2d}/{self.n_steps}  t={t:6.2f}/{self.total_s:.2f} s"
                f"  RTF {rtf:4.2f}x  ZMP err {err}  {state:<8}")
        now = time.monotonic()
        if self.tty:
            sys.stdout.write("\r" + line + ("\n" if final else ""))
            sys.stdout.flush()
        elif final or now - self._last_print > 5.0:
            print(line, flush=True)
            self._last_print = now

