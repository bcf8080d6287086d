"""What the fit as a whole says (docs/identify.md, "Planning with a material that is not
Kelvin-Voigt" and "When it cannot fit"): model mismatch against the sensor noise, segments that
disagree in sign, a stiffness that changes with depth, hysteresis; and the upper-bounding material."""
from __future__ import annotations

import numpy as np

from impact.identify.fit import depth_trend, phase_fits, upper_bound
from impact.identify.options import IdentifyOptions
from impact.identify.result import IdentifyResult

HYSTERESIS_SHARE = 0.25  # loading and unloading stiffness further apart than this share of k are reported
RESIDUAL_NOISE_RATIO = 2.0  # fit RMSE above this many free-motion noise levels: the model mismatch is reported


def _hysteresis(res: IdentifyResult) -> str | None:
    if len(res.phases) != 2:
        return None
    load, unload = res.phases
    if not abs(load.stiffness - unload.stiffness) > HYSTERESIS_SHARE * abs(res.stiffness):
        return None
    return (f"loading and unloading differ: k = {load.stiffness:.4g} N/m pressing in ({load.samples} samples), "
            f"{unload.stiffness:.4g} N/m letting go ({unload.samples} samples), fitted apart: the material "
            "dissipates more than a Kelvin-Voigt damper (hysteresis, as real tissue does)")


def _segment_signs(res: IdentifyResult) -> str | None:
    """Per-segment fits that disagree in sign with the whole."""
    ks = [(g.index, g.stiffness) for g in res.segments if g.samples >= 20 and np.isfinite(g.stiffness)]
    neg = [(j, kj) for j, kj in ks if kj <= 0]
    if not (neg and len(ks) >= 2):
        return None
    return (f"PER-SEGMENT FITS DISAGREE IN SIGN: {len(neg)} of {len(ks)} contact segments fitted alone give a "
            f"stiffness <= 0 ({', '.join(f'#{j}: {kj:.3g}' for j, kj in neg[:5])} N/m) while the whole fit gives "
            f"k = {res.stiffness:.4g} N/m. Do not use this material before finding why: the force may not come "
            "from this contact, its scale or sign may be wrong (check the units of the force), or the material "
            "does not follow f = k z + d zd")


def _noise_against_threshold(res: IdentifyResult, opt: IdentifyOptions) -> str | None:
    if not res.noise_n > 0.5 * opt.threshold:
        return None
    return (f"the force noise in free motion ({res.noise_n:.3g} N) is above half the contact threshold "
            f"({opt.threshold:g} N): sensor noise alone may count as contact. Check the force's units (N) and "
            "scale, or raise --threshold")


def _depth(res: IdentifyResult) -> str | None:
    trend = res.depth
    if not (trend is not None and trend.significant and abs(trend.k_deep - trend.k_shallow) > 0.2 * abs(res.stiffness)):
        return None
    way = "grows" if trend.k_deep > trend.k_shallow else "falls"
    return (f"the stiffness {way} with depth: tangent k = {trend.k_shallow:.4g} N/m at {trend.z_shallow * 1e3:.2f} mm, "
            f"{trend.k_deep:.4g} N/m at {trend.z_deep * 1e3:.2f} mm (quadratic fit, t = {trend.t_statistic:.1f}); "
            "a linear Kelvin-Voigt material is only an average over the observed depths. To plan safely, fit "
            "the depths the robot will reach with --depth-range LO,HI, or write the upper-bounding material with "
            "--upper-bound")


def _mismatch(res: IdentifyResult, opt: IdentifyOptions) -> str | None:
    """A residual well above the sensor noise, with what was tried against it."""
    s = res.stats
    if not (res.noise_n > 0 and s.rmse > RESIDUAL_NOISE_RATIO * res.noise_n):
        return None
    tried = []
    if res.latency is not None:
        tried.append(f"a force delay scan over +-{res.latency.max_latency_s * 1e3:g} ms (best "
                     f"{res.latency.latency_s * 1e3:.2f} ms, RMSE {res.latency.rmse_best:.3g} N there)")
    elif opt.clock_offset is not None:
        tried.append(f"the given clock offset {opt.clock_offset * 1e3:.3f} ms")
    if res.frame_choice:
        tried.append(f"the wrench frame ({res.frame_choice})")
    tried.append("per-segment onset corrections")
    return (f"the Kelvin-Voigt model explains {100 * s.r2:.1f} % of the force variance, but its residual (RMSE "
            f"{s.rmse:.3g} N) is {s.rmse / res.noise_n:.1f} times the sensor noise measured in free motion "
            f"({res.noise_n:.3g} N): the model mismatch is real, not noise. Tried: {'; '.join(tried)}. Remaining "
            "causes: a nonlinear or viscoelastic material (creep, relaxation: real tissue), a filtered force, "
            "friction, or a wrong normal")


def add_final_findings(res: IdentifyResult, opt: IdentifyOptions) -> None:
    """Depth trend, upper bound and loading/unloading fits of ``res``, and the warnings they call for."""
    data = res.data
    res.report.frame_warnings_first()
    if data.depth is None and data.shift is not None:  # the penetrations made in the trend's own regressors
        res.depth = depth_trend(data.z, data.zd, data.f, data.group, res.stats.segments, shift=data.shift)
    else:
        res.depth = depth_trend(data.depths(), data.zd, data.f, data.group, res.stats.segments)
    res.upper_bound = upper_bound(data.z, data.zd, data.f, res.stiffness, res.damping, res.noise_n)
    res.phases = phase_fits(data.z, data.zd, data.f, opt.regularization)
    for warning in (_hysteresis(res), _segment_signs(res), _noise_against_threshold(res, opt), _depth(res),
                    _mismatch(res, opt)):
        if warning is not None:
            res.report.warn(warning)
