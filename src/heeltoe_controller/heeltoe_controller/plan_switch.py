"""Which plan and config the controller node brings its controller to, ROS-free: the plan it
wants (a new target plan is refused while WALKING, FAULT or FALLEN: the old plan stays) and the
one preparation job at a time that computes gains and grids off the tick (on the node's worker)."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future
from typing import Any


def wanted_reference(ctrl: Any, target: Any) -> tuple[Any, str | None]:
    """(the reference the controller should run, why ``target`` is refused or None): the target
    unless the controller refuses a new plan now (:meth:`PreviewController.reference_refusal`)."""
    if target is None or target is ctrl.reference:
        return ctrl.reference, None
    why = ctrl.reference_refusal()  # WALKING, FAULT, FALLEN: deferred, the old plan stays
    return (ctrl.reference, why) if why is not None else (target, None)


class Preparation:
    """One preparation job at a time for a key (config, reference): :meth:`poll` submits it, and
    answers the finished job of that key once (the reference compared by identity)."""

    def __init__(self, submit: Callable[..., Future[Any]]) -> None:
        self._submit = submit
        self.job: Future[Any] | None = None
        self.key: tuple[Any, Any] | None = None

    def poll(self, key: tuple[Any, Any], prepare: Callable[[Any, Any], Any]) -> Future[Any] | None:
        """The finished job of ``key`` (taken), else None: submitted now, still running, or another
        key's job is running (the next poll submits for the newest key)."""
        job = self.job
        if job is not None and self.key is not None and self.key[0] == key[0] and self.key[1] is key[1]:
            if not job.done():
                return None
            self.job = None
            return job
        if job is not None and not job.done():
            return None
        self.key = key
        self.job = self._submit(prepare, key[0], key[1])
        return None
