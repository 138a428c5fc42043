"""``host ingest --jobs N``: files read and flights measured in a pool of processes.

Two steps, each over a pool of ``N`` forked worker processes, with every
result taken in the order of the input, so the outcome is the serial one
(``host.ingest.ingest_files`` with ``jobs=1``) to the bit:

1. with several files, each worker reads and splits one file at a time
   (``host.ingest.prepare``); the parent takes the prepared files back in
   the order given, and the first file that fails (in that order, not in
   time) raises its ``IngestError``, as the serial path would;
2. the flights of all files, in chunks of up to ``CHUNK`` flights of one
   session, are measured by workers forked after step 1: they inherit the
   recordings (copy-on-write; nothing is sent but the chunk's numbers) and
   send back the FlightReleases.

Log messages of a worker (an estimator's warning) are kept with its result
and emitted by the parent in input order, so stderr is the serial run's too.

Ctrl-C: the workers ignore SIGINT (they are forked with it held off, see
``host.atomic.interrupts_deferred``); the parent gets the KeyboardInterrupt,
ends the workers and re-raises it, so the command prints its one line and
writes nothing. A worker that dies (killed, out of memory) is an
``IngestError`` naming the file; any other exception of a worker is re-raised
in the parent as it was raised.

The pool uses the ``fork`` start method (Linux): the workers must inherit
the loaded recordings; where ``fork`` is not available the work is done
serially in this process.
"""

from __future__ import annotations

import contextlib
import logging
import math
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from host.atomic import interrupts_deferred
from host.ingest import (
    PROGRESS_FLIGHTS,
    IngestError,
    IngestOptions,
    IngestResult,
    Prepared,
    finish,
    measure_segments,
    prepare,
)

#: most flights sent to a worker at once (a divisor of PROGRESS_FLIGHTS, so progress
#: messages come at the same counts as without --jobs)
CHUNK = PROGRESS_FLIGHTS
#: chunks per worker aimed at for a few flights (the load spread evenly)
CHUNKS_PER_WORKER = 4

#: what forked workers inherit: the prepared files and the options
_STATE: dict = {}


def cpu_jobs() -> int:
    """The processes ``--jobs 0`` means: the CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def can_fork() -> bool:
    return "fork" in multiprocessing.get_all_start_methods()


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _terminate(pool: ProcessPoolExecutor, now: bool) -> None:
    """Drop the pending work (an error or Ctrl-C); with ``now`` (Ctrl-C: the workers
    ignore SIGINT) also end the running workers at once.

    A worker ended while it writes its result leaves part of a message in the result
    pipe, and the pool's manager thread then waits in ``recv`` for the rest forever
    (seen: a fresh-clone CI run hung in ``shutdown``). So the workers are ended only
    when they must be, and after they are gone the parent's own copy of the pipe's
    writing end is closed: the manager's read then ends (end of file) and it shuts the
    pool down as broken instead of waiting."""
    if now:
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for proc in procs:
            with contextlib.suppress(OSError, ValueError, AttributeError):
                proc.terminate()
        for proc in procs:
            with contextlib.suppress(OSError, ValueError, AttributeError, AssertionError):
                proc.join(5.0)
        writer = getattr(getattr(pool, "_result_queue", None), "_writer", None)
        if writer is not None:
            with contextlib.suppress(OSError):
                writer.close()
    pool.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def _pool(jobs: int, state: dict) -> Iterator[Callable]:
    """A submit function over ``jobs`` forked workers that inherit ``state``."""
    _STATE.clear()
    _STATE.update(state)
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("fork"),
                               initializer=_ignore_sigint)

    def submit(fn, *args) -> Future:
        # the workers are forked at the first submit: Ctrl-C held off meanwhile
        with interrupts_deferred():
            return pool.submit(fn, *args)
    try:
        yield submit
    except BaseException as exc:
        _terminate(pool, now=isinstance(exc, KeyboardInterrupt))
        raise
    finally:
        pool.shutdown(wait=True)
        _STATE.clear()


def _result(fut: Future, path: str):
    try:
        return fut.result()
    except BrokenProcessPool:
        raise IngestError(f"{path}: a worker process ended abruptly (killed, or out of "
                          "memory?)") from None


class _Records(logging.Handler):
    """Keeps a worker's log records (made picklable) for the parent to emit in order."""

    def __init__(self) -> None:
        super().__init__()
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.exc_info:
            record.exc_text = logging.Formatter().formatException(record.exc_info)
        record.msg, record.args, record.exc_info = record.getMessage(), None, None
        self.records.append(record)


def _logged(fn, *args) -> tuple:
    """``fn(*args)`` and the log records it made (instead of the worker writing them to
    stderr at its own moment: the parent emits them in input order, as one process would)."""
    root = logging.getLogger()
    keep = _Records()
    old = root.handlers[:]
    root.handlers = [keep]
    try:
        return fn(*args), keep.records
    finally:
        root.handlers = old


