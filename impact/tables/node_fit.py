"""The linear-programme node rule: the largest node values whose interpolant stays below every sample.

The multilinear interpolant is linear in the node values ``v``: at a point of the
refined lattice (the grid with a midpoint between every pair of neighbouring
nodes) with ``m`` midpoint coordinates it is the mean of the ``2^m`` nodes around
it. So "the lookup at every solved sample ``p`` is at most the sample's
(posture-certified) value ``f(p)``" is a set of linear inequalities

    W v <= f,        W[p, node] = 2^-m(p) for the 2^m(p) nodes around p,

and the rule picks, among all node vectors that satisfy them, the one that
maximises the integral of the interpolant over the grid (each node weighted by
the share of the cells it spans: ``prod over continuous axes of (1/2 at an end
node, 1 inside)``)::

    maximise  c . v   subject to   W v <= f,   v >= v_min,

with ``v_min`` the plain rule (:func:`impact.tables.conservative.conservative_nodes`:
the minimum over the cells touching a node), which is itself feasible (it keeps
the interpolant below each cell's smallest sample). The lower bound makes the
programme never worse than the plain rule at any node.

Unlike the plain rule, this bounds the lookup *at the samples only*: between
samples the interpolant may go above the optimum where the optimum bends more
than the sampling resolves. ``impact tables verify --certify`` measures that
and sets the margin (docs/tables.md, "Node rule").

``lp_subcell`` bounds the lookup at every refined point by the smallest sample of the ``2^d`` sub-cells
(half a cell per axis) touching it instead (:func:`subcell_bound`): the interpolant restricted to a sub-cell
is multilinear there, so it then stays below that sub-cell's smallest sample everywhere in it, the plain
rule's kind of guarantee at half the cell size.

Discrete axes (material labels) are never interpolated across, so each
combination of labels is a separate programme. HiGHS (through
``scipy.optimize.linprog``) solves them; its answer is then repaired in
float64 so that ``W v <= f`` holds exactly, not only to the solver's
feasibility tolerance.
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import linprog
from scipy.sparse import csr_matrix

from impact.errors import TableError
from impact.tables.conservative import conservative_nodes, node_minimum
from impact.tables.grid_spec import NODE_RULES

LP_RULE = (
    "v_safe = argmax of the interpolant's integral (node weights: 1/2 per continuous axis at an end node) subject "
    "to lookup(sample) <= v_cert(sample) at every solved sample of the refined lattice (failed samples count as 0) "
    "and v_safe >= the min rule at every node; HiGHS, repaired in float64 to hold exactly; float32 rounded down"
)
LP_SUBCELL_RULE = (
    "v_safe = argmax of the interpolant's integral (node weights: 1/2 per continuous axis at an end node) subject "
    "to lookup(p) <= min of v_cert over the solved samples of the sub-cells touching p, at every point p of the "
    "refined lattice (so the lookup stays below the smallest solved sample of each sub-cell everywhere in it; "
    "failed samples count as 0) and v_safe >= the min rule at every node; HiGHS, repaired in float64 to hold "
    "exactly; float32 rounded down"
)
PROGRAMME_RULES = {"lp": LP_RULE, "lp_subcell": LP_SUBCELL_RULE}  # the metadata's description of each
_SIMPLEX_NODES = 2000  # up to this many nodes per slice HiGHS' simplex, above it its interior point method:
# on a 5-D slice of 12 000 nodes and 46 047 samples the simplex took over 300 s, the interior point 15 s
_TIGHTEN = 1e-7  # m/s: the programme's right-hand side lowered by this (above HiGHS' feasibility tolerance)


def interpolation_matrix(points: np.ndarray, node_shape: Sequence[int], continuous: Sequence[bool]) -> csr_matrix:
    """Sparse ``W`` (rows: ``points``, refined-lattice indices (k, d); columns: flat node indices).

    Row ``p`` holds the multilinear weights of the nodes at the refined point ``p``: ``1/2`` per midpoint
    coordinate, over the ``2^m`` nodes around it (on a discrete axis the index is the node itself).
    """
    points = np.asarray(points, dtype=np.int64).reshape(-1, len(node_shape))
    k = len(points)
    cont = [j for j, c in enumerate(continuous) if c]
    lo = points.copy()
    odd = np.zeros_like(points)
    for j in cont:
        odd[:, j] = points[:, j] % 2
        lo[:, j] = points[:, j] // 2
    rows, cols, vals = [], [], []
    for bits in itertools.product((0, 1), repeat=len(cont)):
        idx = lo.copy()
        weight = np.ones(k)
        keep = np.ones(k, dtype=bool)
        for j, b in zip(cont, bits, strict=True):
            o = odd[:, j].astype(bool)
            idx[:, j] += b * odd[:, j]
            weight = np.where(o, weight * 0.5, weight)
            if b:
                keep &= o  # on an even coordinate only the b = 0 copy carries the node
        flat = np.ravel_multi_index(tuple(idx[keep].T), tuple(node_shape))
        rows.append(np.nonzero(keep)[0])
        cols.append(flat)
        vals.append(weight[keep])
    return csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(k, math.prod(node_shape)))


def integral_weights(node_shape: Sequence[int], continuous: Sequence[bool]) -> np.ndarray:
    """Each node's share of the interpolant's integral (cell volume 1): 1/2 per continuous axis at an end."""
    w = np.ones(tuple(node_shape))
    for axis, (n, c) in enumerate(zip(node_shape, continuous, strict=True)):
        if not c or n < 2:
            continue
        f = np.ones(n)
        f[[0, -1]] = 0.5
        view = [1] * len(node_shape)
        view[axis] = n
        w = w * f.reshape(view)
    return w


def _repair(W: csr_matrix, v: np.ndarray, floor: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Lower the nodes of violated rows toward ``floor`` until ``W v <= f`` holds in float64."""
    v = np.maximum(v, floor)
    for _ in range(3):
        over = W @ v - f
        bad = over > 0
        if not bad.any():
            return v
        u = v - floor
        wu = W[bad] @ u
        scale = np.where(wu > 0, np.clip((wu - over[bad]) / np.where(wu > 0, wu, 1.0), 0.0, 1.0), 1.0)
        # every node of a violated row is scaled by the smallest factor of the rows it is in
        sub = W[bad].tocoo()
        factor = np.ones(len(v))
        np.minimum.at(factor, sub.col, scale[sub.row] * (1 - 1e-12))
        v = floor + u * factor
    bad = (W @ v - f) > 0
    if bad.any():  # give up on those rows: their nodes take the plain rule
        nodes = np.unique(W[bad].tocoo().col)
        v[nodes] = floor[nodes]
    return v


