"""Build of the optional C extensions: ``host.card._cparse`` (the card reader's
compiled line scan and sample parser) and ``host.sim._crigid`` (the batch
simulator's compiled integrator); everything else is in pyproject.toml.

``optional=True``: on a machine without a C compiler or the Python headers the
build of an extension fails with a warning and the package installs without
it; the reader then uses its numpy parsers and the batch its numpy engine (the
same results, slower). Rebuild after editing a C file: ``pip install -e .`` or
``python setup.py build_ext --inplace``.
"""

import sys

from setuptools import Extension, setup

_ARGS = [] if sys.platform == "win32" else ["-O3", "-std=c99"]
# the integrator repeats numpy's floating-point operations one by one: no contraction
# into fused multiply-adds (the default of GNU C where the target has them)
_FP = [] if sys.platform == "win32" else ["-ffp-contract=off", "-fno-fast-math"]

setup(
    ext_modules=[
        Extension(
            "host.card._cparse", ["host/card/_cparse.c"], optional=True, extra_compile_args=_ARGS
        ),
        Extension(
            "host.sim._crigid",
            ["host/sim/_crigid.c"],
            optional=True,
            extra_compile_args=_ARGS + _FP,
            libraries=[] if sys.platform == "win32" else ["m"],
        ),
    ]
)
