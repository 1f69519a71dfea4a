"""/diagnostics, ROS-free: the keys of the values other programs read, and the one parser.

Each node publishes one ``DiagnosticStatus`` (name = the node's fully qualified name, e.g.
``/heeltoe_controller``) whose ``values`` are key/value strings.  The keys below are the ones
``walk.py``, the benches, the metrics and the tests read (a node may publish more: counters,
timings); they are the contract between the nodes and those readers, so both sides use these
names.  :func:`diag_values` reads a status out of a ``diagnostic_msgs/DiagnosticArray`` (duck
typed: anything with ``status[].name/.message/.level/.values[].key/.value``), adding the
status' ``message`` and ``level`` under :data:`MESSAGE` and :data:`LEVEL`.
"""

from __future__ import annotations

from typing import Any, Final

# ---- added by diag_values from the status itself -------------------------------------------
MESSAGE: Final = "message"  # the status' message (the controller's starts with its state)
LEVEL: Final = "level"  # the status' level as a decimal string (0 OK, 1 WARN, 2 ERROR)

# ---- controller (/heeltoe_controller) ------------------------------------------------------
STATE: Final = "state"  # IDLE | WALKING | DONE | FAULT | FALLEN (contract.CONTROLLER_STATES)
REASON: Final = "reason"  # why FAULT / FALLEN ("" otherwise)
PLAN_SAMPLES: Final = "plan_samples"  # samples of the plan the controller has taken (0: none)
PLAN_PENDING: Final = "plan_pending"  # "True": a received plan is not taken yet
TIME_RESETS: Final = "time_resets"  # times the sim clock went back (new episodes seen)

# ---- sim (/heeltoe_sim) ---------------------------------------------------------------------
CONTROLLER: Final = "controller"  # CONTROLLER_ABSENT | CONTROLLER_PRESENT | CONTROLLER_GONE
CONTROLLER_ABSENT: Final = "absent"  # no controller has answered yet
CONTROLLER_PRESENT: Final = "present"  # a controller answers (lockstep steps on its commands)
CONTROLLER_GONE: Final = "gone"  # the controller that answered has left
HOLDING: Final = "holding"  # "True": the sim steps on the held command (no controller answering)
TICKS: Final = "ticks"  # control ticks stepped
LOCKSTEP_TIMEOUTS: Final = "lockstep_timeouts"  # ticks stepped on the held command after lockstep_timeout
LATE_PUSHES: Final = "late_pushes"  # pushes applied after the tick they were scheduled for

# ---- planner (/heeltoe_planner) -------------------------------------------------------------
PLANNING: Final = "planning"  # "True" while a plan is being computed
GOAL: Final = "goal"  # "x, y, yaw" of the goal being walked to (absent: none)
GOALS_REFUSED: Final = "goals_refused"  # /goal_pose messages refused
LAST_GOAL_REFUSAL: Final = "last_goal_refusal"  # why the last one was (absent: none refused)
DURATION_S: Final = "duration_s"  # duration of the published plan [s]


def diag_values(msg: Any, node_name: str | None = None) -> dict[str, str] | None:
    """The values of the first status in ``msg`` whose name contains ``node_name`` (any status
    if None), with its message and level added; None if there is none."""
    for st in msg.status:
        if node_name is None or node_name in st.name:
            vals = {str(kv.key): str(kv.value) for kv in st.values}
            vals.setdefault(MESSAGE, str(st.message))
            level = st.level
            vals.setdefault(LEVEL, str(level[0] if isinstance(level, (bytes, bytearray)) else level))
            return vals
    return None


def state_of(vals: dict[str, str] | None) -> str:
    """The controller state in parsed values: :data:`STATE`, else the message's first word, else "?"."""
    if not vals:
        return "?"
    if STATE in vals:
        return vals[STATE]
    words = vals.get(MESSAGE, "").split()
    return words[0] if words else "?"
