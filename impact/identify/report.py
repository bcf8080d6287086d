"""The material document of an identification: [material], [fit], [provenance]; JSON; summary."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from impact import __version__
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
        "method": res.method,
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
        "clock": res.clock,
        "clock_reason": res.clock_reason,
        "clock_offset_removed_s": _f(res.clock_offset_s),
        "observed_max_penetration_m": _f(res.observed_max_penetration),
        "max_penetration_source": "given (--max-penetration)" if res.max_penetration_given else "largest observed",
        "segment_stiffness_spread": _f(ks.std(ddof=1)) if len(ks) > 1 else None,
        "segment_damping_spread": _f(ds.std(ddof=1)) if len(ds) > 1 else None,
        "warnings": list(res.warnings),
        "notes": list(res.notes),
        "per_segment": [
            {"start_s": _f(g.start_s), "samples": int(g.samples), "stiffness": _f(g.stiffness), "damping": _f(g.damping),
             "peak_penetration_m": _f(g.peak_penetration), "peak_force_N": _f(g.peak_force),
             "onset_correction_m": _f(g.onset_correction_m)}
            for g in res.segments
        ],
        "time_base": [
            {"topic": t.topic, "clock": t.clock, "samples": t.samples, "rate_hz": _f(t.rate_hz),
             "nonfinite_dropped": t.nonfinite_dropped, "backwards": t.backwards, "duplicates": t.duplicates,
             "gaps": t.gaps, "largest_gap_s": _f(t.largest_gap_s), "offset_removed_s": _f(t.offset_removed_s)}
            for t in res.timings
        ],
    }


def provenance_table(log: LogData, res: IdentifyResult) -> dict[str, Any]:
    return {
        "package": "impact",
        "version": __version__,
        "format": log.format,
        "inputs": [{"path": str(s.path), "sha256": s.sha256} for s in log.sources],
        "topics": dict(res.topics),
        "time_ranges": {
            t.topic: {"clock": t.clock, "start_ns": int(t.start_ns), "end_ns": int(t.end_ns),
                      "duration_s": (t.end_ns - t.start_ns) * 1e-9}
            for t in res.timings
        },
        "messages_read": int(log.messages_read),
    }


def build_document(log: LogData, res: IdentifyResult, opt: IdentifyOptions, name: str) -> MaterialDocument:
    s = res.stats
    material = Material(name=name, stiffness=res.stiffness, damping=res.damping, max_penetration=res.max_penetration,
                        stiffness_ci95=tuple(s.stiffness_ci95), damping_ci95=tuple(s.damping_ci95))  # type: ignore[arg-type]
    return MaterialDocument(material, fit_table(res, opt), provenance_table(log, res))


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
    lines += [f"warning: {w}" for w in res.warnings]
    return lines
