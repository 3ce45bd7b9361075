"""The load of the other processes, as the kernel counts it: a process that spins takes a
core; this process's own work is not counted."""

import subprocess
import sys
import time

import pytest

from marl_highway.engine.load import WINDOW_S, OtherLoad


def _window(load, seconds=0.4, work=False):
    """The free cores over a window of ``seconds``, this process asleep or (``work``) spinning."""
    load.free_cores(time.perf_counter())  # (the window starts here)
    end = time.perf_counter() + seconds
    while (now := time.perf_counter()) < end:
        if not work:
            time.sleep(end - now)
    return load.free_cores(time.perf_counter())


@pytest.mark.skipif(sys.platform != "linux", reason="the busy time is read from Linux's /proc/stat")
def test_a_spinning_process_takes_a_core_and_this_processs_own_work_is_not_counted():
    load = OtherLoad()
    assert load.free_cores(time.perf_counter()) is None  # (a window shorter than WINDOW_S)
    idle = _window(load)
    ours = _window(load, work=True)
    spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)  # (the spinner under way)
        busy = _window(load)
    finally:
        spinner.kill()
        spinner.wait()
    assert load.known and idle <= len(load.cpus) + 0.05 and WINDOW_S < 0.4
    assert abs(ours - idle) < 0.3  # this process's own core is not a load
    assert 0.7 < idle - busy < 1.3  # the spinner's is
