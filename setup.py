"""Build of the compiled planner core (impact/plan/_fastcore.c, plain C, no dependency beyond Python's headers).

Everything else about the package is declared in pyproject.toml; ``pip install -e .`` compiles the core in place.
"""
from setuptools import Extension, setup

setup(ext_modules=[Extension("impact.plan._fastcore", ["impact/plan/_fastcore.c"])])
