"""IdentifyOptions (the Python API of `impact identify`) refuses NaN, infinite and out-of-range numbers by name.

The CLI checks its flags (tests/test_cli_numbers.py); a script builds the options itself, and a NaN compares
false with every bound: ``IdentifyOptions(clock_offset=nan)`` used to reach the fit.
"""
from __future__ import annotations

import math

import pytest

from impact.errors import InputError
from impact.identify.kinds import ForceSign, Method, NormalFrom, PoseFrames, TimeChoice
from impact.identify.options import MAX_CLOCK_OFFSET_S, IdentifyOptions

NAN, INF = math.nan, math.inf


@pytest.mark.parametrize(("field", "value"), [
    ("threshold", NAN), ("threshold", -0.1), ("regularization", INF), ("regularization", -1e-9),
    ("max_penetration", NAN), ("max_penetration", -0.01), ("max_bad_fraction", 1.5), ("max_bad_fraction", NAN),
    ("clock_offset", NAN), ("clock_offset", INF), ("clock_offset", -2 * MAX_CLOCK_OFFSET_S),
    ("max_latency", NAN), ("max_latency", 1.01), ("max_latency", -0.001), ("min_samples", 2), ("min_samples", 3.5),
    ("normal", (NAN, 0.0, -1.0)), ("normal", (0.0, 0.0, 0.0)), ("force_bias", (0.0, INF, 0.0)),
    ("depth_range", (0.004, 0.001)), ("depth_range", (-0.001, 0.004)), ("depth_range", (0.0, NAN)),
])
def test_a_bad_number_is_refused_by_name(field, value):
    with pytest.raises(InputError, match=field):
        IdentifyOptions(**{field: value})


def test_the_defaults_and_the_edges_are_accepted():
    IdentifyOptions()
    IdentifyOptions(threshold=0.0, regularization=0.0, max_penetration=0.0, max_bad_fraction=1.0, min_samples=3,
                    clock_offset=MAX_CLOCK_OFFSET_S, max_latency=1.0, normal=(0.0, 0.0, -1.0),
                    force_bias=(0.1, -0.1, 0.2), depth_range=(0.0, 0.004))


@pytest.mark.parametrize(("field", "spelled", "member"), [
    ("force_sign", "on-robot", ForceSign.ON_ROBOT), ("force_sign", "on-material", ForceSign.ON_MATERIAL),
    ("time", "log", TimeChoice.LOG), ("normal_from", "motion", NormalFrom.MOTION),
    ("pose_frames", "swapped", PoseFrames.SWAPPED), ("method", "torques", Method.TORQUES), ("method", "auto", None),
])
def test_a_mode_spelled_as_its_flag_is_held_as_the_enum(field, spelled, member):
    held = getattr(IdentifyOptions(**{field: spelled}), field)
    assert held is member
    assert getattr(IdentifyOptions(**{field: member}), field) is member


@pytest.mark.parametrize(("field", "value"), [
    ("force_sign", "on_robot"), ("force_sign", 1), ("time", "stamp"), ("normal_from", "z"),
    ("pose_frames", "as-labeled"), ("method", "model"),
])
def test_an_unknown_mode_is_refused_with_the_choices(field, value):
    with pytest.raises(InputError, match=f"{field} = .*choose one of"):
        IdentifyOptions(**{field: value})
