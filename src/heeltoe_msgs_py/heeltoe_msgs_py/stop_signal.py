"""How a node process is told to stop: SIGINT / SIGTERM set a flag that the main thread reads.

rclpy's own handlers (``SignalHandlerOptions.ALL``) shut the context down from rclpy's signal
thread while the main thread may be inside a callback.  That race showed up as "publisher's
context is invalid" raised inside a callback, as "Unable to convert call argument '0' to Python
object" from the events executor, and (CI, stop 23) as a planner that answered neither SIGINT nor
SIGTERM for 10 s after a complete walk and was SIGKILLed.  Here the signal only *requests* the
stop; the main thread ends its spin loop between two ``spin_once`` slices and tears the node down
itself, so nothing is shut down under a running callback.

* While the node is still being built (``building`` True), the handler raises
  ``KeyboardInterrupt`` in the main thread, so that a stop during a long construction (loading
  the sim, computing gains) is not delayed by it.
* A second signal is only counted: it never turns into an exit with -2 / -15.
* ``on_first_signal`` runs on a watcher thread woken through ``signal.set_wakeup_fd`` (the C
  handler writes the signal number to a pipe): the shutdown watchdog is armed from there, so
  it also covers a main thread that is blocked and never returns to the spin loop.

ROS-free; tested in process (``test/heeltoe_msgs_py/test_stop_signal.py``).
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """Install with :meth:`install` in the main thread; read :attr:`requested` in the spin loop."""

    def __init__(self, on_first_signal: Callable[[int], None] | None = None) -> None:
        self.signum: int | None = None  # the first stop signal received
        self.count = 0  # stop signals received
        self.building = True  # the node is being built: a stop signal raises KeyboardInterrupt
        self._on_first_signal = on_first_signal
        self._previous: dict[int, object] = {}
        self._pipe: tuple[int, int] | None = None
        self._previous_wakeup_fd = -1
        self._watcher: threading.Thread | None = None
        self._first = threading.Lock()  # taken once, never released: the first signal's mark

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def install(self) -> StopRequest:
        for sig in STOP_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handle)
        if self._on_first_signal is not None:
            r, w = os.pipe()
            os.set_blocking(w, False)
            self._pipe = (r, w)
            self._previous_wakeup_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
            self._watcher = threading.Thread(target=self._watch, name="heeltoe-stop-watcher", daemon=True)
            self._watcher.start()
        return self

    def uninstall(self) -> None:
        """Restore the handlers and the wakeup fd that were there before (tests)."""
        for sig, old in self._previous.items():
            signal.signal(sig, old)  # type: ignore[arg-type]
        self._previous.clear()
        if self._pipe is not None:
            signal.set_wakeup_fd(self._previous_wakeup_fd)
            r, w = self._pipe
            self._pipe = None
            os.close(w)  # the watcher's read returns b"" and it ends
            if self._watcher is not None:
                self._watcher.join(timeout=1.0)
            os.close(r)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.count += 1
        if self.signum is None:
            self.signum = signum
            self._fire(signum)  # also here: a wakeup byte can be lost if the pipe was full
        if self.building:
            raise KeyboardInterrupt

    def _fire(self, signum: int) -> None:
        # non-blocking: the handler may run nested in a thread that is inside this very call
        if self._on_first_signal is not None and self._first.acquire(blocking=False):
            self._on_first_signal(signum)

    def _watch(self) -> None:
        assert self._pipe is not None
        r = self._pipe[0]
        while True:
            try:
                data = os.read(r, 64)
            except OSError:
                return
            if not data:
                return
            for b in data:
                if b in STOP_SIGNALS:
                    self._fire(int(b))
                    return
