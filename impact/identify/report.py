"""The material document of an identification: [material], [fit], [provenance]; JSON; summary."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from impact import __version__
from impact.errors import FitError
from impact.identify.pipeline import IdentifyOptions, IdentifyResult
from impact.identify.streams import LogData
from impact.material import Material, MaterialDocument


def _f(x: float) -> float:
    return float(x)


def fit_table(res: IdentifyResult, opt: IdentifyOptions) -> dict[str, Any]:
    s = res.stats
    ks = np.array([seg.stiffness for seg in res.segments if seg.samples >= 20 and math.isfinite(seg.stiffness)])
    ds = np.array([seg.damping for seg in res.segments if seg.samples >= 20 and math.isfinite(seg.damping)])
    return {
        "stiffness_ci95": [_f(v) for v in s.stiffness_ci95],
        "damping_ci95": [_f(v) for v in s.damping_ci95],
        "stiffness_se": _f(s.stiffness_se),
        "damping_se": _f(s.damping_se),
        "rmse_N": _f(s.rmse),
        "r2": _f(s.r2),
        "samples": int(s.samples),
        "segments": int(s.segments),
        "condition_number": _f(s.condition_number),
        "condition_number_raw": _f(s.condition_number_raw),
        "correlation_z_zd": _f(s.correlation_z_zd),
        "standard_errors": s.se_method,
        "method": res.method.value,
        "regularization": _f(opt.regularization),
        "rls_stiffness": _f(res.rls_final[0]),
        "rls_damping": _f(res.rls_final[1]),
        "rls_batch_relative_difference": _f(res.rls_batch_max_difference),
        "threshold_N": _f(opt.threshold),
        "normal": [_f(v) for v in res.normal],
        "normal_source": res.normal_source,
        "force_sign": int(res.force_sign),
        "force_sign_source": res.sign_source,
        "force_bias_N": [_f(v) for v in res.bias.force],
        "force_noise_N": [_f(v) for v in res.bias.noise_std],
        "clock": res.clock.value,
        "clock_reason": res.clock_reason,
        "clock_offset_removed_s": _f(res.clock_offset_s),
        "observed_max_penetration_m": _f(res.observed_max_penetration),
        "max_penetration_source": "given (--max-penetration)" if res.max_penetration_given else "largest observed",
        "segment_stiffness_spread": _f(ks.std(ddof=1)) if len(ks) > 1 else None,
        "segment_damping_spread": _f(ds.std(ddof=1)) if len(ds) > 1 else None,
        "wrench_frame": res.frame_choice,
        "latency": _latency_table(res),
        "depth_trend": None if res.depth is None else {
            "z_shallow_m": _f(res.depth.z_shallow), "z_deep_m": _f(res.depth.z_deep),
            "stiffness_shallow": _f(res.depth.k_shallow), "stiffness_deep": _f(res.depth.k_deep),
            "t_statistic": _f(res.depth.t_statistic), "significant": bool(res.depth.significant)},
        "upper_bound": None if res.upper_bound is None else {
            "stiffness": _f(res.upper_bound.stiffness), "damping": _f(res.upper_bound.damping),
            "quantile": _f(res.upper_bound.quantile), "min_depth_m": _f(res.upper_bound.min_depth),
            "max_depth_m": _f(res.upper_bound.max_depth), "written_as_material": bool(opt.upper_bound)},
        "depth_range_m": None if opt.depth_range is None else [_f(v) for v in opt.depth_range],
        "free_motion_noise_N": _f(res.noise_n),
        "phases": [{"phase": ph.phase, "samples": ph.samples, "stiffness": _f(ph.stiffness), "damping": _f(ph.damping)}
                   for ph in res.phases],
        "segments_disagree_in_sign": bool(any(g.samples >= 20 and g.stiffness <= 0 for g in res.segments)),
        "warnings": list(res.warnings),
        "notes": list(res.notes),
        "per_segment": [
            {"start_s": _f(g.start_s), "samples": int(g.samples), "stiffness": _f(g.stiffness), "damping": _f(g.damping),
             "peak_penetration_m": _f(g.peak_penetration), "peak_force_N": _f(g.peak_force),
             "onset_correction_m": _f(g.onset_correction_m)}
            for g in res.segments
        ],
        "time_base": [
            {"topic": t.topic, "clock": t.clock.value, "samples": t.samples, "rate_hz": _f(t.rate_hz),
             "nonfinite_dropped": t.nonfinite_dropped, "backwards": t.backwards, "duplicates": t.duplicates,
             "gaps": t.gaps, "largest_gap_s": _f(t.largest_gap_s), "offset_removed_s": _f(t.offset_removed_s)}
            for t in res.timings
        ],
    }


def _latency_table(res: IdentifyResult) -> dict[str, Any] | None:
    e = res.latency
    if e is None:
        return None
    return {"estimate_s": _f(e.latency_s), "se_s": _f(e.se_s), "ci95_s": [_f(v) for v in e.ci95],
            "search_range_s": _f(e.max_latency_s), "rmse_best_N": _f(e.rmse_best), "rmse_no_delay_N": _f(e.rmse_zero),
            "removed_s": _f(res.clock_offset_s)}


def provenance_table(log: LogData, res: IdentifyResult) -> dict[str, Any]:
    return {
        "package": "impact",
        "version": __version__,
        "format": log.format,
        "inputs": [{"path": str(s.path), "sha256": s.sha256} for s in log.sources],
        "topics": dict(res.topics),
        "time_ranges": {
            t.topic: {"clock": t.clock.value, "start_ns": int(t.start_ns), "end_ns": int(t.end_ns),
                      "duration_s": (t.end_ns - t.start_ns) * 1e-9}
            for t in res.timings
        },
        "messages_read": int(log.messages_read),
    }


def build_document(log: LogData, res: IdentifyResult, opt: IdentifyOptions, name: str) -> MaterialDocument:
    s = res.stats
    unbounded = [key for key, ci in (("stiffness", s.stiffness_ci95), ("damping", s.damping_ci95))
                 if not all(math.isfinite(v) for v in ci)]
    if unbounded:  # no material file holds an interval without ends (plan --robust could not use it)
        raise FitError(f"the fit leaves the {' and '.join(unbounded)} undetermined (95 % interval "
                       f"{[round(v, 3) for v in s.stiffness_ci95]} N/m, {[round(v, 3) for v in s.damping_ci95]} "
                       "N s/m): the data do not constrain the material. Check the joint names and --joint-map, the "
                       "normal and the force topic; warnings: " + "; ".join(res.warnings[:3]))
    if opt.upper_bound and res.upper_bound is not None:
        ub = res.upper_bound
        # the bound is the material; its interval reaches up from the fit's upper end to the bound
        k_lo = min(s.stiffness_ci95[1], ub.stiffness)
        material = Material(name=name, stiffness=ub.stiffness, damping=res.damping, max_penetration=res.max_penetration,
                            stiffness_ci95=(k_lo, ub.stiffness), damping_ci95=tuple(s.damping_ci95))  # type: ignore[arg-type]  # the intervals are pairs
    else:
        material = Material(name=name, stiffness=res.stiffness, damping=res.damping, max_penetration=res.max_penetration,
                            stiffness_ci95=tuple(s.stiffness_ci95), damping_ci95=tuple(s.damping_ci95))  # type: ignore[arg-type]  # the intervals are pairs
    fit = fit_table(res, opt)
    fit["warnings"] = [*log.warnings, *fit["warnings"]]  # the log's own (a recording cut short) first
    if opt.upper_bound and res.upper_bound is not None:
        # the file's interval is the written material's (plan --robust reads it); the fit's is kept beside it
        fit["least_squares_stiffness"] = _f(res.stiffness)
        fit["least_squares_stiffness_ci95"] = fit["stiffness_ci95"]
        fit["stiffness_ci95"] = [_f(v) for v in material.stiffness_ci95]  # type: ignore[union-attr]  # set just above
    return MaterialDocument(material, fit, provenance_table(log, res))


def as_json(doc: MaterialDocument) -> dict[str, Any]:
    """One object: ``stiffness`` and ``damping`` at the top level, then the file's tables."""
    d = doc.to_dict()
    m = d["material"]
    return {"name": m["name"], "stiffness": m["stiffness"], "damping": m["damping"],
            "max_penetration": m["max_penetration"], **d}


