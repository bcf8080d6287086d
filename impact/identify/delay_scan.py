"""The force stream's delay behind the motion, estimated from the data when the stamps cannot
reveal it, removed when significant, carried into the intervals of k and d either way
(docs/identify.md, "Time base"; the scan itself: :mod:`impact.identify.latency`)."""
from __future__ import annotations

import numpy as np

from impact.errors import FitError
from impact.identify.blocked import std as blocked_std
from impact.identify.align import PreparedStreams
from impact.identify.fit import widen
from impact.identify.kinds import OffsetSource, TimeChoice
from impact.identify.latency import LatencyEstimate, estimate_latency, other_minima, replace_latency
from impact.identify.one_fit import fit_once
from impact.identify.options import IdentifyOptions
from impact.identify.result import Dataset, IdentifyResult

MIN_SCAN_SPEED_SPREAD = 2e-3  # m/s: with less spread of the speed along n a delay is not identifiable
LATENCY_LOCAL_S = 0.003  # s, after a delay is removed, what remains is looked for within +- this
LATENCY_SIGNIFICANT_SE = 2.0  # a delay estimate is removed when it is this many standard errors from zero
REFINEMENTS = 2  # rescans of what remains after a delay is removed


def delay_search_wanted(prep: PreparedStreams, opt: IdentifyOptions) -> bool:
    """Whether the force's delay is estimated from the data: separate streams, nothing given."""
    return prep.separate and opt.searches_delay


def settle_delay(prep: PreparedStreams, opt: IdentifyOptions, res: IdentifyResult, topics: dict[str, str],
                 search: bool) -> IdentifyResult:
    """The fit with the force's delay handled: searched (when ``search``), skipped, or off."""
    spread = blocked_std(res.scan.vn_w) if search and res.scan is not None else 0.0  # = np.std, by blocks
    if search and res.scan is not None and spread < MIN_SCAN_SPEED_SPREAD:
        res.report.note(
            f"latency search skipped: the tool's speed along n barely varies (spread {spread * 1e3:.2f} "
            f"mm/s, under {MIN_SCAN_SPEED_SPREAD * 1e3:g} mm/s), so a delay cannot be told from the data; none removed "
            "(give --clock-offset if the force stream is known to lag)")
        if res.damping < 0:
            return fit_once(prep, opt, res.reading, prep.offset_ns, topics, final=True)
        # kept as it is; its samples were not kept (a fit followed by a scan returns none): the same fit made
        # final (with d >= 0 a final fit is the same fit) gives them
        res.data = fit_once(prep, opt, res.reading, prep.offset_ns, topics, final=True).data
        return res
    if search:
        return _with_latency(prep, opt, res, topics)
    if prep.separate and opt.clock_offset is None and opt.time is TimeChoice.AUTO:
        res.report.note("latency search off (--max-latency 0)")
    return res


def _follow(prep: PreparedStreams, opt: IdentifyOptions, res: IdentifyResult, topics: dict[str, str],
            start: float, est: LatencyEstimate, compare: bool) -> tuple[float, int, LatencyEstimate]:
    """From the delay ``start`` (s): choose the contact samples again with it removed and scan what
    remains (REFINEMENTS times at most), so that the samples do not bias the delay. Returns the
    residual of the fit there (0 unless ``compare``), the offset (ns) and the estimate."""
    off = prep.offset_ns + int(round(start * 1e9))
    total, cand = start, est
    for _ in range(REFINEMENTS):
        scan = fit_once(prep, opt, res.reading, off, topics, final=False, keep_data=False).scan
        assert scan is not None
        # only the scan data kept while it is scanned and the next fit runs (the fit's result, with its
        # contact samples, is as large as the log's contacts)
        rest = estimate_latency(scan, opt.max_latency, local=LATENCY_LOCAL_S, consume=True)
        del scan
        total += rest.latency_s
        off += int(round(rest.latency_s * 1e9))
        cand = replace_latency(rest, total)
        if abs(rest.latency_s) < 0.05 * max(cand.se_s, 1e-5):
            break
    rmse = fit_once(prep, opt, res.reading, off, topics, final=False, keep_data=False).stats.rmse if compare else 0.0
    return rmse, off, cand


