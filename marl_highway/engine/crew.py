"""Threads that share a batch step's slices within microseconds, and wait only for slices under way.

Waking a sleeping thread (a pool's future, a lock, the GIL) costs an operating-system
wake-up, tens of microseconds: a quarter of a thread's share of a step of 1,024 highways
with comms off (measured: 60-80 us against 280). So each crew thread waits for the next job spinning in
compiled code, for a bounded while (``SPINS``), and only then sleeps on a condition. A job
is the batch's K slices, in one region a thread (``claim``): every thread, the caller's too,
claims the next unclaimed slice of its own region from the front (one compare-and-swap)
and steps it without the GIL, then those left in the others' from the back, until none is
left. So each thread steps the same highways step after step, and their memory stays in
its core's caches: with slices shared out to whichever thread was free, much of it came
from the other core's each step, and a highway took 13 % longer on a crew thread than on
one alone (paper-n5, B = 1,024, comms off; in regions as long, and the crew's steps 1.10-1.13x
as fast in 11 of 14 runs of both side by side, 0.98-1.03x in the other 3). A thread that is slow to come, asleep
or on a core another process holds, only leaves its slices to the others: a step never
waits for a thread that has not started, only for slices under way.

Words are int64 and packed so that one atomic load says everything: the job posted is
``number << 2 | job``, a region's ``tag << 32 | front << 16 | back`` (its slices not
claimed yet, of the job whose number is the tag); a thread that still holds an earlier
number claims nothing of a later job.
"""

from __future__ import annotations

import os
import platform
import threading
import weakref
from enum import IntEnum

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .batch import compiled_for, reset_batch, step_batch


class Word(IntEnum):
    """The crew's signal words (int64)."""

    POSTED = 0  # number << 2 | Job of the last job posted
    FINISHED = 1  # slices of the current job finished
    LEFT = 2  # then one word a crew thread: the number of the last LEAVE it took; then one a region (``claim``)


class Job(IntEnum):
    RESET = 0
    STEP = 1
    LEAVE = 2  # back to Python: to take new arguments (the tables grew), or to end


SLICE_BITS = 16
MAX_SLICES = 1 << SLICE_BITS
TAG_MASK = (1 << 31) - 1  # a region word's tag: the job's number, wrapped (the word stays >= 0)
SPINS = 1 << 15  # waits of a few dozen nanoseconds each (``_relax``): about a millisecond idle, then asleep
# ``pause`` tells an x86 core that the loop spins (it frees the core's shared resources); elsewhere a plain loop.
_PAUSE = "llvm.x86.sse2.pause" if platform.machine().lower() in ("x86_64", "amd64", "i686", "x86") else ""


def _pointer(context, builder, sig, args):
    ary = context.make_array(sig.args[0])(context, builder, args[0])
    return cgutils.get_item_pointer(context, builder, sig.args[0], ary, [args[1]])


@intrinsic
def _load(typingctx, words, k):
    """words[k], read from memory each time (an atomic acquire load: no loop keeps it in a register)."""
    def codegen(context, builder, sig, args):
        return builder.load_atomic(_pointer(context, builder, sig, args), "acquire", 8)
    return types.int64(words, k), codegen


@intrinsic
def _store(typingctx, words, k, value):
    """words[k] = value, after every store before it (an atomic release store)."""
    def codegen(context, builder, sig, args):
        builder.store_atomic(args[2], _pointer(context, builder, sig, args), "release", 8)
        return context.get_dummy_value()
    return types.void(words, k, value), codegen


@intrinsic
def _add(typingctx, words, k, value):
    """words[k] += value, atomically."""
    def codegen(context, builder, sig, args):
        builder.atomic_rmw("add", _pointer(context, builder, sig, args), args[2], "acq_rel")
        return context.get_dummy_value()
    return types.void(words, k, value), codegen


@intrinsic
def _swap(typingctx, words, k, expected, value):
    """words[k] = value if it holds ``expected``, atomically; whether it did."""
    def codegen(context, builder, sig, args):
        pair = builder.cmpxchg(_pointer(context, builder, sig, args), args[2], args[3], "acq_rel", "acquire")
        return builder.extract_value(pair, 1)
    return types.boolean(words, k, expected, value), codegen


@intrinsic
def _relax(typingctx):
    def codegen(context, builder, sig, args):
        if _PAUSE:
            builder.call(cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), []), _PAUSE),
                         [])
        return context.get_dummy_value()
    return types.void(), codegen


