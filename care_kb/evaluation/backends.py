"""Where a study's trials run: worker processes on this machine, or tasks on a Ray cluster.

    care-kb eval ... --backend local [--workers N]      # a spawn pool (the default)
    care-kb eval ... --backend ray [--address ADDR]     # Ray: its local mode, or a cluster

Both run a function over trial specs and hand each result to ``collect`` as it arrives, so
the journal (:mod:`.journal`) records it at once and progress is reported. A trial is a pure
function of its spec (seeded), so the two backends give the same results, trial for trial.

On Ray each trial is one task with ``max_retries``: a worker process that dies (a crash, an
out-of-memory kill) or a node that is lost has its trial run again elsewhere; a trial that
raises is not retried (it is a bug, reported with the study). Each spec's result is collected
once — a retried task returns one result, and a result for a key already collected is
dropped — so no trial is lost or counted twice. Without ``--address`` Ray starts on this
machine with ``workers`` CPUs and stops with the study; with one it joins that cluster.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import signal
import threading
from collections.abc import Callable, Hashable, Iterator, Sequence
from typing import Any

from care_kb.errors import UserError

BACKENDS = ("local", "ray")
RAY_RETRIES = 3
"""Times Ray runs a trial again after its worker or node was lost."""


def run_local(items: Sequence[Any], fn: Callable[[Any], Any], collect: Callable[[Any], None],
              workers: int) -> None:
    """``fn`` over ``items`` in ``workers`` spawned processes (in this one if 1), in any order."""
    if workers <= 1:
        for item in items:
            collect(fn(item))
        return
    ctx = multiprocessing.get_context("spawn")
    with exit_on_sigterm(), ctx.Pool(workers) as pool:
        for out in pool.imap_unordered(fn, items, chunksize=1):
            collect(out)


def run_ray(items: Sequence[Any], fn: Callable[[Any], Any], collect: Callable[[Any], None],
            key: Callable[[Any], Hashable], lost: Callable[[Any, str], Any],
            address: str | None = None, cpus: int = 2) -> None:
    """``fn`` over ``items`` as Ray tasks (retried when their worker or node is lost); each
    item's result collected once, ``lost(item, why)`` standing in for one Ray gave up on."""
    try:
        import ray
    except ModuleNotFoundError:
        raise UserError("--backend ray needs Ray: pip install 'care-kb[cluster]'") from None
    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address, num_cpus=None if address else cpus, include_dashboard=False,
                     log_to_driver=False, logging_level=logging.ERROR, configure_logging=False)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise UserError(f"--address {address}: cannot join the Ray cluster ({exc})") from None
    try:
        task = ray.remote(max_retries=RAY_RETRIES, retry_exceptions=False, num_cpus=1)(fn)
        pending = {task.remote(item): item for item in items}
        seen: set[Hashable] = set()
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                item = pending.pop(ref)
                try:
                    out = ray.get(ref)
                except ray.exceptions.RayError as exc:  # retries spent: the worker kept dying
                    out = lost(item, f"lost on Ray after {RAY_RETRIES} retries: {type(exc).__name__}")
                if key(item) not in seen:
                    seen.add(key(item))
                    collect(out)
    finally:
        if started:
            ray.shutdown()


@contextlib.contextmanager
def exit_on_sigterm() -> Iterator[None]:
    """While the workers run, SIGTERM raises SystemExit: its default action ends this process
    without unwinding, so the pool's ``with`` never terminated the spawned workers and they ran
    on. Only in the main thread, and only over the default action (a caller's own handler
    stays)."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL):
        yield
        return

    def stop(signum: int, _frame: object) -> None:
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
