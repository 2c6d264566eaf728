"""BLAS in one thread while a fit works on a few samples.

numpy's OpenBLAS splits even small products (a Jacobian of 20,000 samples by ten parameters)
over every core, and its threads spin for a while after each call. On the default path, whose
start, subset fit and polish all work on at most POLISH_SAMPLES samples, that cost more than it
saved and kept the second core from the error report's own threads: the default fit of a MERL
table took about 30 % less wall time and half the CPU with BLAS in one thread (bench/README.md). Fits on all of a large table keep BLAS's threads, which pay off
there. The limit is scoped (threadpoolctl, which finds whichever BLAS the process loaded) and
undone on leaving; it is the process's, so while a fit runs in a background thread, the host's
own BLAS calls (Blender's) run in one thread too.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext

#: Problems of at most this many samples run with BLAS in one thread.
ONE_THREAD_MAX_SAMPLES = 100_000


@contextmanager
def one_thread() -> Iterator[None]:
    """BLAS in one thread inside the block."""
    from threadpoolctl import ThreadpoolController  # 16 ms of import: only when a fit runs

    # A controller per use: it sees the BLAS libraries loaded by then (scipy brings its own).
    with ThreadpoolController().limit(limits=1, user_api="blas"):
        yield


def for_samples(samples: int) -> AbstractContextManager[None]:
    """A context in which BLAS runs in one thread if a problem of ``samples`` samples is small."""
    return one_thread() if samples <= ONE_THREAD_MAX_SAMPLES else nullcontext()