def fit_slice(points: np.ndarray, values: np.ndarray, floor: np.ndarray,
              continuous: Sequence[bool]) -> np.ndarray:
    """The programme over one slice of continuous axes (node shape = ``floor.shape``)."""
    shape = floor.shape
    W = interpolation_matrix(points, shape, continuous)
    f = np.asarray(values, dtype=float)
    v0 = floor.ravel().astype(float)
    # variables u = v - v_min >= 0; rows W u <= f - W v_min (>= 0 up to rounding: v_min is feasible)
    rhs = np.maximum(0.0, f - W @ v0 - _TIGHTEN)
    c = -integral_weights(shape, continuous).ravel()
    coo = W.tocoo()
    node_cap = np.full(len(v0), np.inf)
    np.minimum.at(node_cap, coo.col, rhs[coo.row] / coo.data)  # every row also bounds each of its nodes alone
    method = "highs" if len(v0) <= _SIMPLEX_NODES else "highs-ipm"
    res = linprog(c, A_ub=W, b_ub=rhs, bounds=np.column_stack([np.zeros(len(v0)), node_cap]), method=method)
    if res.status != 0 or res.x is None:
        raise TableError(f"node programme: HiGHS ({method}) did not solve it ({res.message}); build with "
                         "build.node_rule = \"min\" instead")
    v = v0 + np.clip(res.x, 0.0, None)
    return _repair(W, v, v0, f).reshape(shape)


def fit_nodes(refined: np.ndarray, continuous: Sequence[bool], subcells: bool = False) -> np.ndarray:
    """``v_safe`` at every node by the programme, from values on the refined lattice (+inf where not solved).

    ``subcells``: bound the interpolant at every refined point by :func:`subcell_bound` instead of by the
    sample there (the interpolant then stays below the smallest sample of each sub-cell everywhere in it).
    """
    refined = np.asarray(refined, dtype=float)
    floor = conservative_nodes(refined, continuous)
    if subcells:
        refined = subcell_bound(refined, continuous)
    if not any(continuous):
        return floor
    disc = [j for j, c in enumerate(continuous) if not c]
    cont_flags = [True] * (len(continuous) - len(disc))
    out = np.array(floor, dtype=float)
    for labels in itertools.product(*(range(refined.shape[j]) for j in disc)):
        sel: list[slice | int] = [slice(None)] * refined.ndim
        for j, i in zip(disc, labels, strict=True):
            sel[j] = i
        index = tuple(sel)
        part = refined[index]
        points = np.argwhere(np.isfinite(part))
        out[index] = fit_slice(points, part[tuple(points.T)], floor[index], cont_flags)
    return out


def node_values(rule: str, refined: np.ndarray, continuous: Sequence[bool]) -> np.ndarray:
    """Node values of a table by ``rule`` (one of :data:`NODE_RULES`)."""
    if rule == "min":
        return conservative_nodes(refined, continuous)
    if rule == "lp":
        return fit_nodes(refined, continuous)
    if rule == "lp_subcell":
        return fit_nodes(refined, continuous, subcells=True)
    raise TableError(f"node rule {rule!r}: choose one of {', '.join(NODE_RULES)}")


def subcell_bound(refined: np.ndarray, continuous: Sequence[bool]) -> np.ndarray:
    """At every refined point, the smallest solved value of the sub-cells touching it (+inf where none is).

    The refined lattice splits each cell into ``2^d`` sub-cells; the interpolant restricted to a sub-cell is
    multilinear in it, so it stays below the sub-cell's smallest sample everywhere in the sub-cell once it is
    below that at the sub-cell's corners.
    """
    refined = np.asarray(refined, dtype=float)
    out = refined
    for axis, c in enumerate(continuous):  # the minimum over the 2-point sub-cells along each axis in turn
        if not c:
            continue
        a = np.moveaxis(out, axis, 0)
        out = np.moveaxis(np.minimum(a[:-1], a[1:]), 0, axis)
    return node_minimum(out, continuous)
