"""Worker processes that Ctrl-C cannot interrupt halfway through their start.

A terminal's Ctrl-C goes to the whole process group: the main process and every process it started.
Only the main process may act on it (it cancels, ends the pool and says "cancelled" in one line).
Python's forkserver ignores SIGINT only once it has imported its preloaded modules, which takes a
second or two on a loaded machine; a Ctrl-C in that window printed the forkserver's own traceback.
A worker left to start after the main process had gone printed another.

So SIGINT is held while a pool starts (`sigint_held`): processes started then inherit it blocked,
and a new Python keeps it blocked for its whole life, so the forkserver, and the workers it forks,
never see Ctrl-C. The main process loses nothing: a Ctrl-C pressed meanwhile arrives as
KeyboardInterrupt the moment the pool is up. A pool whose work did not finish is ended at once
(`stop_pool`).
"""
from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import signal
import threading
from typing import Iterator


def pool_context(preload: list[str]) -> multiprocessing.context.BaseContext:
    """forkserver on Linux, spawn elsewhere; never plain fork.

    Forking a process whose OpenCV thread pool has run copies its locked mutexes, and the child's first
    OpenCV call then hangs (measured: it does). A forkserver is a fresh process, started once per
    session with `preload` imported, so later pools start in milliseconds.
    """
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(preload)
        return context
    return multiprocessing.get_context("spawn")


@contextlib.contextmanager
def sigint_held() -> Iterator[None]:
    """Hold Ctrl-C while worker processes start; they inherit it held for good, and the main process
    receives one that came meanwhile as soon as the hold ends.

    Blocking SIGINT in the main thread is what the new processes inherit. It does not hold it for this
    process: the kernel hands a process-wide signal to any thread that does not block it (OpenBLAS's
    and OpenCV's threads), and Python then runs the handler in the main thread anyway. So the
    handler is also swapped for one that only notes the signal, and the note is replayed at the end.
    Where signal masks do not exist (Windows) or off the main thread (which never sees SIGINT), this
    does nothing.
    """
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    # CPython starts its resource tracker (every pool needs one) with SIGINT blocked and then
    # *unblocks* it, whatever the mask was: so it must be running before the hold begins.
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    noted: list[int] = []
    previous_handler = signal.signal(signal.SIGINT, lambda signum, frame: noted.append(signum))
    previous_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous_mask)
        signal.signal(signal.SIGINT, previous_handler)
        if noted:  # as it would have arrived: KeyboardInterrupt, for Python's own handler
            signal.raise_signal(signal.SIGINT)


#: At most this long for an ended pool's manager thread to finish (`stop_pool`).
MANAGER_JOIN_SECONDS = 2.0


def stop_pool(executor: concurrent.futures.ProcessPoolExecutor, *, finished: bool) -> None:
    """End a pool. When its work did not finish (Ctrl-C, a cancel, an error), its workers are ended at
    once: what they hold is dropped anyway, and a worker left to start after the main process has gone
    fails on the pool's vanished semaphores with a traceback of its own."""
    # The pool's manager thread reaps the workers and then closes its wake-up pipe. Python's exit
    # handler (3.11 to 3.13) writes to that pipe after checking it is open, without a lock: if the
    # program ends while the thread is closing it, the write fails on the closed pipe and Python prints
    # "Exception ignored ... Bad file descriptor" with a traceback after our "cancelled". So an ended
    # pool's manager is waited for (milliseconds once its workers have ended; bounded), and the pipe is
    # closed before the program can end. shutdown() forgets the thread: it is taken first.
    manager = getattr(executor, "_executor_manager_thread", None)
    if not finished:
        terminate = getattr(executor, "terminate_workers", None)  # Python 3.14+
        if terminate is not None:
            terminate()
        else:
            for process in list((getattr(executor, "_processes", None) or {}).values()):
                with contextlib.suppress(Exception):  # it may have ended already
                    process.terminate()
    executor.shutdown(wait=finished, cancel_futures=True)
    if not finished and manager is not None and manager is not threading.current_thread():
        manager.join(timeout=MANAGER_JOIN_SECONDS)
