"""A video's frames rendered by several processes and handed back in order, memory bounded.

``FrameStream(make_renderer, steps, workers=n)`` yields ``make_renderer().frame(i)`` for each step
``i`` of ``steps``, in order. ``steps`` is cut into chunks of contiguous steps; ``n`` processes
render them: this one and ``n - 1`` workers started with the "spawn" method (a fork after an EGL
context exists hangs). Each process makes its own renderer once and then claims the next chunk
not yet claimed (a shared counter), renders it and hands its frames over (workers through one
queue); this process renders a chunk whenever the frame it needs next is not ready and a slot is
free, so that it works while the workers start (about 2 s each). A chunk holds one of ``2 n``
slots from its claim until its last frame was yielded: at most ``2 n`` chunks of frames are in
memory. Every renderer renders a frame before its first one (``SceneRenderer`` does), so the
frames are identical whichever process rendered them. ``n = 1`` renders everything here;
``here=False`` leaves all of it to ``n`` workers (this process only waits and hands frames on).

The factory is pickled here with the scene's ``MjSpec`` left out (it does not pickle; the workers
render from the compiled model) and free ``MjvCamera``s rebuilt field by field. Workers ignore
Ctrl-C: this process stops them (on Ctrl-C, an exception, or an early exit from the ``with``
block) and raises a worker's exception as its own, with the worker's traceback as a note. The
spawn method re-runs the main script in each worker: a script that renders with workers keeps its
top-level code under ``if __name__ == "__main__":`` (without it the workers die at start and the
error says so).

>>> with FrameStream(functools.partial(TrialRenderer, log), range(len(log)), workers=2) as frames:
...     for rgb in frames:   # (height, width, 3) uint8, step 0 first
...         writer.write(rgb)
"""

from __future__ import annotations

import contextlib
import copyreg
import io
import logging
import multiprocessing as mp
import os
import pickle
import queue
import signal
import traceback
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from mjassist.errors import MjassistError

log_ = logging.getLogger(__name__)

MAX_AUTO_WORKERS = 8
# Starting a worker (a fresh interpreter importing mujoco, trimesh, matplotlib and the renderer)
# costs about 2.5 s of a core, and this process renders slower meanwhile. Measured on 2 cores at
# 640x480 (tools/bench_video.py): 130 and 145 frame trials render at 39 (planar) and 35
# (spatial) frames/s here alone, at 27 and 31 with a worker; 4x as many frames at 53 and 35
# here alone, at 57 and 42 with a worker.
MIN_FRAMES_PER_WORKER = 320
BUFFER_BYTES = 64 * 2**20  # frames of claimed chunks, all processes together
MAX_CHUNK_FRAMES = 8
POLL_S = 0.5  # how often a waiting reader checks that the workers are alive
JOIN_S = 10.0


class FrameRenderer(Protocol):
    """What ``make_renderer()`` returns: a context manager with ``frame(i)``."""

    def __enter__(self) -> FrameRenderer: ...

    def __exit__(self, *exc_info: object) -> None: ...

    def frame(self, i: int) -> NDArray[np.uint8]: ...


