"""The process pool that sweeps and `twin check` run their jobs in.

forkserver: workers fork from a clean server that has imported the heavy modules once (``preload``), so
they start fast, and no state of the calling (threaded) process crosses a fork.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

#: One BLAS thread per worker: the pool already uses every core, and OpenBLAS's own threads would
#: oversubscribe them (measured: 2-worker speed-up 1.49 -> 1.55). Ray's workers get the same.
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextmanager
def process_pool(workers: int, preload: Sequence[str] = ()) -> Iterator[ProcessPoolExecutor]:
    ctx = multiprocessing.get_context("forkserver")
    if preload:
        ctx.set_forkserver_preload(list(preload))
    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)  # inherited by the fork server, which starts at the first submit
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            yield pool
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