@njit(cache=True, nogil=True)
def post(words, first, number, job):
    """Post job ``number``: its regions' words first (every slice unclaimed), then the job,
    which the threads wait on."""
    words[Word.FINISHED] = 0
    regions = first.size - 1
    base = words.size - regions
    for r in range(regions):
        _store(words, base + r, (number & TAG_MASK) << 32 | first[r + 1] - first[r])
    _store(words, Word.POSTED, number << 2 | job)


@njit(cache=True, nogil=True, inline="always")
def claim(words, first, me, number):
    """The slice of job ``number`` that thread ``me`` steps next, claimed; -1 when none is
    left. Region r is slices first[r] .. first[r + 1] - 1 (``batched.slice_bounds``: they
    shrink towards its back), thread r's own: it claims them from the front, then, once
    none is left there, those of the next regions from the back, the least first."""
    regions = first.size - 1
    base, tag = words.size - regions, number & TAG_MASK
    i = 0
    while i < regions:
        r = (me + i) % regions
        seen = _load(words, base + r)
        if seen >> 32 != tag:  # (a later job: nothing of this one is left)
            return -1
        front, back = (seen >> SLICE_BITS) & (MAX_SLICES - 1), seen & (MAX_SLICES - 1)
        if front >= back:
            i += 1
            continue
        own = i == 0
        if _swap(words, base + r, seen, seen + (1 << SLICE_BITS) if own else seen - 1):
            return first[r] + (front if own else back - 1)
    return -1


@njit(cache=True, nogil=True)
def reached(words, k, target, spins):
    """Whether words[k] reached ``target``, waiting for it at most ``spins`` times."""
    for _ in range(spins):
        if _load(words, k) >= target:
            return True
        _relax()
    return _load(words, k) >= target


# The kernels run without numba's reference counting (as ``engine.batch``'s), so passing
# their many arrays along costs no atomic counts.
@njit(cache=True, nogil=True, _nrt=False)
def drain(words, results, bounds, first, claimed, me, number, job, resets, steps):
    """Claim slices of job ``number`` and step them (``claim``), their codes into
    ``results``, until none is left: slice c is highways bounds[c] .. bounds[c + 1] - 1,
    stepped by ``reset_batch`` or ``step_batch`` on this thread's arguments ``resets``,
    ``steps`` (the whole batch's arrays, and a workspace of its own). Counts them in
    claimed[me]."""
    while True:
        c = claim(words, first, me, number)
        if c < 0:
            return
        if job == Job.STEP:
            results[c] = step_batch(*steps, bounds[c], bounds[c + 1])
        else:
            results[c] = reset_batch(*resets, bounds[c], bounds[c + 1])
        claimed[me] += 1
        _add(words, Word.FINISHED, 1)


@njit(cache=True, nogil=True, _nrt=False)
def serve(words, results, bounds, first, claimed, me, number, spins, resets, steps):
    """Crew thread ``me``'s loop: every job posted after ``number`` drained, until none comes
    for ``spins`` waits or a LEAVE (its number stored in the thread's LEFT word). Returns the
    last job's number."""
    while True:
        waited = 0
        while _load(words, Word.POSTED) >> 2 == number:
            waited += 1
            if waited > spins:
                return number
            _relax()
        posted = _load(words, Word.POSTED)
        number, job = posted >> 2, posted & 3
        if job == Job.LEAVE:
            _store(words, Word.LEFT + me - 1, number)
            return number
        drain(words, results, bounds, first, claimed, me, number, job, resets, steps)


