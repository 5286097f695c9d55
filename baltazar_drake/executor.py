"""The one executor for embarrassingly parallel work (trials, folds, sweeps, chains).

Local processes by default; a Dask distributed cluster when the user names a scheduler
(`pip install baltazar-drake[cluster]`). Dask's protocol carries pickles, so a scheduler can
run code on this machine and this machine's jobs on its workers: name only a scheduler you
trust. A `tls://` address uses Dask's security settings (the `distributed.comm.tls` section
of the Dask configuration: CA, certificate and key files). Results come back in the order of the items, and
`on_result(index, result)` is called as each one finishes, so that long runs can append
results to disk as they go and resume after a crash.
Within `shared_processes(workers)` the maps on that many local processes share one pool
(`baltazar reproduce` runs its stages so).
"""

from __future__ import annotations

import contextlib
import os
from typing import Any, Callable, Sequence

from tqdm import tqdm

from baltazar_drake.errors import BaltazarError

_worker_state: dict[str, Any] = {}
_shared_pool: dict[str, Any] = {}      # within `shared_processes`: "pool", "workers"


def worker_state() -> dict[str, Any]:
    """Per-process storage filled by the initializer (e.g. one Drake diagram per worker)."""
    return _worker_state


def worker_cached(name: str, key, build: Callable[[], Any], variant=None) -> Any:
    """The object this worker holds under `name`, built by `build()` unless the one held was
    made for the same `key` (e.g. one Drake diagram per worker, reused across jobs). A
    `variant` (e.g. the Meshcat a diagram publishes to) must match too when given; without
    one, the held object of that key serves whatever its variant."""
    held = _worker_state.get(name)
    if held is None or held[0] != key or (variant is not None and held[1] != variant):
        held = _worker_state[name] = (key, variant, build())
    return held[2]


def _run_initializer(initializer, initargs):
    if initializer is not None:
        initializer(*initargs)


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 2))


def parallel_map(fn: Callable, items: Sequence, workers: int | None = 1,
                 scheduler=None, desc: str | None = None,
                 on_result: Callable[[int, Any], None] | None = None,
                 initializer: Callable | None = None, initargs: tuple = (),
                 progress: bool = True) -> list:
    """`[fn(item) for item in items]`, in parallel. `fn` (and `initializer`) must be
    picklable top-level functions when workers > 1 or a scheduler is given. `scheduler` is a
    Dask scheduler address, or a `dask.distributed.Client`; the initializer runs on the
    cluster's workers present at the start."""
    items = list(items)
    results: list = [None] * len(items)
    bar = tqdm(total=len(items), desc=desc, disable=not progress or not items, leave=False,
               mininterval=0.5)

    def done(index, result):
        results[index] = result
        if on_result is not None:
            on_result(index, result)
        bar.update(1)

    try:
        if scheduler:
            _dask_map(fn, items, scheduler, done, initializer, initargs)
        elif workers is None or workers <= 1 or len(items) <= 1:
            _run_initializer(initializer, initargs)
            for k, item in enumerate(items):
                done(k, fn(item))
        else:
            _process_map(fn, items, workers, done, initializer, initargs)
    finally:
        bar.close()
    return results


def _new_pool(workers, initializer=None, initargs=()):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    # forkserver: children start clean (no inherited threads from pydrake or BLAS).
    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("forkserver"),
                               initializer=_run_initializer, initargs=(initializer, initargs))


def _initialized_call(initializer, initargs, fn, item):
    """A shared pool's job: the map's initializer (idempotent), then `fn(item)`."""
    _run_initializer(initializer, initargs)
    return fn(item)


@contextlib.contextmanager
def shared_processes(workers: int):
    """Within this block, every `parallel_map` on `workers` local processes runs on one pool
    of them, started at its first use and shut down at the end, instead of a pool per call:
    a sequence of short maps (the stages of `baltazar reproduce`) then pays each process's
    start (imports) once, and a worker keeps the diagrams it built (`worker_cached`) for
    the next map on the same scene. A map's initializer then runs before each of its jobs
    on the worker that runs it, so it must be idempotent (`init_worker` is: it builds the
    worker's diagram once). Maps with other numbers of workers, or a scheduler, run as
    outside the block; blocks do not nest (an inner block uses the outer's pool).

    Args:
        workers: The local processes of the shared pool.
    """
    if _shared_pool:
        yield
        return
    _shared_pool.update(workers=int(workers), pool=None)
    try:
        yield
    finally:
        pool = _shared_pool.get("pool")
        _shared_pool.clear()
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _process_map(fn, items, workers, done, initializer, initargs):
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    if _shared_pool.get("workers") != workers:
        with _new_pool(workers, initializer, initargs) as pool:
            futures = {pool.submit(fn, item): k for k, item in enumerate(items)}
            for future in as_completed(futures):
                done(futures[future], future.result())
        return
    if _shared_pool["pool"] is None:
        _shared_pool["pool"] = _new_pool(workers)
    pool = _shared_pool["pool"]
    futures = {pool.submit(_initialized_call, initializer, initargs, fn, item): k
               for k, item in enumerate(items)}
    try:
        for future in as_completed(futures):
            done(futures[future], future.result())
    except BaseException as e:
        for future in futures:
            future.cancel()
        if isinstance(e, BrokenProcessPool):       # a worker died: the next map starts anew
            _shared_pool["pool"] = None
            pool.shutdown(wait=False, cancel_futures=True)
        raise


def _distributed():
    try:
        import dask.distributed
    except ImportError:
        raise BaltazarError("a Dask scheduler was named but dask.distributed is not installed: "
                            "pip install 'baltazar-drake[cluster]'") from None
    return dask.distributed


def connect(address: str, timeout: float = 10.0):
    """A Dask client of the scheduler at `address`, or an error naming it."""
    try:
        return _distributed().Client(address, timeout=timeout)
    except BaltazarError:
        raise
    except Exception as e:  # refused, timed out, bad TLS setup: all "cannot connect"
        raise BaltazarError(f"--scheduler {address}: cannot connect to a Dask scheduler there "
                            f"({type(e).__name__}: {e})") from None


def check_scheduler(address: str) -> None:
    """Fails now, before any work starts, when no scheduler answers at `address`."""
    connect(address).close()


def _dask_map(fn, items, scheduler, done, initializer, initargs):
    as_completed = _distributed().as_completed
    client = scheduler if not isinstance(scheduler, str) else connect(scheduler)
    try:
        if initializer is not None:
            client.run(initializer, *initargs)
        futures = client.map(fn, items, pure=False)
        index = {f.key: k for k, f in enumerate(futures)}
        for future in as_completed(futures):
            done(index[future.key], future.result())
    finally:
        if isinstance(scheduler, str):
            client.close()
