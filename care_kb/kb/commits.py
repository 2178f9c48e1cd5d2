"""KB transactions beside the control loop: validated on a shadow copy, committed on time.

A completed activity's transaction (its PDDL effects and what the world then shows) is
validated against the SHACL shapes, about 10 ms of pyshacl: more than a 100 Hz period. So the
loop hands each transaction to :class:`BackgroundCommits` and goes on.

- A worker thread keeps a **shadow** KB: a copy of the live one, made when the writer is (with
  what validating needs on first use, ~0.6 s once per process: at start-up, not mid-run). It
  runs each job in a transaction on the shadow, validation included, and records the net change.
- The loop **replays** that change on the live KB, unvalidated (it was validated on the same
  state), at the first step whose simulated time is at least :attr:`BackgroundCommits.latency`
  after the job was dispatched; only if the worker has not finished by then does the step wait.
  A rejected job changes neither KB (the shadow rolled back) and is reported.
- The live KB is changed only by replays, in dispatch order, so both copies go through the same
  states; one job is in flight at a time and the next one's snapshot of the world is taken when
  it is dispatched, after the previous commit (:meth:`BackgroundCommits.submit`). Any other
  transaction on the live KB (a user's update) first waits for what is in flight (a barrier)
  and is then mirrored into the shadow.

What a later step sees is consistent: the KB as it was, until the step the change commits;
never a half-applied or unvalidated change. A controller that acts on a pending change's facts
waits for it (the engagement engages nothing while a completion is pending). Commits fall at
the same simulated times however fast the machine is, so a scripted run is reproducible: on a
real-time loop the worker runs while the loop sleeps and nothing waits; a run faster than the
clock waits at the commit instead. The worker holds the GIL in slices: the interpreter's switch
interval is lowered to :data:`SWITCH_INTERVAL` while it exists, so that a waking loop gets the
GIL back within it.
"""

from __future__ import annotations

import sys
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from care_kb.errors import UserError
from care_kb.kb.events import Change
from care_kb.kb.knowledge_base import KnowledgeBase

Job = Callable[[KnowledgeBase], None]
"""Writes a change into the KB it is given (the shadow), inside the transaction opened for it."""
Prepared = tuple[Job, bool, Any]
"""What a request's ``prepare`` gives at dispatch: the job, whether to validate it, and a tag
the :class:`Outcome` carries back (e.g. the observation the job writes)."""

SWITCH_INTERVAL = 0.0005
"""Seconds a thread may hold the GIL while another waits for it, while a worker exists (the
interpreter's default is 5 ms: a step could wait that long for the worker's slice)."""


@dataclass(frozen=True)
class Outcome:
    """A dispatched job's end: the change committed to the live KB, or why it was refused."""

    kind: str
    change: Change
    tag: Any = None
    error: UserError | None = None

    @property
    def committed(self) -> bool:
        return self.error is None


@dataclass
class _Request:
    kind: str
    prepare: Callable[[], Prepared]


@dataclass
class _InFlight:
    kind: str
    due: float
    tag: Any
    future: Future[tuple[Change, UserError | None]]