class Crew:
    """``size`` threads that, with the caller, share the slices of each job: ``run(job)``
    returns each slice's code. ``bounds``, ``first``: the slices, and the first of each
    thread's region, then their number (``batched.slice_bounds``). ``claimed``: the slices
    each has stepped, the caller's first."""

    def __init__(self, size: int, bounds: np.ndarray, first: np.ndarray):
        self.closing, self._threads = False, []  # (first: ``__del__`` runs even if this refuses)
        if not 1 <= bounds.size - 1 < MAX_SLICES:
            raise ValueError(f"slices = {bounds.size - 1}: 1 .. {MAX_SLICES - 1} allowed")
        first = np.asarray(first, np.int64)
        if first.size != size + 2 or first[0] != 0 or first[-1] != bounds.size - 1 or (np.diff(first) < 1).any():
            raise ValueError(f"first = {first.tolist()}: the first slice of each of the {size + 1} threads' regions, "
                             f"rising, from 0, then the slices' number, {bounds.size - 1}")
        self.size, self.bounds, self.first = size, np.ascontiguousarray(bounds, np.int64), first
        self.words = np.zeros(Word.LEFT + size + first.size - 1, np.int64)
        self.results = np.zeros(bounds.size - 1, np.int64)
        self.claimed = np.zeros(size + 1, np.int64)
        self.args: list[tuple[tuple, tuple]] = []
        self.wake = threading.Condition()
        self._number = 0
        _CREWS.add(self)

    def bind(self, args: list[tuple[tuple, tuple]]) -> None:
        """Each thread's arguments of ``reset_batch`` and ``step_batch`` but the bounds, from
        the next job on: this thread's first, then one per crew thread."""
        if len(args) != self.size + 1:
            raise ValueError(f"args: {len(args)} pairs; this crew takes {self.size + 1}")
        self.args = list(args)
        # Called from Python as compiled for these types: the dispatcher would type the two
        # tuples' every member in Python on each call (an ``engine.highway.Windowed`` takes
        # them off its fast path), which cost the calling thread most of its slices.
        resets, steps = args[0]
        self._drain = compiled_for(drain, (*self._shared(), 0, 0, 0, resets, steps))
        self._serve = compiled_for(serve, (*self._shared(), 0, 0, SPINS, resets, steps))
        if not self._threads:
            self._start()
            return
        self._post(Job.LEAVE)  # (the threads leave what they hold, and take these on their way back)
        for i in range(self.size):  # (each its own word: a LEAVE taken late, of rest(), counts for nothing)
            self._until(Word.LEFT + i, self._number)

    def _shared(self) -> tuple:
        """The arrays ``drain`` and ``serve`` take first: words, results, slices, regions, claimed."""
        return self.words, self.results, self.bounds, self.first, self.claimed

    def rest(self) -> None:
        """Send the threads to sleep now, rather than after their spin (the caller steps
        alone for a while: their spinning would only take a core from someone)."""
        self._post(Job.LEAVE)

    def run(self, job: Job) -> np.ndarray:
        if not self._threads:  # (a process forked from the one that started them)
            self._start()
        resets, steps = self.args[0]
        self._post(job)
        self._drain(*self._shared(), 0, self._number, int(job), resets, steps)
        self._until(Word.FINISHED, self.results.size)
        return self.results

    def _start(self) -> None:
        """The threads, waiting for the job after the last posted."""
        me = weakref.proxy(self)
        self._threads = [threading.Thread(target=_work, args=(me, self.words, i + 1, self._number), daemon=True,
                                          name=f"marl_highway-crew-{i}") for i in range(self.size)]
        for t in self._threads:
            t.start()

    def _post(self, job: Job) -> None:
        self._number += 1
        post(self.words, self.first, self._number, int(job))
        with self.wake:  # (a thread may be asleep: the lock orders its look at POSTED and this post)
            self.wake.notify_all()

    def _until(self, word: int, target: int) -> None:
        while not reached(self.words, int(word), target, SPINS):  # (a slice under way on a busy core)
            os.sched_yield()

    def close(self) -> None:
        if self.closing:
            return
        self.closing = True
        if self._threads:
            self._post(Job.LEAVE)
            for t in self._threads:
                t.join(timeout=5.0)

    def __del__(self) -> None:
        self.close()


def _work(crew: Crew, words: np.ndarray, i: int, number: int) -> None:
    """Crew thread i: serves the jobs posted after ``number``, spinning, and sleeps once none
    has come for a while."""
    try:
        while not crew.closing:
            resets, steps = crew.args[i]
            number = crew._serve(*crew._shared(), i, number, SPINS, resets, steps)
            with crew.wake:
                while words[Word.POSTED] >> 2 == number and not crew.closing:
                    crew.wake.wait()
    except ReferenceError:  # the crew was collected: nobody posts again
        return


_CREWS: weakref.WeakSet[Crew] = weakref.WeakSet()


def _forked() -> None:
    """In a forked child the parent's threads are gone: each crew starts threads of its own
    with its next job, and a new condition (the old one's lock may have been held)."""
    for crew in list(_CREWS):
        crew._threads, crew.wake = [], threading.Condition()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forked)
