"""Coverage of the printed 95 % intervals of k and d on simulated logs (ground truth known).

Seeded draws over the force stream's latency (0-10 ms, in its header stamps *and* log
times, so only the data reveal it), the force noise, the force rate (1 kHz down to
100 Hz), the sensor bias and the wrench frame; materials from soft foam to the stiff
suction cup. Each log is short (one sinusoid cycle and two impacts) and generated in
memory (impact.identify.simulated), so 60 logs take about a minute of CPU.

The intervals must hold the truth 90-99 % of the time (pooled over k and d: 120
intervals; with 95 % coverage the binomial standard deviation is 2 %).
"""
from __future__ import annotations

import numpy as np
import pytest

from impact.identify.pipeline import IdentifyOptions, identify_log
from impact.identify.simulated import log_data

N_LOGS = 60


def _draws(seed: int = 2026) -> list[dict]:
    rng = np.random.default_rng(seed)
    materials = [(1000.0, 20.0), (4000.0, 30.0), (800.0, 12.0), (2500.0, 45.0), (600.0, 8.0)]
    rates = [1000.0, 500.0, 250.0, 200.0, 100.0]
    out = []
    for i in range(N_LOGS):
        k, d = materials[i % len(materials)]
        out.append(dict(
            stiffness=k, damping=d, latency=float(rng.uniform(0.0, 0.010)), noise=float(rng.uniform(0.1, 0.8)),
            rate=rates[int(rng.integers(len(rates)))], bias=tuple(float(x) for x in rng.uniform(-4.0, 4.0, 3)),
            tool_frame=bool(rng.integers(2)), seed=int(rng.integers(1 << 30))))
    return out


@pytest.fixture(scope="module")
def coverage_results(robot):
    from impact.sim.learning import ProcedureConfig, simulate_learning
    from impact.sim.pairs import contact_pair
    from impact.sim.sensors import SensorConfig

    procedure = ProcedureConfig()
    rows = []
    for draw in _draws():
        pair = contact_pair("custom", stiffness=draw["stiffness"], damping=draw["damping"], max_penetration=0.03)
        sensors = SensorConfig(force_rate_hz=draw["rate"], force_noise_n=draw["noise"], force_bias_n=draw["bias"],
                               force_latency_s=draw["latency"], seed=draw["seed"],
                               wrench_frame=robot.tool_frame if draw["tool_frame"] else "panda_link0")
        sim = simulate_learning(robot, pair, procedure, sensors)
        res = identify_log(log_data(sim), lambda: robot, IdentifyOptions())
        rows.append((draw, res))
    return rows


@pytest.mark.slow
def test_intervals_cover_the_truth_90_to_99_percent(coverage_results):
    hits = []
    for draw, res in coverage_results:
        lo, hi = res.stats.stiffness_ci95
        hits.append(lo <= draw["stiffness"] <= hi)
        lo, hi = res.stats.damping_ci95
        hits.append(lo <= draw["damping"] <= hi)
    coverage = float(np.mean(hits))
    assert len(hits) == 2 * N_LOGS
    assert 0.90 <= coverage <= 0.99, coverage


@pytest.mark.slow
def test_latency_recovered_and_stiffness_close(coverage_results):
    """Without any flag, over all 60 logs: k within 1.5 % (rates down to 100 Hz, noise up to 0.8 N),
    no hysteresis or sign-disagreement warning on these Kelvin-Voigt materials;
    each delay estimate's 95 % interval (or, when it was not removed, the zero it kept, within
    half a millisecond of the truth) holds the simulated latency in at least 90 % of the logs."""
    lat_hits = []
    for draw, res in coverage_results:
        assert res.stiffness == pytest.approx(draw["stiffness"], rel=0.015), draw
        assert res.latency is not None
        lo, hi = res.latency.ci95
        lat_hits.append(lo <= draw["latency"] <= hi or abs(res.clock_offset_s - draw["latency"]) < 5e-4)
        # a Kelvin-Voigt material has no hysteresis: loading and unloading fitted apart agree
        assert not any("loading and unloading differ" in w for w in res.warnings), draw
        assert not any("DISAGREE IN SIGN" in w for w in res.warnings), draw
    assert np.mean(lat_hits) >= 0.9
