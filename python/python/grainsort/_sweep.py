"""grainsort.sweep: a parameter study on grainsort's own threads or on any concurrent.futures.Executor."""

import concurrent.futures
import contextlib
import operator
import os
from typing import Any, Callable, Dict, Iterator, List, Optional, Union

from grainsort import _grainsort

#: Without ``chunksize``, an executor's sweep is cut into about this many tasks: enough for the
#: workers of a laptop or a small cluster to share the load, few enough that a task's own cost
#: (pickling, scheduling: about 0.4 ms of CPU in a ProcessPoolExecutor, 5 ms in Dask) stays small
#: beside its scenes (docs/benchmarks/sweep.md, "Python executors").
TASKS = 100


def sweep(
    sweep: Union[Dict[str, Any], str, "os.PathLike[str]"],
    *,
    jobs: Optional[int] = None,
    overrides: Optional[Dict[str, Any]] = None,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    retry_failed: bool = False,
    executor: Optional[concurrent.futures.Executor] = None,
    chunksize: Optional[int] = None,
    progress: Optional[Callable[[int, int], Any]] = None,
) -> List[Dict[str, Any]]:
    """Run every scene of a parameter sweep and return one dict per scene, in product order.

    ``sweep`` is a dict ``{"base": {...scene...}, "axes": {"slope_deg": [20.0, 25.0], ...}}`` or
    the path of a sweep TOML file; ``overrides`` (dotted keys, as for :func:`grainsort.simulate`)
    apply to the base scene, so an axis over the same key still varies it. The dicts are the
    lines of the command line's ``results.jsonl``, in the order of the product (the first axis
    varies slowest). A scene whose integrator failed has ``status`` "solver-failure" and its
    ``failure``, one found not computable "not-computable"; the others still run. The sweep is
    checked whole before any scene runs: a bad axis or scene raises SceneError.

    With ``out``, a directory, the sweep is the command line's ``grainsort sweep --out DIR``: each
    scene's files go into ``DIR/runs/NAME/`` and its record into ``DIR/results.jsonl`` as it
    finishes; scenes whose record is already there (from an earlier call, or from the command
    line) are not run again, a failed one only with ``retry_failed=True``; the list returned holds
    every record of the sweep's scenes in the directory. An interrupted call keeps what it wrote, and
    the next one resumes. A directory in use by another sweep, or damaged, raises OSError. No plots
    are drawn (``grainsort plot DIR`` draws them).

    Where the scenes run:

    - by default, on ``jobs`` threads of this process (default: one per core), with the GIL
      released; Ctrl-C stops the sweep within about 0.1 s.
    - with ``executor``, any :class:`concurrent.futures.Executor`: a
      :class:`~concurrent.futures.ProcessPoolExecutor`, Dask's ``Client.get_executor()``,
      ``mpi4py.futures.MPIPoolExecutor``. Each task runs ``chunksize`` scenes one after the other
      (default: the sweep cut into about 100 tasks) and the records come back to this process
      as the tasks complete; the result is the same list as with ``jobs`` (only ``wall_seconds``
      and ``finished`` differ). ``progress(done, total)`` is called with the number of scenes
      done, at the start and after each task. Ctrl-C (or any exception) cancels the tasks not yet
      started and raises; tasks already running end on their own (a ProcessPoolExecutor's
      workers get the same Ctrl-C from the terminal and stop within 0.1 s). The executor is the
      caller's: it is not shut down.

    ``jobs`` is for the threads of the default; with an executor, its workers decide.
    """
    if executor is None:
        if chunksize is not None or progress is not None:
            raise ValueError("chunksize and progress are for a sweep on an executor: give executor= too")
        return _grainsort.sweep(sweep, jobs=jobs, overrides=overrides, out=out, retry_failed=retry_failed)
    if out is not None or retry_failed:
        raise ValueError("out and retry_failed are for a sweep on grainsort's own threads: leave executor out")
    if jobs is not None:
        raise ValueError("jobs is the number of grainsort's own threads: with an executor, its workers decide")
    if not callable(getattr(executor, "submit", None)):
        raise TypeError(f"executor must be a concurrent.futures.Executor (with submit), not {type(executor).__name__}")
    if chunksize is not None:
        try:
            size = None if isinstance(chunksize, bool) else operator.index(chunksize)  # NumPy integers too
        except TypeError:
            size = None
        if size is None or size < 1:
            raise ValueError(f"chunksize = {chunksize!r}: give an integer of at least 1, or None")
        chunksize = size
    chunks, total = _grainsort._sweep_chunks(sweep, chunksize=chunksize, tasks=TASKS, overrides=overrides)
    records: List[Dict[str, Any]] = []
    if progress is not None:
        progress(0, total)
    with contextlib.closing(completed(executor, chunks)) as tasks:
        for done in tasks:
            records.extend(done)
            if progress is not None:
                progress(len(records), total)
    records.sort(key=lambda r: r["index"])
    return records


def completed(executor: concurrent.futures.Executor, chunks: List[str]) -> Iterator[List[Dict[str, Any]]]:
    """Submits one task per chunk and yields each task's records as it completes.

    On any exception here (KeyboardInterrupt included) or in a task, the tasks not yet started
    are cancelled before it propagates.
    """
    futures = []
    try:
        for chunk in chunks:
            futures.append(executor.submit(run_chunk, chunk))
        for future in concurrent.futures.as_completed(futures):
            yield future.result()
    finally:
        for future in futures:
            future.cancel()


def run_chunk(chunk: str) -> List[Dict[str, Any]]:
    """The records of one chunk of a sweep; what an executor's worker runs."""
    return _grainsort._sweep_chunk(chunk)
