"""The control step and the plant step allocate nothing that grows (issue 7).

Method: run a warm-up (caches fill, lazily built objects appear), take a
``tracemalloc`` snapshot, run 2e4 more steps, take another, and compare. Memory that a
step allocates and frees again is no growth; only what stays is counted. The budget is
:data:`BUDGET_BYTES` (4 KiB) over 2e4 steps, i.e. 0.2 B per step, so the smallest leak
a Python step can make fails it many times over:

- one float object kept per step (say, appended to a log): 24 B + an 8 B list slot per
  step, 640 kB over 2e4 steps, 160x the budget;
- one cached (2,) numpy array per step (a dict keyed by time, a growing list of views):
  about 100 B a step, 2 MB;
- one 8 B pointer per step (a list of the same object): 160 kB, 40x.

``test_the_check_catches_a_leak`` runs the same check on a step that keeps one small
array per call and asserts that it fails, so the check itself can fail.

What tracemalloc cannot see: memory allocated inside Pinocchio's C++ (Eigen) code,
which never reaches Python's allocators; only Python objects and numpy buffers are
traced.

The 2e4 steps are a correctness check, not a timing; they run under tracemalloc, which
makes every allocation slower, so the test's wall time says nothing about speed.
"""

from __future__ import annotations

import tracemalloc
from collections.abc import Callable

import numpy as np

from sim.paper.section4 import get_scenario

STEPS = 20_000
WARMUP = 2_000
BUDGET_BYTES = 4 * 1024


def growth(step: Callable[[int], None], steps: int = STEPS, warmup: int = WARMUP):
    """(bytes kept over ``steps`` calls after ``warmup``, top growing source lines)."""
    for k in range(warmup):
        step(k)
    tracemalloc.start()
    try:
        for k in range(warmup):  # once more, traced: allocations made once are not growth
            step(k)
        before = tracemalloc.take_snapshot()
        for k in range(steps):
            step(k)
        after = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    ignore = [tracemalloc.Filter(False, tracemalloc.__file__)]  # the snapshots themselves
    before, after = before.filter_traces(ignore), after.filter_traces(ignore)
    diff = after.compare_to(before, "lineno")
    total = sum(d.size_diff for d in diff)
    top = [str(d) for d in diff if d.size_diff > 0][:5]
    return total, top


def _trajectory():
    """States, forces of a real closed-loop run (Fig. 5 case, 1 s), to feed the steps."""
    s = get_scenario("fig5/friction")
    from dataclasses import replace

    r = replace(s, duration=1.0).run("ipl")
    return s, r.q.copy(), r.dq.copy(), r.force_world.copy(), r.tau.copy()


def test_control_step_allocates_nothing_that_grows():
    s, q, dq, f, _ = _trajectory()
    ctrl, _plant = s.build("ipl")
    ctrl.reset(q[0])
    n = len(q)

    def step(k: int) -> None:
        i = k % n
        ctrl.step(q[i], dq[i], f[i])

    total, top = growth(step)
    assert total < BUDGET_BYTES, (
        f"the control step kept {total} B over {STEPS} steps "
        f"({total / STEPS:.2f} B/step); growing lines: {top}"
    )


def test_plant_step_allocates_nothing_that_grows():
    s, q, dq, f, tau = _trajectory()
    _ctrl, plant = s.build("ipl")
    plant.reset(q[0])
    n = len(q)
    f3 = np.zeros((n, 3))
    f3[:, :2] = f

    def step(k: int) -> None:
        i = k % n
        if i == 0:
            plant.reset(q[0])
        plant.step(tau[i], f3[i], s.dt)

    total, top = growth(step)
    assert total < BUDGET_BYTES, (
        f"the plant step kept {total} B over {STEPS} steps "
        f"({total / STEPS:.2f} B/step); growing lines: {top}"
    )


def test_the_check_catches_a_leak():
    """A step that keeps one (2,) array per call: the check must report it."""
    kept = []

    def leaky(k: int) -> None:
        kept.append(np.zeros(2) + k)

    steps = 10_000
    total, top = growth(leaky, steps=steps, warmup=100)
    assert total > 50 * steps  # at least 50 B per kept array (8 B slot + array object)
    assert total > BUDGET_BYTES
    assert "test_no_growth.py" in top[0]  # and it names the line that leaks