def summary_lines(res: IdentifyResult) -> list[str]:
    s = res.stats
    lines = [f"  {note}" for note in res.notes]
    lines += [
        f"  normal n = [{', '.join(f'{v:.4f}' for v in res.normal)}]: {res.normal_source}",
        f"  force sign: {res.sign_source}",
        f"  force bias [{', '.join(f'{v:.3f}' for v in res.bias.force)}] N (sensor frame, from {res.bias.samples} free samples)",
        f"  contact: {s.samples} samples in {s.segments} segments, penetration up to {res.observed_max_penetration * 1e3:.2f} mm",
        f"stiffness k = {res.stiffness:.6g} N/m  (95 % {s.stiffness_ci95[0]:.6g} .. {s.stiffness_ci95[1]:.6g})",
        f"damping   d = {res.damping:.6g} N s/m  (95 % {s.damping_ci95[0]:.6g} .. {s.damping_ci95[1]:.6g})",
        f"  fit: RMSE {s.rmse:.3g} N, R^2 {s.r2:.5f}, condition number {s.condition_number:.3g}, "
        f"RLS equals batch to {res.rls_batch_max_difference:.1e}",
    ]
    ks = [g.stiffness for g in res.segments if g.samples >= 20 and math.isfinite(g.stiffness)]
    lines.append(f"  per-segment stiffness: {len(ks)} segments" + (
        f", {min(ks):.4g} .. {max(ks):.4g} N/m (spread {np.std(ks, ddof=1):.3g} N/m)" if len(ks) > 1 else
        " (one segment: no spread)"))
    if res.phases:
        lines.append("  loading / unloading fitted apart: " + ", ".join(
            f"{ph.phase} k = {ph.stiffness:.4g} N/m, d = {ph.damping:.4g} N s/m ({ph.samples} samples)"
            for ph in res.phases))
    if res.frame_choice:
        lines.append(f"  wrench frame: {res.frame_choice}")
    if res.depth is not None:
        lines.append(f"  stiffness along the depth (quadratic fit): {res.depth.k_shallow:.4g} N/m at "
                     f"{res.depth.z_shallow * 1e3:.2f} mm, {res.depth.k_deep:.4g} N/m at {res.depth.z_deep * 1e3:.2f} mm")
    if res.upper_bound is not None:
        lines.append(f"  upper-bounding material over 0 .. {res.upper_bound.max_depth * 1e3:.2f} mm: k = "
                     f"{res.upper_bound.stiffness:.4g} N/m with d = {res.upper_bound.damping:.4g} N s/m (--upper-bound)")
    lines += [f"warning: {w}" for w in res.warnings]
    return lines
