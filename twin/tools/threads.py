"""One BLAS thread per process.

Every matrix product in twin is small: 3600 x 3 beam directions times a rotation, the station
measurement's covariance of at most a few hundred rows, 3 x 3 poses. OpenBLAS (numpy's and
scipy's) still splits such products over every core and lets its threads spin after each call,
while twin already runs its own parallel work: one scanner per thread in a Simulation, one run
per worker process in a sweep. The two fought: in a datasheet mission the Python side of a ray
cast grew from 0.5 to 3 ms (the scanner threads waiting for OpenBLAS's), and two sweep workers
shared two cores with four BLAS threads. Entry points (the CLI, sweep workers, the benchmark
scripts, the test suite) call :func:`limit_blas_threads` once; the library itself never changes
a process-wide setting on its own.
"""

from __future__ import annotations

_LIMITED: set[int] = set()


def limit_blas_threads(n: int = 1) -> None:
    """Cap the BLAS libraries loaded in this process (and loaded later by numpy/scipy
    imports already done) at ``n`` threads; idempotent."""
    if n in _LIMITED:
        return
    import numpy  # noqa: F401  (loads the BLAS, so the limit reaches it)
    import scipy.linalg  # noqa: F401  (scipy's own OpenBLAS)
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=n, user_api="blas")
    _LIMITED.add(n)
