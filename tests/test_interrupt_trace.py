"""An interrupt stops a long trace at its next tile, not at the end of the band (issue 11,
point 13): the tracing kernel runs without the GIL in a worker thread while the main thread
keeps taking signals (:func:`core.intersect._interruptible`)."""

import os
import signal
import threading
import time

import numba
import numpy as np
import pytest
from paratrace.core.camera import primary_rays
from paratrace.core.intersect import INTERRUPTIBLE_RAYS, _interruptible, trace
from paratrace.core.render import prepare
from paratrace.core.scene import load_scene

#: Iterations of the spinning kernel if nothing stops it (tens of seconds).
SPIN = 2**36


@numba.njit(nogil=True)
def _spin(done, abort):
    """Count up to SPIN, looking at the abort flag every 2**20 steps (a tile's worth)."""
    x = 0.0
    for i in range(SPIN >> 20):
        if abort[0] != 0:
            break
        for _ in range(1 << 20):
            x = x * 0.5 + 1.0
        done[0] = i + 1
    done[1] = x


@pytest.fixture(autouse=True)
def _sigint_raises():
    """SIGINT raises KeyboardInterrupt here even where the test run was started with SIGINT
    ignored (a background job of a shell without job control)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def _interrupt_after(seconds):
    """SIGINT to this process (Python raises KeyboardInterrupt in the main thread)."""
    timer = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    return timer


def test_ctrl_c_stops_a_nogil_kernel_at_its_next_check():
    done = np.zeros(2)
    _spin(done, np.ones(1, np.uint8))                   # compiled (and stopped at once)
    assert done[0] == 0
    timer = _interrupt_after(0.5)
    try:
        with pytest.raises(KeyboardInterrupt):
            _interruptible(_spin, INTERRUPTIBLE_RAYS, done)
    finally:
        timer.cancel()
    # the kernel saw the flag and stopped long before its end
    assert 0 < done[0] < (SPIN >> 20) // 4, done


def test_ctrl_c_during_a_trace_raises_within_a_fraction_of_the_trace():
    """Latency from the signal to the exception, against the time the same trace takes
    uninterrupted, in one run (no wall-clock threshold)."""
    prep = prepare(load_scene("torus"))
    tree, kernels = prep.trees[0], prep.kernels[0]
    o, d = primary_rays(prep.camera, 1000, 750)
    d = np.ascontiguousarray(np.tile(d.reshape(-1, 3), (2, 1)))     # 1.5 M rays
    trace(tree, kernels, o, d[:INTERRUPTIBLE_RAYS])                 # compiled, warm
    start = time.perf_counter()
    hits, _ = trace(tree, kernels, o, d)
    full = time.perf_counter() - start
    assert np.isfinite(hits[:, 0]).any()
    timer = _interrupt_after(0.1 * full)
    start = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            trace(tree, kernels, o, d)
        stopped = time.perf_counter() - start
    finally:
        timer.cancel()
    assert stopped < 0.6 * full, (stopped, full)


@numba.njit(nogil=True)
def _threads(out, abort):
    out[0] = numba.get_num_threads()


def test_the_worker_thread_keeps_the_callers_thread_count():
    """numba's thread count is per thread: a trace run in the worker thread uses the count
    its caller set (benchmarks/trace.py's 1-thread runs, ``NUMBA_NUM_THREADS``)."""
    out = np.zeros(1)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        _interruptible(_threads, INTERRUPTIBLE_RAYS, out)
        assert out[0] == 1
    finally:
        numba.set_num_threads(before)
    _interruptible(_threads, INTERRUPTIBLE_RAYS, out)
    assert out[0] == before
