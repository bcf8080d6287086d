"""The contact-space acceleration/force polygon (paper eqs. 12-13).

At a configuration the joint limits allow a convex set of pairs ``x = (zdd, f)``:
over ``(qdd, f, zdd)`` with ``N qdd = qdd0``, ``J qdd - zdd = -Jdot qd``,
``|qdd| <= qdd_max``, ``tau_min <= M qdd + h + J^T f <= tau_max``, ``0 <= f (<= f_max)``,
projected on the ``(zdd, f)`` plane. Two constructions, which tests compare:

* :func:`bretl_lall` (:mod:`.projection`) — the iterative projection of Bretl & Lall (2008):
  repeated LPs (:class:`Eq12Support`, :mod:`.support`) in directions normal to the edges of an
  inner approximation, until the area between the inner polygon and the outer one (the
  supporting lines found so far) is below a tolerance, measured on axes scaled by the
  polygon's own extent (so m/s^2 and N weigh the same);
* :func:`direct_polygon` (:mod:`.clip`) — the equalities give ``qdd = qdd0 + pinv(J) (zdd - Jdot qd)``
  exactly, so every joint row is a half-plane in ``(zdd, f)`` (:func:`joint_rows`, :mod:`.rows`);
  the polygon is their intersection: a box clipped by the rows (a second exact construction,
  by pairwise crossings, is :func:`polygon_by_crossings` in :mod:`.crossings`).

Both return a :class:`Polygon` (:mod:`.shape`): counter-clockwise vertices and half-planes ``P x <= p``.
The Bretl-Lall result is an inner approximation (never larger than the truth).
"""
from impact.plan.polygon.clip import direct_polygon
from impact.plan.polygon.crossings import polygon_by_crossings
from impact.plan.polygon.projection import Support, bretl_lall
from impact.plan.polygon.rows import joint_rows
from impact.plan.polygon.shape import FEAS_TOL, JointRows, Polygon
from impact.plan.polygon.support import Eq12Support

__all__ = ["FEAS_TOL", "Eq12Support", "JointRows", "Polygon", "Support", "bretl_lall", "direct_polygon",
           "joint_rows", "polygon_by_crossings"]
