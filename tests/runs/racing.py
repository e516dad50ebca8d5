"""Processes released at the same moment: what the tests of concurrent launches share."""

from __future__ import annotations

import multiprocessing


def released_together(target, args: list[tuple], timeout: float = 120) -> list:
    """Start one forked process per entry of ``args``, each calling ``target(barrier, results, *its_args)``;
    the barrier releases them together. Returns what they put on ``results``, sorted. ``timeout`` only guards
    against a hang (a loaded machine stretches the start of a process many times over)."""
    context = multiprocessing.get_context("fork")
    barrier, results = context.Barrier(len(args)), context.Queue()
    procs = [context.Process(target=target, args=(barrier, results, *each)) for each in args]
    for proc in procs:
        proc.start()
    outcomes = sorted(results.get(timeout=timeout) for _ in procs)
    for proc in procs:
        proc.join()
    return outcomes
