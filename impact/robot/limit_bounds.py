"""Limits given for a named robot (the Panda, the FR3) stay inside that robot's published limits.

A plan's v_max is the optimum of an LP whose constraints are the limits: with tighter limits the feasible set
only shrinks and v_max can only fall, with looser ones it can rise past what the robot allows (its controller
then stops it with a reflex, or it does not, and the speed was too high). So limits for a named robot may be
tighter than its own, never looser: a joint range inside its range, every maximum at most its maximum. A
limits file without a ``[cartesian]`` table takes the robot's own Cartesian limits (a file never drops a
limit). Before this check ``--robot fr3 --limits panda`` planned the FR3 with the Panda's 15 rad/s^2 on joint 1
(the FR3's is 10) and its joint 4 up to -0.0698 rad (the FR3's stops at -0.1518).
"""
from __future__ import annotations

from dataclasses import fields, replace

import numpy as np

from impact.errors import InputError
from impact.robot.limits import JOINT_KEYS, UNITS, JointLimits

_RELATIVE_SLACK = 1e-9  # a limit written with more digits than the published table is the same limit


def looser_limits(lim: JointLimits, own: JointLimits) -> list[str]:
    """Every limit of ``lim`` past the robot's own ``own`` (by joint order), as readable phrases."""
    out: list[str] = []
    for key in JOINT_KEYS:
        unit = UNITS[key]
        mine, theirs = np.asarray(getattr(lim, key)), np.asarray(getattr(own, key))
        slack = _RELATIVE_SLACK * np.maximum(1.0, np.abs(theirs))
        past = mine < theirs - slack if key == "q_min" else mine > theirs + slack
        for j in np.flatnonzero(past):
            word = "below" if key == "q_min" else "above"
            out.append(f"{key}[{j}] = {mine[j]:g} {unit} is {word} the robot's {theirs[j]:g} {unit} (joint {j + 1})")
    if lim.tau_rate_max > own.tau_rate_max * (1 + _RELATIVE_SLACK):
        out.append(f"tau_rate_max = {lim.tau_rate_max:g} N m/s is above the robot's {own.tau_rate_max:g} N m/s")
    if lim.cartesian is not None and own.cartesian is not None:
        for f in fields(own.cartesian):
            mine_c, theirs_c = getattr(lim.cartesian, f.name), getattr(own.cartesian, f.name)
            if mine_c > theirs_c * (1 + _RELATIVE_SLACK):
                out.append(f"cartesian.{f.name} = {mine_c:g} is above the robot's {theirs_c:g}")
    return out


def within_robot_limits(lim: JointLimits, own: JointLimits, robot: str, source: str) -> JointLimits:
    """``lim`` for the named ``robot`` checked against its own ``own`` limits (InputError listing every looser
    one), with the robot's Cartesian limits where ``lim`` has none."""
    if lim.n != own.n:
        raise InputError(f"{source}: {lim.n} joints, but the {robot} has {own.n}")
    looser = looser_limits(lim, own)
    if looser:
        shown = "; ".join(looser[:4]) + (f"; and {len(looser) - 4} more" if len(looser) > 4 else "")
        raise InputError(f"{source} allows more than the {robot} does: {shown}. A plan with it can exceed the "
                         f"robot's own limits; give limits at or inside the {robot}'s (its preset is "
                         f"'{own.name}')")
    if lim.cartesian is None and own.cartesian is not None:
        return replace(lim, cartesian=own.cartesian)
    return lim
