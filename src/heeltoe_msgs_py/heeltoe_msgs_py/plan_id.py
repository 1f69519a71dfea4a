"""Plan identity on the wire (issue #14): the joint trajectory's ``header.frame_id`` grammar.

The planner's ``/heeltoe_planner/joint_trajectory`` carries no frame (its joints have none), so
its ``header.frame_id`` names the plan -- common_interfaces only, no custom message::

    frame_id := MODEL [ ";seq=" SEQ ] [ ";splice=" T ]
    MODEL    := "whole_body" | "three_mass" | ""        the trunk model that planned it
    SEQ      := decimal integer >= 0                    the planner's sequence number
    T        := decimal seconds >= 0, finite            plan time of the splice

* ``whole_body`` (no fields): a plan from rest, sequence unknown (what heeltoe published before
  issue #14, and what other tools may publish);
* ``whole_body;seq=7``: plan 7, a walk from rest (taken like any new plan: when idle);
* ``whole_body;seq=8;splice=2.600``: plan 8, an *update* that continues the running plan at
  plan time 2.6 s (its samples before that are the running plan's,
  :mod:`heeltoe_planner.continuation`); the controller splices it in while walking
  (:mod:`heeltoe_controller.splice`) and says in ``/diagnostics`` which sequence number it runs.

The model stays the first field, so ``frame_id.split(";")[0]`` is the model name as before.
The header stamp stays the planner's wall time when it planned (it ties the three plan topics
of one plan together).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from heeltoe_msgs_py.types import MessageError

PLAN_MODELS = ("whole_body", "three_mass", "")
MAX_SEQ = 2**53  # beyond this a float-parsed sequence number would not be exact


@dataclass(frozen=True)
class PlanId:
    """A plan's identity: trunk model, sequence number (None: not said), splice time [s] (None:
    a plan from rest)."""

    model: str = ""
    seq: int | None = None
    splice_time: float | None = None

    @property
    def is_update(self) -> bool:
        return self.splice_time is not None


def format_plan_id(model: str, seq: int | None = None, splice_time: float | None = None) -> str:
    """The frame_id of a plan (module docstring); raises MessageError for values outside it."""
    if model not in PLAN_MODELS:
        raise MessageError(f"plan model {model!r} must be one of {PLAN_MODELS}")
    out = model
    if seq is not None:
        if isinstance(seq, bool) or not isinstance(seq, int) or not 0 <= seq <= MAX_SEQ:
            raise MessageError(f"plan seq = {seq!r} must be an integer in [0, {MAX_SEQ}]")
        out += f";seq={seq}"
    if splice_time is not None:
        if not (isinstance(splice_time, (int, float)) and math.isfinite(splice_time) and splice_time >= 0.0):
            raise MessageError(f"plan splice time = {splice_time!r} s must be a finite number >= 0")
        out += f";splice={splice_time:.6f}"
    return out


def parse_plan_id(frame_id: str) -> PlanId:
    """The :class:`PlanId` of a joint trajectory's frame_id, or MessageError naming what is wrong
    (an unknown model or field, a malformed or repeated value)."""
    if not isinstance(frame_id, str):
        raise MessageError(f"plan frame_id {frame_id!r} must be a string")
    parts = frame_id.split(";")
    model = parts[0]
    if model not in PLAN_MODELS:
        raise MessageError(f"plan frame_id {frame_id!r}: model {model!r} must be one of {PLAN_MODELS}")
    seq: int | None = None
    splice: float | None = None
    seen: set[str] = set()
    for part in parts[1:]:
        key, eq, value = part.partition("=")
        if not eq or key in seen:
            raise MessageError(f"plan frame_id {frame_id!r}: field {part!r} must be a new key=value")
        seen.add(key)
        if key == "seq":
            if not value.isdigit() or int(value) > MAX_SEQ:
                raise MessageError(f"plan frame_id {frame_id!r}: seq {value!r} must be an integer in [0, {MAX_SEQ}]")
            seq = int(value)
        elif key == "splice":
            try:
                splice = float(value)
            except ValueError:
                splice = math.nan
            if not (math.isfinite(splice) and splice >= 0.0):
                raise MessageError(f"plan frame_id {frame_id!r}: splice {value!r} must be a finite time >= 0 s")
        else:
            raise MessageError(f"plan frame_id {frame_id!r}: unknown field {key!r} (seq, splice)")
    return PlanId(model, seq, splice)


__all__ = ["PLAN_MODELS", "PlanId", "format_plan_id", "parse_plan_id"]
