"""One BLAS thread per build worker: the loaded BLAS/LAPACK libraries set to one thread through ctypes.

The build solves thousands of tiny problems (7 x 7 and 3 x 3 matrices) in as many processes as there are
cores, where threaded BLAS only contends. Measured on the 2-core build machine (scipy-openblas 0.3.31,
/tmp bench of 2000 calls each, 2026-12-15): scipy's 3 x 3 ``expm`` 111 us with the default threads, 9 us
with one; a 7 x 7 ``solve`` 15.5 us vs 5.2 us; with two such processes side by side 480-530 us vs 30 us.

Of the two ways to get there, only this one is kept: setting ``OPENBLAS_NUM_THREADS`` (and friends) works
only for processes not yet started, so it cannot reach a serial build (this process has loaded BLAS
already) nor a Dask worker that was started by someone else; the ctypes call reaches all three schedulers.
Each worker calls :func:`single_threaded_blas` once.
"""
from __future__ import annotations

import ctypes

_BLAS_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
                 "openblas_set_num_threads", "MKL_Set_Num_Threads")


def loaded_blas_libraries() -> list[str]:
    """Paths of the shared libraries with "blas" in their name mapped into this process (Linux; else none)."""
    try:
        with open("/proc/self/maps") as maps:
            return sorted({line.split()[-1] for line in maps if "blas" in line.lower() and ".so" in line})
    except OSError:  # pragma: no cover - not Linux
        return []


def single_threaded_blas() -> int:
    """Run the BLAS/LAPACK libraries already loaded in this process on one thread; return how many were set."""
    count = 0
    for path in loaded_blas_libraries():
        try:
            lib = ctypes.CDLL(path)
        except OSError:  # pragma: no cover
            continue
        for name in _BLAS_SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter(ctypes.c_int(1))
                count += 1
                break
    return count