def _best_delay(prep: PreparedStreams, opt: IdentifyOptions, res: IdentifyResult, topics: dict[str, str],
                est: LatencyEstimate) -> tuple[int, LatencyEstimate]:
    """The significant delay ``est`` and other minima about as low (short contacts, a few samples
    long) each followed; the one whose own fit leaves the smallest residual is kept."""
    best_fit: tuple[float, int, LatencyEstimate] | None = None
    starts = [est.latency_s, *other_minima(est)]
    for start in starts:
        try:
            fit = _follow(prep, opt, res, topics, start, est, compare=len(starts) > 1)  # one: nothing to compare
        except FitError:
            continue
        if best_fit is None or fit[0] < best_fit[0]:
            best_fit = fit
    if best_fit is None:
        return prep.offset_ns, est
    return best_fit[1], best_fit[2]


def _with_latency(prep: PreparedStreams, opt: IdentifyOptions, res: IdentifyResult,
                  topics: dict[str, str]) -> IdentifyResult:
    """Estimate the force's delay behind the motion from the data; refit with it removed."""
    assert res.scan is not None
    res.data = Dataset(*(np.empty(0) for _ in range(5)))  # the first fit's samples are not returned (the refit's
    # are): their memory back before the scan
    first = estimate_latency(res.scan, opt.max_latency, consume=True)
    res.scan = None  # nor is its scan data used again (each refit has its own)
    # A delay and a damping change look alike to first order (f(t) ~ k z + (d - k tau) zd); only the
    # accelerations tell them apart. A delay the data do not support clearly (|tau| < SIGNIFICANT_SE
    # standard errors) is not removed, but the intervals widen to cover it.
    significant = abs(first.latency_s) > LATENCY_SIGNIFICANT_SE * first.se_s
    offset, est = _best_delay(prep, opt, res, topics, first) if significant else (prep.offset_ns, first)
    new = fit_once(prep, opt, res.reading, offset, topics, final=True)
    new.report.notes = list(res.notes) + [n for n in new.notes if n not in res.notes]
    new.frame_choice = res.frame_choice
    new.report.frame_warnings = list(res.report.frame_warnings)
    new.latency = est
    interval = f"95 % {est.ci95[0] * 1e3:.3f} .. {est.ci95[1] * 1e3:.3f} ms"
    from_stamps = prep.offset_source is OffsetSource.STAMPS
    if not significant:
        new.report.note(
            f"latency from the data: {est.latency_s * 1e3:+.3f} ms ({interval}"
            + (", beyond the clock offset the stamps revealed" if from_stamps else "")
            + f"): not clearly different from zero (under {LATENCY_SIGNIFICANT_SE:g} standard errors), not removed; "
            "the k and d intervals include it (--clock-offset overrides, --max-latency 0 turns the search off)")
        spread = np.hypot(est.se_s, est.latency_s)
        new.stats = widen(new.stats, new.stiffness, new.damping, np.abs(est.dtheta_dtau) * spread)
        return new
    new.report.note(
        f"latency from the data: the force lags the motion by {est.latency_s * 1e3:.3f} ms ({interval}; the delay "
        f"within +-{est.max_latency_s * 1e3:g} ms that minimises the fit residual: RMSE {est.rmse_best:.3g} N, "
        f"{first.rmse_zero:.3g} N at no delay); removed"
        + (" on top of the clock offset the stamps revealed" if from_stamps else "")
        + " (--clock-offset overrides, --max-latency 0 turns the search off)")
    # carry the delay's uncertainty into k and d: se^2 = se_fit^2 + (d theta / d tau)^2 se_tau^2
    new.stats = widen(new.stats, new.stiffness, new.damping, np.abs(est.dtheta_dtau) * est.se_s)
    return new
