"""The one worker pattern of the simulation experiments. A scene's configuration is a
picklable dataclass that says which diagram it needs (`key()`) and builds it
(`build(meshcat)`); each worker process builds ONE diagram per configuration, on first
use (in the executor's initializer, or on a Dask worker that joined later), and reuses it
with a fresh context for every job."""

from __future__ import annotations

from typing import Protocol

from baltazar_drake.executor import worker_cached


class SceneConfig(Protocol):
    def key(self) -> str: ...

    def build(self, meshcat=None): ...


def configure_render_threads() -> None:
    """Software rendering (Mesa llvmpipe) renders these small images fastest on the
    calling thread; its own thread pool only competes with the other workers. In a
    worker process (not the caller's, when workers=1), BLAS thread pools are limited to
    one thread for the same reason (their idle threads spin)."""
    import multiprocessing
    import os
    os.environ.setdefault("LP_NUM_THREADS", "0")
    if multiprocessing.parent_process() is not None:
        try:
            from threadpoolctl import threadpool_limits
            threadpool_limits(1)
        except ImportError:
            pass


def worker_scene(config: SceneConfig, meshcat=None):
    """This worker's ONE diagram for `config` (and the Meshcat it publishes to), built on
    first use, with the renderer's threads set for a worker."""
    configure_render_threads()
    return worker_cached(type(config).__qualname__, config.key(),
                         lambda: config.build(meshcat),
                         variant=None if meshcat is None else id(meshcat))


def init_worker(config: SceneConfig, meshcat=None) -> None:
    """Executor initializer: builds this worker's diagram (returns nothing: a Dask worker
    sends the initializer's result back)."""
    worker_scene(config, meshcat)
