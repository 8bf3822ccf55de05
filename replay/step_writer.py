"""Record engine steps on a thread of their own, so that encoding never holds up the engine.

Recording a step builds its messages and encodes its frame. At 1280x720 the JPEG costs about
5 ms of the engine's thread a frame, and the H.264 encoder's hand-over 2 ms plus the wait for it.
That is time the tracker needs: 3x real time at 30 fps leaves 11.1 ms a frame for everything.
A `StepWriter` hands each step to one writer thread through a bounded queue. One consumer keeps
the order, so the file holds the same messages in the same order as when the engine's thread
wrote them. When the writer is `depth` steps behind, the engine waits for it: no step is dropped.
Frames and snapshots are never changed after their step (frozen dataclasses, a new image per
frame), so the writer may read them while the engine goes on.

Errors keep their meaning. A file that fails (a full disk: `MissionRecorder.failed`) stops the
recording, not the mission: `failure` says where, and later steps are not written. Any other
error is raised on the engine's thread, at its next `record` or at `close`, as the same
exception.
"""

from __future__ import annotations

import queue
import threading
from types import TracebackType

from pipeline.engine import Snapshot
from pipeline.errors import GcsError
from pipeline.types import Frame
from replay.mcap_steps import StepRecorder


class StepWriter:
    """`record(frame, snap)` queues a step; the writer thread records them in order. `close()`
    (or leaving the `with` block) waits until every queued step is written."""

    def __init__(self, steps: StepRecorder, depth: int = 8) -> None:
        if depth < 1:
            raise ValueError(f"a step writer needs a depth of at least 1, got {depth}")
        self.steps = steps
        self.failure: str | None = None  # why the file stopped, at which frame time
        self._error: BaseException | None = None  # to raise on the engine's thread
        self._queue: queue.Queue[tuple[Frame, Snapshot] | None] = queue.Queue(depth)
        self._thread = threading.Thread(target=self._write, name="step-writer", daemon=True)
        self._thread.start()
        self._closed = False

    def record(self, frame: Frame, snap: Snapshot) -> None:
        """Queue one step (waiting while the queue is full). An error the writer met is raised
        here instead."""
        self._raise()
        self._queue.put((frame, snap))

    def close(self) -> None:
        """Write what is queued, stop the thread, and raise the writer's error if it met one."""
        self._stop()
        self._raise()

    def __enter__(self) -> StepWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:  # the queued steps are still written; the error under way is the one raised
            self._stop()

    def _stop(self) -> None:
        if not self._closed:
            self._closed = True
            self._queue.put(None)  # after the last step
            self._thread.join()

    def _raise(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def _write(self) -> None:
        """The writer thread: every step in order; after an error it only empties the queue,
        so the engine never waits on a writer that stopped."""
        stopped = False
        while (item := self._queue.get()) is not None:
            if stopped:
                continue
            frame, snap = item
            try:
                self.steps.record(frame, snap)
            except GcsError as exc:
                stopped = True
                if self.steps.recorder.failed is None:
                    self._error = exc
                else:  # the file keeps what it had; the mission goes on
                    self.failure = f"at {frame.timestamp:.1f} s: {exc}"
            except BaseException as exc:  # a bug: raised where the engine runs
                stopped = True
                self._error = exc
