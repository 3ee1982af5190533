"""Build of the C extensions (everything else is in pyproject.toml): the SNS kernel, the exact solve
(``_exact.c``) and their entry, ``sns_pin.solver._entry``, and a control step's assembly,
``sns_pin.constraints._assembly``.

``optional=True``: without a C compiler or the Python headers the install
still succeeds, and ``sns_pin.solve`` runs the numpy reference instead (same
answers, slower), as does the assembly; ``sns-pin check`` says which one runs.
``-ffp-contract=off``: no fused multiply-adds, so the rounding (and the
agreement with the reference) does not depend on the compiler's choices.
``-fno-trapping-math``: the kernel reads no floating-point exception flag, so
GCC may turn its per-row comparisons into vector selects (same values).
``_kernel_x86_64_v3.c`` builds the kernel a second time for x86-64-v3 (AVX2;
GCC 12 or newer on x86-64, else it is empty), which runs on CPUs that have it.
"""

import numpy
from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "sns_pin.solver._entry",
            [
                "sns_pin/solver/_entry.c",
                "sns_pin/solver/_kernel.c",
                "sns_pin/solver/_kernel_x86_64_v3.c",
                "sns_pin/solver/_exact.c",
                "sns_pin/solver/_stack.c",
            ],
            depends=[
                "sns_pin/solver/_kernel.h",
                "sns_pin/solver/_exact.h",
                "sns_pin/solver/_dense.h",
                "sns_pin/solver/_stack.h",
            ],
            include_dirs=[numpy.get_include()],
            extra_compile_args=["-O3", "-ffp-contract=off", "-fno-trapping-math"],
            optional=True,
        ),
        Extension(
            "sns_pin.constraints._assembly",
            ["sns_pin/constraints/_assembly.c"],
            include_dirs=[numpy.get_include()],
            extra_compile_args=["-O3", "-ffp-contract=off"],
            optional=True,
        ),
    ]
)
