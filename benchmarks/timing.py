"""Shared pieces of the benchmarks: the machine line and the figures of a list of times."""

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
