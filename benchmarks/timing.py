"""Shared pieces of the benchmarks: the machine line, the figures of a list of times, the order of turns."""

from __future__ import annotations

import os
import platform

import numpy as np


def machine() -> str:
    """CPU, core count, Python and numpy versions, for the head of a report."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as info:
            cpu = next(line.split(":", 1)[1].strip() for line in info if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.python_implementation()} {platform.python_version()},"
        f" numpy {np.__version__}"
    )


def figures(seconds) -> dict[str, float]:
    """Median, p95, p99 and max of times given in s, in microseconds."""
    us = np.asarray(seconds) * 1e6
    return {
        "median": float(np.median(us)),
        "p95": float(np.percentile(us, 95)),
        "p99": float(np.percentile(us, 99)),
        "max": float(us.max()),
    }


def schedule(
    methods: list[str], paired: list[str], block: int, rng, own: str = "sns"
) -> tuple[list[str], dict[int, int]]:
    """The turns of one block, and for each turn of a ``paired`` method the index of its SNS turn (SNS being the
    method named ``own``).

    The methods take turns in a shuffled order. With ``block`` > 1, SNS has a turn right before or after each
    paired method's instead of one of its own (one of its own if none is paired): over its turns of 100
    problems the VM may change speed (it has two, about 1.7x apart, each lasting 10-250 ms), so two turns far
    apart in a block can run at different speeds. An SNS turn never comes first, nor right after another SNS
    turn (it would start warm), so SNS comes after its partner more often than before (about 4 times in 5
    with the twelve methods of vs_qp). With one call per turn (``block`` 1) every method's samples spread
    evenly over the speeds, and SNS keeps its single turn among the other methods, as the cold regime wants.
    """
    turns, partners = [], {}
    pairs = block > 1 and any(name in paired for name in methods)
    for name in rng.permutation(methods):
        if not pairs:
            turns.append(name)
        elif name in paired:
            before = bool(turns) and turns[-1] != own and bool(rng.integers(2))
            turns += [own, name] if before else [name, own]
            partners[len(turns) - 1 if before else len(turns) - 2] = len(turns) - 2 if before else len(turns) - 1
        elif name != own:
            turns.append(name)
    return turns, partners
