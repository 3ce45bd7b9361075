"""Kernels that never read windowed rows compile none of their code.

Numba expands an ``inline="always"`` function wherever it is called, before it prunes any
branch, so the windowed observation (``observations.slots.window_is_truth``, inlined; the
sweeps it may call instead of the truth's slots are out of line) must not be reachable
through inlined calls from the copied-rows observation; the batch's and the training
runs' kernels reach it only through ``observe_windowed``, which their own bodies call
under ``windowed is None`` (pruned by type for the env, and for the batch and a run,
whose ``windowed`` numba types as a literal). Reachability is read from the functions'
code: the globals each names, followed through inlined ones.
"""

import re
import types

import numba
import pytest
from numba import njit
from numba.core.registry import CPUDispatcher

from marl_highway.batched import BatchedEnv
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


@pytest.mark.parametrize("kernel", [highway.observe, paper.observe_paper, paper.observe_truth_paper],
                         ids=lambda k: k.py_func.__name__)
def test_what_reads_copied_rows_expands_no_windowed_code(kernel):
    assert slots.window_is_truth not in _inlined_reach(kernel)


def test_the_windowed_observation_and_the_batchs_kernels_expand_it():
    # (the check above can fail: the same walk finds it where it is)
    for kernel in (highway.observe_windowed, batch.first_look, batch.step_batch, training._train):
        assert slots.window_is_truth in _inlined_reach(kernel)


@njit(inline="always")
def _copied_look(x):
    return x + 1.0


@njit(inline="always")
def _windowed_look(x, windowed):
    return x + 2.0 if windowed else x + 3.0


@njit
def _kernel(x, windowed):
    if windowed is None:  # (as the batch's kernels choose between observe and observe_windowed)
        return _copied_look(x)
    return _windowed_look(x, windowed)


def _expanded(dispatcher, windowed) -> set[str]:
    """Which of the two looks ``dispatcher`` compiled for ``windowed`` expands (an inlined
    function's variables are named after it)."""
    typed = dispatcher.overloads[(numba.types.float64, numba.typeof(windowed))].type_annotation.typemap
    return {name for name in ("_copied_look", "_windowed_look") if any(re.match(rf"{name}_v\d+_", v) for v in typed)}


def test_the_batchs_windowed_compiles_one_observation_as_none_does():
    """The batch hands its kernels a ``Windowed``, typed as a literal: so the branch of
    ``windowed is None`` is pruned before inlining, as it is for the env's None, and each
    kernel expands only the observation of its rows (a plain bool would expand both)."""
    assert isinstance(BatchedEnv("paper-n5", 1)._windowed, highway.Windowed)
    for windowed, expected, value in ((None, {"_copied_look"}, 2.0), (highway.Windowed(True), {"_windowed_look"}, 3.0),
                                      (highway.Windowed(False), {"_windowed_look"}, 4.0),
                                      (True, {"_copied_look", "_windowed_look"}, 3.0)):
        assert _kernel(1.0, windowed) == value
        assert _expanded(_kernel, windowed) == expected, windowed
