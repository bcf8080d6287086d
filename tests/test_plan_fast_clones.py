"""The compiled core's AVX2 and baseline clones (FC_WIDE in impact/plan/_fastcore.h) give the same bits.

The installed core picks its AVX2 clone where the CPU has it. Here a second copy of the core is compiled with
the clones switched off (-DFC_NO_CLONES: the baseline x86-64 code only, with the same flags as setup.py), and
both run the 200-case correctness set into separate buffers: every output (limits, polygon, rows, LP vertex and
multipliers, binding sums, QP plan and trajectory) must be identical bit for bit, the timing slots aside.
"""
from __future__ import annotations

import importlib.util
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from impact.plan import PlanOptions, fast
from test_plan_lp import N_CASES, random_cases

CORE = Path(fast.__file__).resolve().parent
SOURCES = ["_fastcore.c", "_fastcore_prepare.c", "_fastcore_lp.c", "_fastcore_qp.c"]
TIMING_SLOTS = (9, 10, 11)  # S_T_PREPARE, S_T_LP, S_T_QP of _fastcore.h


def _load(path: Path):
    spec = importlib.util.spec_from_file_location("_fastcore", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def plain_core(tmp_path_factory):
    if sys.platform != "linux":
        pytest.fail("the clones exist on glibc Linux only; run this test there")
    out = tmp_path_factory.mktemp("core") / ("_fastcore" + sysconfig.get_config_var("EXT_SUFFIX"))
    cc = (sysconfig.get_config_var("CC") or "cc").split()
    flags = (sysconfig.get_config_var("CFLAGS") or "").split()
    cmd = [*cc, "-shared", "-fPIC", *flags, "-ffp-contract=off", "-DFC_NO_CLONES",
           f"-I{sysconfig.get_paths()['include']}", *[str(CORE / s) for s in SOURCES], "-o", str(out), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return _load(out)


def test_the_avx2_and_baseline_clones_give_the_same_bits(robot, plain_core):
    from impact.plan import _fastcore as installed  # type: ignore[attr-defined]  # a compiled extension

    options = PlanOptions(core="fast")
    paths = [fast.FastPath(robot, options), fast.FastPath(robot, options)]
    compared = 0
    for q, normal, mat, f_max, _terms, _ref in random_cases(robot, N_CASES):
        if f_max is not None:
            continue
        pin.computeAllTerms(robot.model, robot.data, q, np.zeros(robot.nq))
        pin.updateFramePlacements(robot.model, robot.data)
        J6 = np.array(pin.getFrameJacobian(robot.model, robot.data, robot.tool_id, pin.LOCAL_WORLD_ALIGNED))
        M, nle = np.array(robot.data.M), np.array(robot.data.nle)
        rcs = []
        for core, p in zip((installed, plain_core), paths):
            num = p._num.copy()
            num[0], num[1], num[2] = mat.stiffness, mat.damping, mat.max_penetration
            p._out[:] = 0.0
            p._codes[:] = 0
            rcs.append(core.solve(q, normal, J6, M, nle, p._lims, num, p._secondary, options.horizon, p._out,
                                  p._codes, p._work))
        assert rcs[0] == rcs[1]
        a, b = paths[0]._out.copy(), paths[1]._out.copy()
        for s in TIMING_SLOTS:
            a[s] = b[s] = 0.0
        assert a.tobytes() == b.tobytes()
        assert paths[0]._codes.tobytes() == paths[1]._codes.tobytes()
        compared += rcs[0] > 0
    assert compared >= 150, compared
