"""The one worker pattern of the simulation experiments. A scene's configuration is a
picklable dataclass that says which diagram it needs (`key()`) and builds it
(`build(meshcat)`); each worker process builds ONE diagram per configuration, on first
use (in the executor's initializer, or on a Dask worker that joined later), and reuses it
with a fresh context for every job."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Protocol, Sequence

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


def record_runs(meshcat, publish_period: float, html_path, items: Sequence,
                run: Callable[[object], tuple[dict, float]]) -> list[dict]:
    """Runs `run(item)` for each item, one after the other, while `meshcat` records, and
    saves the recording as a self-contained HTML page (`Meshcat.StaticHtml`, it plays in any
    browser without a server). Each run starts from t = 0, exactly as it runs unrecorded (a
    shifted clock would round periodic events' times differently, and contact amplifies
    that); its frames go later on the recording's timeline, a second after the last run's.

    Args:
        meshcat: The pydrake Meshcat the runs' diagram publishes to.
        publish_period: The visualizer's period (s): the recording's frame rate.
        html_path: The page to write (its folder is made).
        items: What to run, in order.
        run: One run: item -> (its segment's description, its simulated time in s).

    Returns:
        Per item its description with "start_sec" and "end_sec" on the recording's timeline.
    """
    html_path = Path(html_path)
    html_path.parent.mkdir(parents=True, exist_ok=True)
    meshcat.StartRecording(frames_per_second=1.0 / publish_period,
                           set_visualizations_while_recording=False)
    recording = meshcat.get_mutable_recording()
    offset, segments = 0.0, []
    for item in items:
        # The animation's start time only maps times to frames; it is not sent to Meshcat.
        recording.set_start_time(-offset)
        segment, sim_time = run(item)
        segments.append({**segment, "start_sec": offset, "end_sec": offset + sim_time})
        offset = math.ceil(offset + sim_time) + 1.0
    recording.set_start_time(0.0)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    html_path.write_text(meshcat.StaticHtml())
    return segments