def _replay(records: list) -> None:
    for rec in records:
        logging.getLogger(rec.name).handle(rec)


def _prepare(path: str) -> Prepared:
    return prepare(path, _STATE["opts"])


def _prepare_task(path: str) -> tuple:
    return _logged(_prepare, path)


def _measure(fi: int, ri: int, k0: int, k1: int) -> list:
    prep = _STATE["preps"][fi]
    return measure_segments(prep.recordings[ri], prep.segments[ri][k0:k1], _STATE["opts"],
                            prep.time_sigma_rel)


def _measure_task(fi: int, ri: int, k0: int, k1: int) -> tuple:
    return _logged(_measure, fi, ri, k0, k1)


def _chunk(n_flights: int, jobs: int) -> int:
    """Flights per task: the largest divisor of CHUNK that gives every worker about
    CHUNKS_PER_WORKER tasks."""
    want = max(1, math.ceil(n_flights / (jobs * CHUNKS_PER_WORKER)))
    return max(d for d in range(1, CHUNK + 1) if CHUNK % d == 0 and d <= want)


def measure_pooled(preps: list[Prepared], opts: IngestOptions, jobs: int,
                   say: Callable[[str], None], prefix: bool = False) -> list:
    """Every flight of ``preps`` measured in ``jobs`` processes: per file, per session,
    the FlightReleases in order (as ``host.ingest.measure_segments``). ``prefix``: the
    progress messages name the file."""
    n = sum(len(s) for p in preps for s in p.segments)
    size = _chunk(n, jobs)
    tasks = [(fi, ri, k, min(k + size, len(segs)))
             for fi, p in enumerate(preps) for ri, segs in enumerate(p.segments)
             for k in range(0, len(segs), size)]
    out: list = [[[] for _ in p.segments] for p in preps]
    if not can_fork() or len(tasks) <= 1:
        for fi, ri, k0, k1 in tasks:
            p = preps[fi]
            out[fi][ri] += measure_segments(p.recordings[ri], p.segments[ri][k0:k1], opts,
                                            p.time_sigma_rel)
        _say_sessions(preps, say, prefix)
        return out
    with _pool(min(jobs, len(tasks)), {"preps": preps, "opts": opts}) as submit:
        futs = [submit(_measure_task, *t) for t in tasks]
        for (fi, ri, _k0, _k1), fut in zip(tasks, futs, strict=True):
            p = preps[fi]
            done = out[fi][ri]
            releases, records = _result(fut, p.path)
            _replay(records)
            done += releases
            segs = p.segments[ri]
            lead = f"{p.path}: " if prefix else ""
            session = p.recordings[ri].session
            if len(done) % PROGRESS_FLIGHTS == 0 and done:
                say(f"{lead}session {session}: {len(done)}/{len(segs)} flights measured")
            if len(done) == len(segs):
                say(f"{lead}session {session}: {len(segs)} flight(s)")
    _say_empty_sessions(preps, say, prefix)
    return out


def _say_sessions(preps: list[Prepared], say: Callable[[str], None], prefix: bool) -> None:
    for p in preps:
        for rec, segs in zip(p.recordings, p.segments, strict=True):
            say(f"{p.path + ': ' if prefix else ''}session {rec.session}: {len(segs)} flight(s)")


def _say_empty_sessions(preps: list[Prepared], say: Callable[[str], None],
                        prefix: bool) -> None:
    for p in preps:
        for rec, segs in zip(p.recordings, p.segments, strict=True):
            if not segs:
                say(f"{p.path + ': ' if prefix else ''}session {rec.session}: 0 flight(s)")


def ingest_pooled(paths: list[str], opts: IngestOptions, jobs: int,
                  progress: Callable[[str], None] | None = None) -> list[IngestResult]:
    """``host.ingest.ingest`` of each of ``paths`` (two or more) in ``jobs`` processes;
    the results in the order given."""
    say = progress or (lambda _msg: None)
    if not can_fork():
        from host.ingest import _prefixed, ingest
        return [ingest(p, opts, _prefixed(progress, p)) for p in paths]
    preps = []
    with _pool(min(jobs, len(paths)), {"opts": opts}) as submit:
        futs = [submit(_prepare_task, p) for p in paths]
        for path, fut in zip(paths, futs, strict=True):
            prep, records = _result(fut, path)
            _replay(records)
            say(f"{path}: read {sum(r.n for r in prep.recordings)} samples in "
                f"{len(prep.recordings)} session(s)")
            preps.append(prep)
    releases = measure_pooled(preps, opts, jobs, say, prefix=True)
    return [finish(p, r, opts) for p, r in zip(preps, releases, strict=True)]