def available_cores() -> int:
    """The CPU cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def auto_workers(n_frames: int, width: int, height: int) -> int:
    """Processes to render ``n_frames`` frames of ``width`` x ``height``: one per available core
    (at most ``MAX_AUTO_WORKERS``) and per ``MIN_FRAMES_PER_WORKER`` 640x480 frames' worth of
    pixels beyond the first (this process renders too)."""
    work = n_frames * width * height / (640.0 * 480.0)
    return max(1, min(available_cores(), MAX_AUTO_WORKERS, 1 + int(work // MIN_FRAMES_PER_WORKER)))


class FrameStream:
    """Context-managed iterator over the frames of ``steps`` (see the module's docstring).

    ``make_renderer``: a picklable factory (e.g. a ``functools.partial`` of a renderer class) of
    a ``FrameRenderer``; ``workers`` the processes rendering, this one included unless ``here``
    is False; ``frame_bytes`` one frame's size, which sets the chunks' length. After the
    iteration, ``peak`` is the most frames that were held here at once, ``rendered_here`` how
    many this process rendered."""

    def __init__(
        self,
        make_renderer: Callable[[], FrameRenderer],
        steps: Sequence[int],
        *,
        workers: int = 1,
        here: bool = True,
        frame_bytes: int = 640 * 480 * 3,
    ) -> None:
        self.steps = [int(i) for i in steps]
        self.workers = max(1, min(int(workers), len(self.steps)))
        self.here = bool(here) or self.workers == 1
        self.slots = 2 * self.workers
        self.peak = self.rendered_here = 0
        fit = BUFFER_BYTES // (self.slots * max(1, frame_bytes))
        self.chunk = max(1, min(MAX_CHUNK_FRAMES, fit, -(-len(self.steps) // (2 * self.workers))))
        self.chunks = [
            (a, min(a + self.chunk, len(self.steps))) for a in range(0, len(self.steps), self.chunk)
        ]
        self._make = make_renderer
        self._stack = contextlib.ExitStack()
        self._procs: list[Any] = []
        self._results: Any = None  # the workers' queues (with more than one process)
        self._inbox: Any = None

    def __enter__(self) -> FrameStream:
        if self.workers > 1:
            ctx = mp.get_context("spawn")
            self._next = ctx.Value("i", 0)  # the next chunk to claim
            self._free = ctx.Semaphore(self.slots)
            self._results = ctx.Queue()
            # The factory and the steps go through a queue, not the process arguments: a spawned
            # child that dies before reading its arguments (a script without a main guard) would
            # leave start() blocked on a full pipe for ever.
            self._inbox = ctx.Queue()
            payload = dumps((self._make, self.steps, self.chunks))
            try:
                for w in range(1 if self.here else 0, self.workers):
                    args = (self._inbox, self._next, self._free, self._results)
                    p = ctx.Process(target=_work, args=args, name=f"frames-{w}", daemon=True)
                    p.start()
                    self._procs.append(p)
                    self._inbox.put(payload)
            except BaseException:
                self._stop()
                raise
            log_.debug("%d frame workers, chunks of %d frames", len(self._procs), self.chunk)
        if self.here:
            try:
                self._renderer = self._stack.enter_context(self._make())
            except BaseException:
                self._stop()
                raise
        return self

    def __exit__(self, *exc_info: object) -> None:
        try:
            # Every frame was handed over, or none will be: a worker still starting (this process
            # rendered a short video alone) or still running (an error, Ctrl-C) has nothing to add.
            self._stop()
        finally:
            self._stack.close()

    def __iter__(self) -> Iterator[NDArray[np.uint8]]:
        if self.workers == 1:
            for i in self.steps:
                self.rendered_here += 1
                self.peak = 1
                yield self._renderer.frame(i)
            return
        stash: dict[tuple[int, int], NDArray[np.uint8]] = {}  # (chunk, index) -> frame
        for c, (a, b) in enumerate(self.chunks):
            for j in range(a, b):
                while (c, j) not in stash:
                    self._advance(c, stash)
                    self.peak = max(self.peak, len(stash))
                yield stash.pop((c, j))
            self._free.release()  # chunk c is out of memory

    def _advance(self, c: int, stash: dict[tuple[int, int], NDArray[np.uint8]]) -> None:
        """Bring a frame nearer: take one a worker sent, else render the next unclaimed chunk here
        (chunk ``c``, needed now, is always claimable when unclaimed: every chunk before it was
        yielded, so no slot is taken), else wait for a worker."""
        with contextlib.suppress(queue.Empty):
            self._take(self._results.get_nowait(), stash)
            return
        with self._next.get_lock():
            unclaimed = self.here and self._next.value < len(self.chunks)
            if unclaimed and (self._next.value <= c or self._free.acquire(block=False)):
                if self._next.value <= c:
                    self._free.acquire()  # free: see above
                mine = self._next.value
                self._next.value += 1
            else:
                mine = -1
        if mine >= 0:
            a, b = self.chunks[mine]
            for j in range(a, b):
                stash[(mine, j)] = self._renderer.frame(self.steps[j])
            self.rendered_here += b - a
            return
        while True:
            try:
                self._take(self._results.get(timeout=POLL_S), stash)
                return
            except queue.Empty:
                failed = [p for p in self._procs if p.exitcode not in (None, 0)]
                if failed or all(p.exitcode is not None for p in self._procs):
                    codes = [p.exitcode for p in self._procs]
                    raise MjassistError(
                        f"frame workers ended (exit codes {codes}) before sending chunk {c} of the "
                        "video; they start with the spawn method, which re-runs the main script: keep "
                        'a script\'s top-level code under `if __name__ == "__main__":`, or pass workers=1'
                    ) from None

    @staticmethod
    def _take(item: tuple[Any, ...], stash: dict[tuple[int, int], NDArray[np.uint8]]) -> None:
        if item[0] == "error":
            _, name, exc, text = item
            exc.add_note(f"in frame worker {name}:\n{text}")
            raise exc
        _, c, j, rgb = item
        stash[(c, j)] = rgb

    def _stop(self) -> None:
        """End every worker still running and release the queue."""
        for p in self._procs:
            if p.is_alive():
                p.terminate()
        for p in self._procs:
            p.join(JOIN_S)
            if p.is_alive():
                p.kill()
                p.join(JOIN_S)
        for q in (self._results, self._inbox):
            if q is not None:
                q.cancel_join_thread()  # a dead worker leaves its queue's pipe full: do not wait
                q.close()
        self._procs = []


def _work(inbox: Any, next_chunk: Any, free: Any, out: Any) -> None:
    """A worker: take the pickled (factory, steps, chunks) from ``inbox``, then claim chunks
    (index ranges into ``steps``) until none is left, rendering each into ``out`` as ("frame",
    chunk, index, rgb)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the reader stops the workers
    # One rasteriser thread per worker: llvmpipe starts one per core in every process otherwise,
    # and the processes already fill the cores (unless the user chose a number).
    os.environ.setdefault("LP_NUM_THREADS", "1")
    name = mp.current_process().name
    try:
        make, steps, chunks = pickle.loads(inbox.get())
        with make() as renderer:
            while True:
                free.acquire()
                with next_chunk.get_lock():
                    c = next_chunk.value
                    next_chunk.value += 1
                if c >= len(chunks):
                    free.release()
                    return
                a, b = chunks[c]
                for j in range(a, b):
                    out.put(("frame", c, j, renderer.frame(steps[j])))
    except BaseException as exc:  # sent to the reader, which raises it
        text = traceback.format_exc()
        try:
            pickle.dumps(exc)
        except Exception:  # not picklable: its type and message travel instead
            exc = MjassistError(f"{type(exc).__name__}: {exc}")
        out.put(("error", name, exc, text))


def dumps(obj: object) -> bytes:
    """``obj`` pickled for a spawned worker: a scene's ``MjSpec`` as None, an ``MjvCamera`` by its fields."""
    buffer = io.BytesIO()
    pickler = pickle.Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL)
    pickler.dispatch_table = copyreg.dispatch_table.copy()
    pickler.dispatch_table[mujoco.MjSpec] = _drop
    pickler.dispatch_table[mujoco.MjvCamera] = _reduce_camera
    pickler.dump(obj)
    return buffer.getvalue()


def _drop(_: object) -> tuple[type[None], tuple[()]]:
    return type(None), ()


def _reduce_camera(cam: mujoco.MjvCamera) -> tuple[Callable[..., mujoco.MjvCamera], tuple[Any, ...]]:
    fields = (
        int(cam.type),
        int(cam.fixedcamid),
        int(cam.trackbodyid),
        tuple(float(v) for v in cam.lookat),
        float(cam.distance),
        float(cam.azimuth),
        float(cam.elevation),
        int(cam.orthographic),
    )
    return _camera, fields


def _camera(
    kind: int,
    fixedcamid: int,
    trackbodyid: int,
    lookat: tuple[float, float, float],
    distance: float,
    azimuth: float,
    elevation: float,
    orthographic: int,
) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type, cam.fixedcamid, cam.trackbodyid = kind, fixedcamid, trackbodyid
    cam.lookat[:] = lookat
    cam.distance, cam.azimuth, cam.elevation, cam.orthographic = distance, azimuth, elevation, orthographic
    return cam
