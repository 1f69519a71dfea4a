"""Real-time scheduling of the lockstep threads (heeltoe_msgs_py.realtime): SCHED_FIFO for the
calling thread only, back to the normal scheduler with 0, a refusal said instead of raised, bad
priorities named with their limit."""

from __future__ import annotations

import threading

import pytest

from heeltoe_msgs_py.realtime import check_priority, set_thread_priority, thread_policy


def _in_thread(fn):  # type: ignore[no-untyped-def]
    out: list[object] = []
    t = threading.Thread(target=lambda: out.append(fn()))
    t.start()
    t.join(timeout=10)
    return out[0]


def test_fifo_applies_to_the_calling_thread_only_and_zero_restores_the_normal_scheduler() -> None:
    def run() -> tuple[str | None, str, str, str | None, str]:
        why = set_thread_priority(10)
        during = thread_policy()
        other = _in_thread(thread_policy)  # a thread started meanwhile: its own (inherited) policy
        back = set_thread_priority(0)
        return why, during, other, back, thread_policy()

    why, during, other, back, after = _in_thread(run)
    main = thread_policy()
    assert main == "normal"  # the test's thread never changed
    if why is None:  # permitted (root / CAP_SYS_NICE)
        assert during == "fifo 10" and back is None and after == "normal"
        assert other in ("fifo 10", "normal")  # Linux threads inherit their creator's policy
    else:  # refused: said, nothing changed
        assert "not permitted" in why and during == "normal" and after == "normal"


@pytest.mark.parametrize("bad", [-1, 100, 2.5, True, "20", None])
def test_a_bad_priority_is_named_with_its_limit(bad: object) -> None:
    why = check_priority(bad)
    assert why is not None and "[0, 99]" in why and repr(bad) in why
    with pytest.raises(ValueError, match=r"\[0, 99\]"):
        set_thread_priority(bad)  # type: ignore[arg-type]
    assert check_priority(0) is None and check_priority(99) is None
