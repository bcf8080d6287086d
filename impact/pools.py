"""Worker pools that never outlive their command.

With the default action of SIGTERM only the parent process dies: the pool's
workers go on computing their queue, and they (and multiprocessing's resource
tracker) keep the caller's pipes open. Inside :func:`stop_on_signals` SIGTERM
and SIGHUP raise :class:`SignalInterrupt` in the main thread instead, so the
clean-up runs; :func:`ending` ends a pool's workers at once on any exception
(an interrupt, an error, a consumer that stopped early) instead of waiting for
the running tasks.
"""
from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor


class SignalInterrupt(KeyboardInterrupt):
    """SIGTERM (or SIGHUP) stopped the work: handled like Ctrl-C, with the signal's name and number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
        self.signal_name = signal.Signals(signum).name


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`SignalInterrupt` inside the block (main thread only; SIGINT stays
    KeyboardInterrupt); the previous handlers come back afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signals are delivered to the main thread only; nothing to install here
        return

    def stop(signum: int, _frame: object) -> None:
        raise SignalInterrupt(signum)

    wanted = [signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    previous = {sig: signal.signal(sig, stop) for sig in wanted}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def held_signals() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP wait until the block ends (a few renames that must all happen or none);
    then the pending one acts as usual. Main thread only, where the platform can block signals."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    wanted = {signal.SIGINT, signal.SIGTERM} | ({signal.SIGHUP} if hasattr(signal, "SIGHUP") else set())
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, wanted)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def end_workers(pool: ProcessPoolExecutor, grace_s: float = 2.0) -> None:
    """Stop a pool now: cancel what has not started, terminate the running workers (SIGTERM, then SIGKILL)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # the executor has no public handle
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.terminate()
    deadline = time.monotonic() + grace_s
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.join(max(0.0, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)


@contextlib.contextmanager
def ending(pool: ProcessPoolExecutor) -> Iterator[ProcessPoolExecutor]:
    """Use ``pool`` with SIGTERM/SIGHUP as :class:`SignalInterrupt`; end its workers at once on any exception,
    shut it down normally otherwise."""
    try:
        with stop_on_signals():
            yield pool
    except BaseException:
        end_workers(pool)
        raise
    pool.shutdown(wait=True)
