"""The cores other processes keep busy: whether the machine has a second core free for threads.

Timing both modes (threads, one thread) tells which leads only by running the one behind,
and with another process on a core the threads' trials are the slow steps. The kernel's
count says it for nothing: the CPUs' busy time (``/proc/stat``, ticks of ``SC_CLK_TCK``)
less this process's own (``time.process_time``, all its threads) is what the others took.
Where there is no ``/proc/stat`` (not Linux), nothing is known and the timing decides alone.
"""

from __future__ import annotations

import os
import time

WINDOW_S = 0.1  # the shortest window measured: 10 ticks a CPU, so a busy core shows as 1.0 +- 0.1
IDLE, IOWAIT = 3, 4  # /proc/stat's columns after the CPU's name: user nice system idle iowait irq softirq steal


def _cpus() -> set[int]:
    try:
        return os.sched_getaffinity(0)
    except (AttributeError, OSError):
        return set(range(os.cpu_count() or 1))


class OtherLoad:
    """``free_cores(now)``: the CPUs this process may run on less the cores the other
    processes kept busy since the window before. ``known``: whether the kernel tells."""

    def __init__(self):
        self.cpus = _cpus()
        self._hz = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        self._start = self._sample()
        self.known = self._start is not None

    def _sample(self) -> tuple[float, float, int] | None:
        busy = 0
        try:
            fd = os.open("/proc/stat", os.O_RDONLY)
            try:  # (the CPUs' lines come first; the rest, the interrupts' counts, is long and not read)
                text = b""
                while b"intr" not in text and (chunk := os.read(fd, 4096)):
                    text += chunk
            finally:
                os.close(fd)
            for line in text.split(b"\n"):
                if not line.startswith(b"cpu"):
                    break
                name, *ticks = line.split()
                if name[3:].isdigit() and int(name[3:]) in self.cpus:
                    busy += sum(int(t) for t in ticks[:8]) - int(ticks[IDLE]) - int(ticks[IOWAIT])
        except (OSError, ValueError, IndexError):
            return None
        return time.perf_counter(), time.process_time(), busy

    def free_cores(self, now: float) -> float | None:
        """None while the window (to ``now``, a ``time.perf_counter()``) is shorter than
        ``WINDOW_S``, or where the kernel does not tell."""
        if self._start is None or now - self._start[0] < WINDOW_S:
            return None
        end = self._sample()
        if end is None:
            self.known, self._start = False, None
            return None
        (t0, own0, busy0), (t1, own1, busy1), self._start = self._start, end, end
        others = ((busy1 - busy0) / self._hz - (own1 - own0)) / (t1 - t0)
        return len(self.cpus) - max(0.0, others)
