"""impact: robot-safe impacts with soft contacts (Dehio & Kheddar, ICRA 2021).

Subpackages: ``identify`` (learn stiffness and damping from logs), ``plan``
(contact-space limits and the penetration MPC), ``tables`` (precomputed safe
velocities and their runtime reader), ``cli`` (the ``impact`` command).
Shared pieces: ``robot`` (model, limits, IK), ``sim`` (simulator), ``logs``
(log writers), ``material`` (material files), ``errors``.
"""
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("impact")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"
