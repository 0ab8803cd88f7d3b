"""Decode frames ahead of the odometry in a background thread (OpenCV releases the GIL)."""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Iterator

import numpy as np

from semvo.io.sequence import Frame
from semvo.io.source import FrameSource

LabelReader = Callable[[int], np.ndarray | None]
FramePreparer = Callable[[Frame], object]
_DONE = object()


def prefetch_frames(
    source: FrameSource,
    labels: LabelReader | None = None,
    depth: bool = False,
    start: int = 0,
    stop: int | None = None,
    queue_size: int = 8,
    prepare: FramePreparer | None = None,
) -> Iterator[Frame]:
    """Yield frames start..stop-1 of `source` in order, decoded by a background thread.

    `labels(index)` gives each frame's annular label map (uint8 [H, W]) or None.
    `prepare(frame)` (e.g. `Odometry.prepare`) runs in that thread too, on each frame before it
    is yielded, and stores its result in `frame.prepared`. An error in the reader thread is
    raised here, at the frame where it happened.
    """
    buffer: queue.Queue = queue.Queue(maxsize=queue_size)
    cancelled = threading.Event()

    def put(item) -> bool:
        while not cancelled.is_set():
            try:
                buffer.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def read_all() -> None:
        try:
            for frame in source.frames(start, stop, depth=depth):
                if labels is not None:
                    frame.semantics = labels(frame.index)
                if prepare is not None:
                    frame.prepared = prepare(frame)
                if not put(frame):
                    return
        except BaseException as exc:  # handed to the consumer, which re-raises it
            put(exc)
            return
        put(_DONE)

    reader = threading.Thread(target=read_all, name="semvo-prefetch", daemon=True)
    reader.start()
    try:
        while True:
            item = buffer.get()
            if item is _DONE:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        cancelled.set()
        reader.join(timeout=5)
