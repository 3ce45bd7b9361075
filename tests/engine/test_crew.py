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
    assert slices == slice_bounds(40, threads)[0].size - 1 == 6  # (regions of 20 as 10, 8, 2; of 13 as 8, 5)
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


def test_slices_cover_the_batch_in_one_region_a_thread_each_shrinking_to_the_least_size():
    for num_envs in (1, 7, 8, 40, 1024, 10**5):
        for threads in (t for t in (1, 2, 3, 8) if t <= num_envs):  # (a batch has no more threads than highways)
            bounds, first = slice_bounds(num_envs, threads)
            sizes = np.diff(bounds)
            assert bounds[0] == 0 and bounds[-1] == num_envs and (sizes > 0).all()
            assert first[0] == 0 and first[-1] == bounds.size - 1 and first.size == threads + 1
            shares = np.diff(bounds[first])  # (each region an equal share, within one highway)
            assert shares.max() - shares.min() <= 1 and shares.sum() == num_envs
            for r in range(threads):
                region = sizes[first[r]:first[r + 1]]
                assert (np.diff(region) <= 0).all()  # (never growing towards its back)
                assert (region[:-1] >= MIN_SLICE).all() and region[0] == min(shares[r], max(MIN_SLICE, shares[r] // 2))
    bounds, first = slice_bounds(1024, 2)
    assert first.tolist() == [0, 7, 14] and np.diff(bounds)[:7].tolist() == [256, 128, 64, 32, 16, 8, 8]


def test_each_thread_claims_its_own_region_from_the_front_then_the_others_from_the_back():
    """``claim`` on a job posted to a crew of three regions, called for one thread after
    another as if they kept pace, then for thread 0 alone: its own slices in order, then
    what is left of region 1's and region 2's, the least first; and nothing of an earlier job."""
    bounds, first = slice_bounds(96, 3)  # (regions of 32: slices 16, 8, 8)
    crew = Crew(2, bounds, first)
    number = 5
    crew_module.post(crew.words, crew.first, number, int(Job.STEP))
    claimed = [[crew_module.claim(crew.words, crew.first, me, number) for me in range(3)] for _ in range(2)]
    assert claimed == [[0, 3, 6], [1, 4, 7]]  # (each its own region's, from the front)
    rest = [crew_module.claim(crew.words, crew.first, 0, number) for _ in range(4)]
    assert rest == [2, 5, 8, -1]  # (its own last, then region 1's from the back, then region 2's)
    crew_module.post(crew.words, crew.first, number + 1, int(Job.STEP))
    assert crew_module.claim(crew.words, crew.first, 1, number) == -1  # (a thread late from job 5)
    assert crew_module.claim(crew.words, crew.first, 1, number + 1) == 3
    crew.close()


def test_a_thread_that_finished_its_region_takes_the_others_from_the_back():
    bounds, first = slice_bounds(64, 2)  # (regions of 32: slices 16, 8, 8 each)
    crew = Crew(1, bounds, first)
    crew_module.post(crew.words, crew.first, 1, int(Job.STEP))
    assert crew_module.claim(crew.words, crew.first, 1, 1) == 3  # (thread 1 starts on its 16)
    mine = [crew_module.claim(crew.words, crew.first, 0, 1) for _ in range(6)]
    assert mine == [0, 1, 2, 5, 4, -1]  # (the caller's three, then region 1's 8s from the back)
    assert crew_module.claim(crew.words, crew.first, 1, 1) == -1
    crew.close()


def test_a_crew_refuses_slices_it_cannot_number():
    with pytest.raises(ValueError, match="slices = 0"):
        Crew(1, np.array([0]), np.array([0, 0, 0]))
    with pytest.raises(ValueError, match="slices = 65536"):
        Crew(1, np.arange(65537), np.array([0, 1, 65536]))
    with pytest.raises(ValueError, match=r"first = \[0, 2\]: the first slice of each of the 2 threads' regions"):
        Crew(1, np.arange(3), np.array([0, 2]))
    with pytest.raises(ValueError, match=r"first = \[0, 0, 2\]"):
        Crew(1, np.arange(3), np.array([0, 0, 2]))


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