class BackgroundCommits:
    """The live KB's transactions from a control loop, validated by a worker thread."""

    def __init__(self, kb: KnowledgeBase, latency: float = 0.05) -> None:
        self.kb = kb
        self.latency = latency
        self._pool: ThreadPoolExecutor | None = None
        self._captured: list[Change] = []
        self._shadow = KnowledgeBase(kb.world_graph())
        self._shadow.prepare_validation()
        self._shadow.subscribe(self._captured.append)
        self._queue: deque[_Request] = deque()
        self._in_flight: _InFlight | None = None
        self._replaying = False
        self._done: list[Outcome] = []
        self._switch_interval = sys.getswitchinterval()
        kb.subscribe(self._mirror)
        kb.set_barrier(self._barrier)

    # ------------------------------------------------------------------ the loop's side
    def submit(self, kind: str, prepare: Callable[[], Prepared]) -> None:
        """Queue a transaction. ``prepare`` runs on the loop when the job is dispatched — after
        every earlier job has committed, so its snapshot of the world (poses, observed facts)
        is taken against the KB as they left it (:data:`Prepared`)."""
        self._queue.append(_Request(kind, prepare))

    def pending(self, kind: str | None = None) -> bool:
        """Whether a job (of ``kind``) is queued or in flight: its change is not in the KB yet."""
        if self._in_flight is not None and kind in (None, self._in_flight.kind):
            return True
        return any(kind in (None, r.kind) for r in self._queue)

    def pump(self, now: float) -> list[Outcome]:
        """One step: commit the job in flight if it is due (waiting for the worker if it has
        not finished), then dispatch the next queued one; the jobs that ended since the last
        pump (a :meth:`flush` between them included)."""
        if self._in_flight is not None and now >= self._in_flight.due:
            self._commit(self._in_flight)
        if self._in_flight is None and self._queue:
            self._dispatch(self._queue.popleft(), now)
        done, self._done = self._done, []
        return done

    def flush(self) -> None:
        """Commit everything queued or in flight now, in order (the next :meth:`pump` returns
        their outcomes)."""
        while self._in_flight is not None or self._queue:
            if self._in_flight is not None:
                self._commit(self._in_flight)
            if self._queue:
                self._dispatch(self._queue.popleft(), float("-inf"))

    def close(self) -> None:
        """Commit what is pending, stop the worker and detach from the KB."""
        try:
            self.flush()
        finally:
            if self._pool is not None:
                self._pool.shutdown(wait=True)
                self._pool = None
                sys.setswitchinterval(self._switch_interval)
            self.kb.unsubscribe(self._mirror)
            self.kb.set_barrier(None)

    # ---------------------------------------------------------------------- internals
    def _worker(self) -> ThreadPoolExecutor:
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="kb-commits")
            sys.setswitchinterval(min(self._switch_interval, SWITCH_INTERVAL))
        return self._pool

    def _dispatch(self, request: _Request, now: float) -> None:
        job, validate, tag = request.prepare()
        future = self._worker().submit(self._run, job, validate)
        self._in_flight = _InFlight(request.kind, now + self.latency, tag, future)

    def _commit(self, flight: _InFlight) -> None:
        self._in_flight = None
        change, error = flight.future.result()
        if error is None and change:
            with self._replay(), self.kb.transaction(validate=False) as graph:
                for triple in change.removed:
                    graph.remove(triple)
                for triple in change.added:
                    graph.add(triple)
        self._done.append(Outcome(flight.kind, change, flight.tag, error))

    @contextmanager
    def _replay(self) -> Iterator[None]:
        self._replaying = True
        try:
            yield
        finally:
            self._replaying = False

    def _barrier(self) -> None:
        """Before any other transaction on the live KB: let what is in flight commit first."""
        if not self._replaying:
            self.flush()

    def _mirror(self, change: Change) -> None:
        """A change to the live KB that did not come from the shadow goes into it too."""
        if not self._replaying:
            self._worker().submit(self._apply_raw, change)

    # ----------------------------------------------------------------- the worker's side
    def _run(self, job: Job, validate: bool) -> tuple[Change, UserError | None]:
        shadow = self._shadow
        self._captured.clear()
        try:
            with shadow.transaction(validate=validate):
                job(shadow)
        except UserError as error:  # ValidationError among them: the shadow rolled back
            return Change(), error
        return (self._captured[-1] if self._captured else Change()), None

    def _apply_raw(self, change: Change) -> None:
        with self._shadow.transaction(validate=False) as graph:
            for triple in change.removed:
                graph.remove(triple)
            for triple in change.added:
                graph.add(triple)


def describe(outcome: Outcome) -> dict[str, Any]:
    """A refused job as a step event."""
    return {"kind": "kb_rejected", "job": outcome.kind, "reason": str(outcome.error)}
