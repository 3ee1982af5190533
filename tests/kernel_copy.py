"""A test copy of the C kernel, built from ``sns_pin/solver`` and called through ctypes.

The copy is built like the extension: ``_kernel.c`` and ``_kernel_x86_64_v3.c`` with the flags of
``setup.py`` (its ``extra_compile_args``, read from it; not Python's own ``CFLAGS``, which setuptools adds
and which touch no floating point), so that a test can reach what the extension does not expose: a build
with a test macro, one of the two builds by name, or a static helper through a probe.
"""

from __future__ import annotations

import ast
import ctypes
import shlex
import shutil
import subprocess
import sysconfig
from pathlib import Path

import numpy as np
import pytest

import sns_pin.solver
from sns_pin.solver.result import DEFAULT_OPTIONS

SOURCES = Path(sns_pin.solver.__file__).parent
COMPILER = shlex.split(sysconfig.get_config_var("CC") or "cc")
SETUP = Path(__file__).resolve().parents[1] / "setup.py"


def extension_flags() -> list[str]:
    """``extra_compile_args`` of the extension in ``setup.py``."""
    for node in ast.walk(ast.parse(SETUP.read_text())):
        if isinstance(node, ast.keyword) and node.arg == "extra_compile_args":
            return list(ast.literal_eval(node.value))
    raise LookupError(f"{SETUP}: no extra_compile_args")


class Report(ctypes.Structure):
    """``sns_report`` of ``_kernel.h``."""

    _fields_ = [
        *((name, ctypes.c_int64) for name in ("fault", "fault_argument", "fault_index", "status")),
        *((name, ctypes.c_int64) for name in ("iterations", "task_rank", "count")),
        *((name, ctypes.c_double) for name in ("scale", "max_violation", "task_residual")),
        ("limiting", ctypes.c_int64),
    ]


class Proof(ctypes.Structure):
    """``sns_proof`` of ``_kernel.h``: pointers to the caller's arrays, then t, limits and certified."""

    _fields_ = [
        *((name, ctypes.POINTER(ctypes.c_double)) for name in ("y", "v", "lam", "mu")),
        ("limiting", ctypes.POINTER(ctypes.c_int64)),
        ("t", ctypes.c_double),
        ("limits", ctypes.c_int64),
        ("certified", ctypes.c_int),
    ]


def built(directory: Path, *defines: str, sources: Path = SOURCES) -> ctypes.CDLL:
    """The kernel in ``sources`` built into ``directory`` with ``-D`` for each of ``defines``.

    Skips the calling test when there is no C compiler.
    """
    library = directory / f"kernel_{abs(hash((defines, str(sources))))}.so"  # ctypes keeps what it loaded
    return _compiled(library, [sources / name for name in ("_kernel.c", "_kernel_x86_64_v3.c")], defines, sources)


def probe_built(directory: Path, name: str, code: str, source: str = "_kernel.c") -> ctypes.CDLL:
    """``code`` (C that calls static functions of ``source``, which it includes) built as ``directory/name.so``.

    The kernel is included as a build of its own (``SNS_VARIANT``, functions suffixed ``_probe``), so that
    the probe reaches the helpers the extension does not export; ``_exact.c`` is included as it is. Skips
    when there is no C compiler.
    """
    path = directory / f"{name}.c"
    path.write_text(f'#define SNS_VARIANT\n#define SNS_NAME(name) name##_probe\n#include "{source}"\n{code}')
    return _compiled(directory / f"{name}.so", [path], (), SOURCES)


def _compiled(library: Path, files: list[Path], defines: tuple[str, ...], sources: Path) -> ctypes.CDLL:
    if shutil.which(COMPILER[0]) is None:
        pytest.skip(f"no C compiler ({COMPILER[0]}) to build the kernel's test copy")
    flags = [*extension_flags(), "-shared", "-fPIC", *(f"-D{define}" for define in defines)]
    command = [*COMPILER, *flags, "-I", str(sources), *map(str, files), "-o", str(library), "-lm"]
    subprocess.run(command, check=True)
    return ctypes.CDLL(str(library))


def solved(sns_solve, J, xdot, A, b_min, b_max, proof: dict | None = None) -> tuple[np.ndarray, np.ndarray, Report]:
    """``(dq, active, report)`` of the kernel function ``sns_solve`` (default tolerances).

    ``proof``: a dict to receive the kernel's proof (``certified``, ``y``, ``v``, ``t``, ``lam``, ``mu``,
    ``limiting``), which is then asked for; None: not asked.
    """
    J, xdot, A, b_min, b_max = (np.ascontiguousarray(x, dtype=np.float64) for x in (J, xdot, A, b_min, b_max))
    (m, n), c = J.shape, A.shape[0]
    dq, active, report = np.empty(n), np.zeros(max(c, 1), dtype=np.int64), Report()

    def pointer(array):  # read-only arrays too
        return array.ctypes.data_as(ctypes.POINTER(np.ctypeslib.as_ctypes_type(array.dtype)))

    asked = None
    if proof is not None:
        arrays = {"y": np.zeros(m), "v": np.zeros(max(c, 1)), "lam": np.zeros(m), "mu": np.zeros(max(c, 1))}
        limiting = np.zeros(max(c, 1), dtype=np.int64)
        asked = Proof(*(pointer(arrays[name]) for name in ("y", "v", "lam", "mu")), pointer(limiting), 0.0, 0, 0)
    sns_solve.restype = None
    sns_solve(
        *(pointer(x) for x in (J, xdot, A, b_min, b_max)),
        *(ctypes.c_int64(size) for size in (m, n, c)),
        *(
            ctypes.c_double(tol)
            for tol in (
                DEFAULT_OPTIONS.bound_tol,
                DEFAULT_OPTIONS.rank_tol,
                DEFAULT_OPTIONS.dependence_tol,
                DEFAULT_OPTIONS.damping,
            )
        ),
        pointer(dq),
        pointer(active),
        ctypes.byref(report),
        None if asked is None else ctypes.byref(asked),
    )
    if proof is not None:
        proof.update(arrays, v=arrays["v"][:c], mu=arrays["mu"][:c], t=asked.t, certified=bool(asked.certified))
        proof["limiting"] = limiting[: asked.limits]
    return dq, active[: report.count], report
