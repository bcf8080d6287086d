"""Sanity bounds shared by the command line and the files it reads (no imports: --help stays light).

A value past one of these is not a setting but a mistake (a unit slip, a typo, an attacker's input);
refused with the bound in the message rather than planned with.
"""
from __future__ import annotations

MAX_PAYLOAD_MASS = 20.0  # kg beyond the flange: the Panda and the FR3 carry 3 kg; 20 kg is no tool of theirs
