"""Worker processes that never outlive their parent.

A pool worker blocked on its task queue does not notice that the parent was killed
(SIGKILL runs no clean-up): it would stay alive, holding its models in memory. Every worker
calls :func:`exit_with_parent` when it starts. On Linux the kernel delivers SIGKILL to it the
moment its parent dies (``prctl(PR_SET_PDEATHSIG)``); everywhere, a daemon thread also checks
twice a second whether the parent is still the one that started it, and ends the process if not.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager

PR_SET_PDEATHSIG = 1
POLL_SECONDS = 0.5


def exit_with_parent(parent_pid: int) -> None:
    """End this process as soon as the process ``parent_pid`` (its parent) is gone."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass                      # the polling thread below still ends the worker
    if os.getppid() != parent_pid:    # the parent died before the request took effect
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(POLL_SECONDS)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


@contextmanager
def batch_results(setup, arguments: tuple, run, batches: list, workers: int, what: str, cluster=None,
                  apart: bool = False):
    """The results of ``run(batch)`` for each batch, in order: in this process after
    ``setup(*arguments)`` when ``workers`` is 1 (and not ``apart``: this process has other work
    on its threads), else from a pool of spawned processes that
    each run ``setup(*arguments, parent pid)`` once (and so end with this process, see
    :func:`exit_with_parent`); with a ``cluster`` (bimanual.cluster.RayCluster) from its Ray
    tasks, each worker running ``setup(*arguments)`` once. A worker that dies is a
    BimanualError saying that the batches stored before it are kept and the same command
    continues (``what``: "build", "transfer"); the pool is shut down however the caller leaves."""
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    from bimanual.errors import BimanualError

    if cluster is not None:
        results = cluster.session(setup, arguments).results(run, batches)
        try:
            yield results
        finally:
            results.close()
        return
    pool = None
    if workers == 1 and not apart:
        setup(*arguments)
        results = map(run, batches)
    else:
        pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=setup,
                                   initargs=(*arguments, os.getpid()))
        results = pool.map(run, batches)
    try:
        yield results
    except BrokenProcessPool:
        raise BimanualError(f"a {what} worker died; the database holds every batch stored before it, "
                            "rerun the same command to continue") from None
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
