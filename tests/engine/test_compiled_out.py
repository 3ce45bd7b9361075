"""Kernels that never read windowed rows compile none of their code.

Numba expands an ``inline="always"`` function wherever it is called, before it prunes any
branch, so the windowed observation (``observations.slots._window_slots``) must not be
reachable through inlined calls from the copied-rows observation, nor from the training
runs' kernel; the batch's kernels reach it only through ``observe_windowed``, which their
own bodies call under ``windowed is None`` (pruned by type for the env). Reachability is
read from the functions' code: the globals each names, followed through inlined ones.
"""

import types

import pytest
from numba.core.registry import CPUDispatcher

from marl_highway.engine import batch, highway, training
from marl_highway.observations import paper, slots


def _inlined_reach(dispatcher) -> set:
    """The inlined functions that compiling ``dispatcher`` expands, itself included."""
    seen, todo = set(), [dispatcher]
    while todo:
        d = todo.pop()
        if d in seen:
            continue
        seen.add(d)
        func = d.py_func
        codes = [func.__code__] + [c for c in func.__code__.co_consts if isinstance(c, types.CodeType)]
        for name in {n for code in codes for n in code.co_names}:
            callee = func.__globals__.get(name)
            if isinstance(callee, CPUDispatcher) and callee.targetoptions.get("inline") == "always":
                todo.append(callee)
    return seen


@pytest.mark.parametrize("kernel", [highway.observe, paper.observe_paper, paper.observe_truth_paper,
                                    training._train], ids=lambda k: k.py_func.__name__)
def test_what_reads_copied_rows_expands_no_windowed_code(kernel):
    assert slots._window_slots not in _inlined_reach(kernel)


def test_the_windowed_observation_and_the_batchs_kernels_expand_it():
    # (the check above can fail: the same walk finds it where it is)
    for kernel in (highway.observe_windowed, batch.first_look, batch.step_batch):
        assert slots._window_slots in _inlined_reach(kernel)
