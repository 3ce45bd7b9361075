"""The batch's crew of threads: every slice stepped once, whoever claims it; a thread that
does not come leaves its slices to the caller; threads end with the batch."""

import gc
import os
import time

import numpy as np
import pytest

import marl_highway.engine.crew as crew_module
from marl_highway.batched import MIN_SLICE, BatchedEnv, slice_bounds
from marl_highway.engine.crew import Crew, Job


def _twins(b, threads, **kw):
    """A batch on ``threads`` threads and one on this thread alone, reset alike."""
    many, one = (BatchedEnv("paper-n5", b, threads=t, **kw) for t in (threads, 1))
    many.reset(seed=4)
    one.reset(seed=4)
    return many, one


def _same_state(a, b):
    for k in a._state:
        np.testing.assert_array_equal(a._state[k], b._state[k], err_msg=k)


@pytest.mark.parametrize("threads", [2, 3])
def test_every_slice_of_every_job_is_stepped_once_whoever_claims_it(threads):
    many, one = _twins(40, threads, **{"episode.max_steps": 30})
    crew, slices = many._crew, many._crew.bounds.size - 1
    assert slices == slice_bounds(40, threads).size - 1 == 5  # (shrinking slices, the last of 8 or fewer)
    rng = np.random.default_rng(1)
    before = crew.claimed.sum()
    for _ in range(200):
        a = rng.integers(0, 6, (40, 11))
        many._act[:] = a
        assert (crew.run(Job.STEP) == -1).all()
        one.step(a)
    assert crew.claimed.sum() - before == 200 * slices
    _same_state(many, one)


def test_a_thread_that_does_not_come_leaves_its_slices_to_the_caller(monkeypatch):
    """The crew thread asleep and kept from waking (its condition's lock held): the caller
    claims and steps every slice, and the job ends."""
    monkeypatch.setattr(crew_module, "SPINS", 1)  # (a thread sleeps as soon as a job is done)
    many, one = _twins(40, 2)
    crew, slices = many._crew, many._crew.bounds.size - 1
    time.sleep(0.2)  # (past the thread's last spin: asleep, or on its way to the lock)
    with crew.wake:
        before = crew.claimed.copy()
        for _ in range(5):
            many._act[:] = 0
            assert (crew.run(Job.STEP) == -1).all()
            one.step(np.zeros((40, 11), int))
        assert crew.claimed[1] == before[1] and crew.claimed[0] == before[0] + 5 * slices
    _same_state(many, one)
    many.step(np.zeros((40, 11), int))  # (the thread, let go, serves again)
    one.step(np.zeros((40, 11), int))
    _same_state(many, one)


def test_a_thread_asleep_is_woken_by_the_next_job(monkeypatch):
    monkeypatch.setattr(crew_module, "SPINS", 1)
    many, one = _twins(64, 2, **{"episode.max_steps": 20})
    rng = np.random.default_rng(2)
    for _ in range(30):
        time.sleep(0.002)
        a = rng.integers(0, 6, (64, 11))
        many._act[:] = a
        assert (many._crew.run(Job.STEP) == -1).all()
        one.step(a)
    _same_state(many, one)


def test_the_threads_end_with_close_and_with_the_batch():
    batch = BatchedEnv("paper-n5", 4, threads=3)
    batch.reset(seed=0)
    threads = batch._crew._threads
    assert len(threads) == 2 and all(t.is_alive() for t in threads)
    batch.close()
    assert not any(t.is_alive() for t in threads)

    batch = BatchedEnv("paper-n5", 4, threads=2)
    batch.reset(seed=0)
    batch.step(np.zeros((4, 11), int))
    threads = batch._crew._threads
    del batch
    gc.collect()
    deadline = time.monotonic() + 10
    while any(t.is_alive() for t in threads) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not any(t.is_alive() for t in threads)


def test_slices_cover_the_batch_shrinking_to_the_least_size():
    for num_envs in (1, 7, 8, 40, 1024, 10**5):
        for threads in (2, 3, 8):
            bounds = slice_bounds(num_envs, threads)
            sizes = np.diff(bounds)
            assert bounds[0] == 0 and bounds[-1] == num_envs and (sizes > 0).all()
            assert (np.diff(sizes) <= 0).all()  # (never growing)
            assert (sizes[:-1] >= MIN_SLICE).all() and sizes[0] >= num_envs // (2 * threads)
    assert slice_bounds(1024, 2).size - 1 == 17  # (against 128 slices of the least size)


def test_a_crew_refuses_slices_it_cannot_number():
    with pytest.raises(ValueError, match="slices = 0"):
        Crew(1, np.array([0]))
    with pytest.raises(ValueError, match="slices = 65536"):
        Crew(1, np.arange(65537))


def _rollout(batch, seed):
    batch.reset(seed=seed)
    rng, seen = np.random.default_rng(seed), []
    for _ in range(30):
        seen.append(batch.step(rng.integers(0, 6, batch._act.shape))[0].sum())
    batch.reset(seed=seed)  # (a bind: the threads leave and come back)
    return seen


def _child(batch, out):
    out.send(_rollout(batch, 7))


@pytest.mark.skipif(not hasattr(os, "fork"), reason="a forked process: POSIX only")
def test_a_batch_forked_into_a_child_steps_there_on_threads_of_its_own():
    """The parent's crew threads are not in a forked child: it starts its own (it would
    wait for the parent's forever otherwise), and steps as the parent does."""
    import multiprocessing

    batch = BatchedEnv("paper-n5", 16, threads=2)
    _rollout(batch, 1)
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child, args=(batch, send))
    child.start()
    child.join(60)
    if child.exitcode is None:  # (stuck: not left behind)
        child.kill()
        child.join()
    assert child.exitcode == 0
    assert recv.recv() == _rollout(batch, 7)
