"""Build of the optional C entry ``sns_pin.solver._entry`` (everything else is in pyproject.toml).

``optional=True``: without a C compiler or the Python headers the install
still succeeds, and ``sns_pin.solve`` calls the kernel through numba's
dispatcher instead (same answers, about 2-3 us more per call).
"""

import numpy
from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "sns_pin.solver._entry",
            ["sns_pin/solver/_entry.c"],
            include_dirs=[numpy.get_include()],
            extra_compile_args=["-O2"],
            optional=True,
        )
    ]
)
