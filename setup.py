"""Build of the optional C extension ``host.card._cparse`` (the card reader's
compiled line scan and sample parser); everything else is in pyproject.toml.

``optional=True``: on a machine without a C compiler or the Python headers the
build of the extension fails with a warning and the package installs without
it; the reader then uses its numpy parsers (the same results, slower).
Rebuild after editing the C file: ``pip install -e .`` or
``python setup.py build_ext --inplace``.
"""

import sys

from setuptools import Extension, setup

_ARGS = [] if sys.platform == "win32" else ["-O3", "-std=c99"]

setup(
    ext_modules=[
        Extension(
            "host.card._cparse", ["host/card/_cparse.c"], optional=True, extra_compile_args=_ARGS
        )
    ]
)
