"""Build of the compiled planner core (impact/plan/_fastcore*.c, plain C, no dependency beyond Python's headers).

Everything else about the package is declared in pyproject.toml; ``pip install -e .`` compiles the core in place.
"""
import sys

from setuptools import Extension, setup

CORE = ["impact/plan/_fastcore.c", "impact/plan/_fastcore_prepare.c", "impact/plan/_fastcore_lp.c",
        "impact/plan/_fastcore_qp.c"]

# no fused multiply-adds: the core's AVX2 and baseline clones (FC_WIDE in _fastcore.h) then give the same bits
FLAGS = [] if sys.platform == "win32" else ["-ffp-contract=off"]

setup(ext_modules=[Extension("impact.plan._fastcore", CORE, depends=["impact/plan/_fastcore.h"],
                             extra_compile_args=FLAGS)])
