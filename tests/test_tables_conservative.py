"""The conservative node rule, checked against brute force and an independent interpolator."""
from __future__ import annotations

import itertools

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from impact.tables.conservative import (
    cell_minimum,
    conservative_nodes,
    node_minimum,
    round_down_float32,
    sample_mask,
)


def brute_force(refined: np.ndarray, continuous: list[bool]) -> np.ndarray:
    """v_safe by explicit loops: for each node, min over touching cells of the min over their refined points."""
    counts = [(n + 1) // 2 if c else n for n, c in zip(refined.shape, continuous)]
    out = np.full(counts, np.inf)
    for node in itertools.product(*[range(n) for n in counts]):
        best = np.inf
        choices = []
        for j, (n, c) in enumerate(zip(counts, continuous)):
            choices.append([i for i in (node[j] - 1, node[j]) if 0 <= i < n - 1] if c else [node[j]])
        for cell in itertools.product(*choices):
            block = tuple(slice(2 * i, 2 * i + 3) if c else slice(i, i + 1) for i, c in zip(cell, continuous))
            best = min(best, float(refined[block].min()))
        out[node] = best
    return out


def test_rule_equals_brute_force_with_discrete_axis():
    rng = np.random.default_rng(3)
    continuous = [True, True, False, True]
    refined = rng.uniform(0.1, 2.0, (7, 5, 3, 3))
    refined[rng.random(refined.shape) < 0.3] = np.inf  # points that were not solved
    refined[(0, 0, 0, 0)] = 0.5  # nodes are always solved
    np.testing.assert_array_equal(conservative_nodes(refined, continuous), brute_force(refined, continuous))


def test_interpolant_never_exceeds_the_cell_minimum():
    """Multilinear interpolation (scipy) of v_safe stays below every sample of the cell it is in."""
    rng = np.random.default_rng(4)
    counts = (5, 4, 3)
    refined = rng.uniform(0.2, 1.5, tuple(2 * n - 1 for n in counts))
    safe = conservative_nodes(refined, [True] * 3)
    cells = cell_minimum(refined, [True] * 3)
    nodes = [np.arange(n, dtype=float) for n in counts]
    interp = RegularGridInterpolator(nodes, safe, method="linear")
    pts = np.column_stack([rng.uniform(0, n - 1, 20000) for n in counts])
    cell = np.minimum(np.floor(pts).astype(int), np.array(counts) - 2)
    bound = cells[tuple(cell.T)]
    assert np.all(interp(pts) <= bound + 1e-12)
    # ... and it is not trivially zero: the rule keeps the sampled minimum at some node
    assert safe.max() > 0.2


def test_sample_masks_count_centres_and_faces():
    counts, cont = (4, 3, 5), [True, True, True]
    cells = 3 * 2 * 4
    faces = 4 * 2 * 4 + 3 * 3 * 4 + 3 * 2 * 5  # faces normal to x, y, z
    nodes = 4 * 3 * 5
    assert sample_mask(counts, cont, "none").sum() == nodes
    assert sample_mask(counts, cont, "centres").sum() == nodes + cells
    assert sample_mask(counts, cont, "faces").sum() == nodes + cells + faces
    assert sample_mask(counts, cont, "all").sum() == 7 * 5 * 9
    # a discrete axis multiplies, never refines
    assert sample_mask((4, 3, 5, 2), cont + [False], "faces").sum() == 2 * (nodes + cells + faces)


def test_node_minimum_of_a_single_cell_axis():
    cells = np.array([[3.0, 1.0, 2.0]])  # 2 x 4 nodes on axis 0 continuous, axis 1 discrete
    np.testing.assert_array_equal(node_minimum(cells, [True, False]), np.array([[3.0, 1.0, 2.0]] * 2))


def test_round_down_float32_never_rounds_up():
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 2, 100000)
    y = round_down_float32(x)
    assert y.dtype == np.float32
    assert np.all(y.astype(np.float64) <= x)
    assert np.all(x - y.astype(np.float64) <= 2 * np.spacing(np.float32(2.0)))
