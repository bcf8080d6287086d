"""Where a build's chunks run: in this process, in a local process pool, or on a Dask distributed cluster.

Each yields the chunks' results in completion order; the table does not depend on which one ran them.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Generator
from concurrent.futures import ProcessPoolExecutor, as_completed

from impact.errors import TableError
from impact.pools import end_workers
from impact.tables.blas_threads import single_threaded_blas
from impact.tables.evaluate import BUILD_CORE, ChunkResult, evaluate_chunk
from impact.tables.grid_spec import GridSpec
from impact.tables.inputs import input_digests, to_json


def _serial(spec_json: str, todo: list[int], core: str) -> Generator[bytes, None, None]:
    for i in todo:
        yield evaluate_chunk(spec_json, i, core=core)


def pool_worker_init() -> None:
    """Ctrl-C is the parent's business: it stops the pool and keeps the finished chunks."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    single_threaded_blas()


def _pool(spec_json: str, todo: list[int], workers: int, core: str) -> Generator[bytes, None, None]:
    ctx = multiprocessing.get_context("spawn")  # no fork of a process with threads (progress bar, BLAS)
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=pool_worker_init)
    finished = False
    try:
        futures = [pool.submit(evaluate_chunk, spec_json, i, None, core) for i in todo]
        for fut in as_completed(futures):
            yield fut.result()
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # an interrupt, an error or a consumer that stopped early: do not wait for running chunks
            end_workers(pool)


def check_scheduler_address(address: str) -> None:
    """TableError unless ``address`` is a Dask scheduler's (tcp:// or tls://, host and port), checked without
    connecting: a distributed Client made from a bad address still closes itself at exit, for 20 s."""
    try:
        from distributed.comm.addressing import parse_address, parse_host_port
    except ImportError:  # the optional `cluster` extra
        raise TableError("--scheduler needs Dask's distributed package, which is not installed; install the "
                         "cluster extra: pip install 'impact[cluster]' (or build without --scheduler)") from None
    try:
        scheme, location = parse_address(address)
        _, port = parse_host_port(location)
    except ValueError as exc:
        raise TableError(f"--scheduler {address!r} is not a Dask scheduler address ({exc}); give it as "
                         "tcp://HOST:PORT, as `dask scheduler` prints it") from None
    if scheme not in ("tcp", "tls") or not 0 < int(port) < 65536:
        raise TableError(f"--scheduler {address!r}: give tcp://HOST:PORT (or tls://), with a port 1-65535, as "
                         "`dask scheduler` prints it")


def _dask(spec_json: str, todo: list[int], address: str, core: str) -> Generator[bytes, None, None]:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:  # the optional `cluster` extra
        raise TableError("--scheduler needs Dask's distributed package, which is not installed; install the "
                         "cluster extra: pip install 'impact[cluster]' (or build without --scheduler)") from None
    try:
        client = Client(address, timeout="10s")  # type: ignore[no-untyped-call]  # distributed is untyped
    except (OSError, TimeoutError) as exc:
        raise TableError(f"cannot reach the Dask scheduler at {address}: {exc}; start one with "
                         "`dask scheduler` and workers with `dask worker ADDRESS`") from None
    try:
        expected = to_json(input_digests(GridSpec.from_json(spec_json)))  # each worker checks its own copies
        futures = client.map(evaluate_chunk, [spec_json] * len(todo), todo, [expected] * len(todo),
                             [core] * len(todo), pure=False)
        for fut in dask_completed(futures):  # type: ignore[no-untyped-call]  # distributed is untyped
            yield fut.result()
    finally:
        client.close()  # type: ignore[no-untyped-call]  # distributed is untyped


def run_chunks(spec: GridSpec, indices: list[int], *, workers: int = 1,
               scheduler: str | None = None, core: str = BUILD_CORE) -> Generator[ChunkResult, None, None]:
    """Solve the given chunks (serially, in a process pool or on a Dask scheduler), in completion order.

    ``core``: the planner path (:data:`impact.tables.evaluate.BUILD_CORE`); the results do not depend on it."""
    spec_json = spec.to_json()
    if scheduler:
        stream = _dask(spec_json, indices, scheduler, core)
    elif workers == 1 or len(indices) <= 1:
        stream = _serial(spec_json, indices, core)
    else:
        stream = _pool(spec_json, indices, min(workers, len(indices)), core)
    with contextlib.closing(stream):
        for data in stream:
            yield ChunkResult.from_bytes(data)


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def scheduler_name(n_chunks: int, workers: int, scheduler: str | None) -> str:
    """How :func:`run_chunks` runs ``n_chunks`` chunks with these options (for the report)."""
    if scheduler:
        return f"dask {scheduler}"
    if workers == 1 or n_chunks <= 1:
        return "serial"
    return f"process pool x{min(workers, n_chunks)}"
