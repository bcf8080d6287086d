"""Sanity bounds shared by the command line and the files it reads (no imports: --help stays light).

A value past one of these is not a setting but a mistake (a unit slip, a typo, an attacker's input);
refused with the bound in the message rather than planned with.
"""
from __future__ import annotations

MAX_PENETRATION = 0.5  # m: no soft material under a robot tool deforms this far (the arm reaches 0.86 m); past
# it the penetration limit would bind nothing (a Franka stops from 2 m/s within about 0.2 m), so a depth in
# millimetres taken for metres would plan at the joint limits' speed alone, about three times too fast
MAX_PAYLOAD_MASS = 20.0  # kg beyond the flange: the Panda and the FR3 carry 3 kg; 20 kg is no tool of theirs
