"""Where a sweep's points run: local worker processes or a Dask cluster, both as a
:class:`concurrent.futures.Executor` (``submit`` returning futures), plus a way to stop at once.

Local workers are processes (Ipopt's MUMPS is not thread-safe), started fresh ("spawn": no
copy of the parent's threads) and importing hybridopt once, at start-up, for all their points;
a Dask worker imports it with the first point it runs and keeps it for the rest.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
from collections.abc import Callable
from dataclasses import dataclass

INSTALL_DASK = "pip install 'hybridopt[distributed]' (or: pip install 'dask[distributed]')"
CONNECT_TIMEOUT = 10.0  # seconds to reach a scheduler


class ExecutorError(ValueError):
    """No executor for these arguments: a missing optional dependency or an unreachable scheduler."""


@dataclass
class Workers:
    """An executor, a description for the console, and how to stop it at once or close it."""

    executor: cf.Executor
    description: str
    stop: Callable[[], None]  # cancel what is queued and end running points now (Ctrl-C)
    close: Callable[[], None]  # wait for nothing more and release the workers


def local_workers(n: int) -> Workers:
    """Return a pool of ``n`` worker processes."""
    from hybridopt.study.worker import init_worker

    pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=init_worker, initargs=(os.getpid(),))

    def stop() -> None:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in processes:  # a point in Ipopt would otherwise run to its end
            if p.is_alive():
                p.terminate()
        for p in processes:
            p.join(timeout=5)

    return Workers(pool, f"{n} local worker process{'es' if n != 1 else ''}", stop,
                   lambda: pool.shutdown(wait=True))


def dask_workers(address: str, timeout: float | None = None) -> Workers:
    """Return the executor of a Dask ``distributed`` client connected to the scheduler at ``address``."""
    timeout = CONNECT_TIMEOUT if timeout is None else timeout
    try:
        from distributed import Client
    except ImportError:
        raise ExecutorError(f"--scheduler needs Dask's distributed scheduler, which is not installed; "
                            f"install it with: {INSTALL_DASK}") from None
    try:
        client = Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ExecutorError(f"--scheduler {address}: cannot reach a Dask scheduler there within "
                            f"{timeout:g} s ({type(exc).__name__}: {exc})") from None
    executor = client.get_executor(pure=False)
    n = len(client.scheduler_info().get("workers", {}))

    def stop() -> None:
        executor.shutdown(wait=False)  # cancels the futures not finished
        client.close()

    def close() -> None:
        executor.shutdown(wait=True)
        client.close()

    return Workers(executor, f"Dask scheduler {address} ({n} worker{'s' if n != 1 else ''})", stop, close)
