"""`impact tables ...` commands: build, inspect, lookup, verify, export, plot."""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from impact.cli.bounds import MAX_VERIFY_SAMPLES, MAX_WORKERS, at_most
from impact.cli.common import err_console, files_only, parse_vector, print_json, result_line, say
from impact.errors import InputError, TableError

app = typer.Typer(
    help=(
        "Precomputed safe-velocity tables: build, inspect, lookup, verify, export, plot.\n\n"
        "A table holds the largest robot-safe pre-impact velocity (m/s) over a grid of tool positions (m, base "
        "frame) or joint angles (rad) and materials, lowered so that interpolating it never exceeds the "
        "sampled optimum of a cell (see docs/tables.md). Lookups outside the grid return 0 with a status."
    ),
    no_args_is_help=True,
    rich_markup_mode="rich",
)

TableArg = Annotated[Path, typer.Argument(help="Table file written by `impact tables build`.", show_default=False)]
JsonOption = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout instead of text.")]
ForceOption = Annotated[bool, typer.Option("--force", help="Overwrite an existing output file.")]


@app.command()
def build(
    grid: Annotated[Path, typer.Argument(help="Grid spec (TOML); see docs/grid-example.toml.", show_default=False)],
    output: Annotated[Path, typer.Option("-o", "--output", help="Table file to write.", show_default=False)],
    workers: Annotated[int | None, typer.Option(
        "--workers", help=f"Processes of the local pool (default: all cores; 1 runs in this process; at most "
        f"{MAX_WORKERS}).", show_default=False, min=1)] = None,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Address of a Dask distributed scheduler (e.g. tcp://10.0.0.5:8786) that runs the "
        "chunks instead of the local pool; its workers need impact installed.", show_default=False)] = None,
    robust: Annotated[bool | None, typer.Option(
        "--robust/--nominal", help="Plan every node against the materials' 95 % intervals (smallest optimum over "
        "the nominal point and the interval box's corners and centre); default: the spec's build.robust.", show_default=False)] = None,
    force: ForceOption = False,
    max_chunks: Annotated[int | None, typer.Option(
        "--max-chunks", help="Stop after computing this many chunks (the build resumes on the next run); "
        "exit code 3 when stopped early.", show_default=False, min=0)] = None,
    json_out: JsonOption = False,
) -> None:
    """Solve the MPC over a grid and write a table file.

    Finished chunks are kept in OUTPUT.parts/ while the build runs: after an
    interrupt, run the same command again and it resumes from them. The same
    spec always gives the same bytes, whichever scheduler runs it.
    """
    from impact.atomic import check_outputs
    from impact.tables.build import BuildInterrupted, RichProgress, build_table, lattice
    from impact.tables.grid import load_grid

    at_most("--workers", workers, MAX_WORKERS, "processes")
    spec = load_grid(grid)
    if robust is not None:
        spec = spec.with_robust(robust)
    check_outputs(files_only({"-o": output}), force, inputs=_spec_inputs(grid, spec))  # before any work
    lat = lattice(spec)
    if not json_out:
        err_console.print(
            f"grid {grid}: {spec.node_count()} nodes, {lat.sample_count()} MPC solves "
            f"(interior sub-samples: {spec.interior}), {lat.chunk_count} chunks"
            + (", robust" if spec.robust else ""), highlight=False)
    try:
        report = build_table(spec, output, workers=workers, scheduler=scheduler, force=force,
                             progress=None if json_out else RichProgress(err_console), max_chunks=max_chunks)
    except BuildInterrupted as stop:
        parts = Path(str(output) + ".parts")
        kept = len(list(parts.glob("chunk-*.npz"))) if parts.is_dir() else 0
        say(f"stopped by {stop.signal_name}: no table written (no worker process left running); {kept} of "
            f"{lat.chunk_count} chunks are kept in {parts}/; run the same command to resume")
        raise typer.Exit(128 + stop.signum) from None
    except KeyboardInterrupt:
        parts = Path(str(output) + ".parts")
        kept = len(list(parts.glob("chunk-*.npz"))) if parts.is_dir() else 0
        say(f"interrupted: no table written; {kept} of {lat.chunk_count} chunks are kept in {parts}/; run the same "
            "command to resume")
        raise typer.Exit(130) from None
    summary = {
        "output": str(report.output), "complete": report.complete, "nodes": report.nodes,
        "samples": report.samples, "chunks": report.chunks, "chunks_resumed": report.chunks_resumed,
        "chunks_computed": report.chunks_computed, "seconds": report.seconds, "scheduler": report.scheduler,
        "sample_status_counts": report.status_counts, "discarded_because": list(report.discarded),
    }
    if report.discarded and not json_out:
        err_console.print(f"discarded the chunks of an earlier build in {output}.parts/ (--force): "
                          + "; ".join(report.discarded), highlight=False, markup=False)
    if json_out:
        print_json(summary)
    elif report.complete:
        err_console.print(
            f"wrote {output}: {report.nodes} nodes from {report.samples} solves in {report.seconds:.1f} s "
            f"({report.scheduler}; {report.chunks_resumed} chunks resumed); sample status: {report.status_counts}",
            highlight=False)
    else:
        err_console.print(f"stopped after {report.chunks_computed} chunks ({report.chunks_resumed + report.chunks_computed}"
                          f" of {report.chunks} done, kept in {output}.parts/); run the same command to resume. "
                          "No table written yet.", highlight=False)
    if not report.complete:
        raise typer.Exit(3)


def _spec_inputs(grid: Path, spec) -> list[Path]:
    """The files a grid spec reads: itself, its limits file, URDF and material files."""
    from impact.robot.presets import is_limits_file

    files = [grid]
    if spec.urdf:
        files.append(Path(spec.urdf))
    if is_limits_file(spec.limits):
        files.append(Path(spec.limits))
    files += [Path(grid).parent / m.source for m in spec.materials if getattr(m, "source", None)]
    return files


def _summary(table) -> dict:
    from impact.tables.format import Status

    status = np.asarray(table.channel("status"))
    v = np.asarray(table.channel("v_safe"), dtype=float)
    ok = status == Status.OK
    out = {"nodes": int(status.size),
           "status_counts": {Status(int(s)).name.lower(): int(np.sum(status == s)) for s in np.unique(status)}}
    if np.any(ok):
        out["v_safe_m_per_s"] = {"min": float(v[ok].min()), "median": float(np.median(v[ok])),
                                 "max": float(v[ok].max())}
        if any(c.name == "v_max" for c in table.channels):
            vm = np.asarray(table.channel("v_max"), dtype=float)
            pos = ok & (vm > 0)
            if np.any(pos):
                out["v_safe_over_v_max_median"] = float(np.median(v[pos] / vm[pos]))
    return out


@app.command()
def inspect(table_file: TableArg, json_out: JsonOption = False) -> None:
    """Print a table's header: axes, channels, margin, checksum, metadata, and a summary of its values."""
    from impact.tables.reader import Table

    table = Table.open(table_file)
    info = table.describe()
    info["summary"] = _summary(table)
    if json_out:
        print_json(info)
        return
    meta = table.metadata
    lines = [f"{table_file}: impact table format v{table.version}, {table.size_bytes} bytes, "
             f"CRC-32 {table.checksum:08x}, margin {table.margin:.6g} m/s"]
    for a in table.axes:
        if a.labels:
            lines.append(f"  axis {a.name}: discrete, {a.count} labels: {', '.join(a.labels)}")
        else:
            lines.append(f"  axis {a.name}: {a.count} nodes from {a.min:.6g} to {a.max:.6g} {a.unit}")
    lines.append("  channels: " + ", ".join(f"{c.name} ({c.dtype.name.lower()}{', ' + c.unit if c.unit else ''})"
                                            for c in table.channels))
    s = info["summary"]
    lines.append(f"  nodes: {s['nodes']}; status: {s['status_counts']}")
    if "v_safe_m_per_s" in s:
        v = s["v_safe_m_per_s"]
        lines.append(f"  v_safe: min {v['min']:.4f}, median {v['median']:.4f}, max {v['max']:.4f} m/s"
                     + (f"; median v_safe/v_max {s['v_safe_over_v_max_median']:.3f}"
                        if "v_safe_over_v_max_median" in s else ""))
    planner = meta.get("planner")
    if isinstance(planner, dict):
        lines.append(f"  planner: horizon {planner.get('horizon')}, dt {planner.get('dt')} s, solver "
                     f"{planner.get('solver')}, robust {meta.get('robust')}")
    cons = meta.get("conservative")
    if isinstance(cons, dict):
        lines.append(f"  conservative rule (interior sub-samples: {cons.get('interior')}): {cons.get('rule')}")
    posture = meta.get("posture")
    if isinstance(posture, dict):
        lines.append(f"  posture: checked joints {posture.get('free_joint_names')}, tolerance "
                     f"{posture.get('tolerance_rad')} rad (certified radius {posture.get('certified_radius_rad')} "
                     f"rad less interpolation error {posture.get('interpolation_error_rad')} rad); look it up with "
                     "the measured q (--q) on a robot")
    else:
        lines.append("  posture: no posture data (built before posture certification): posture-checked lookups "
                     "refuse; lookups hold only at the table's node postures")
    if "certification" in meta:
        c = meta["certification"]
        lines.append(f"  certified with {c.get('samples')} samples (seed {c.get('seed')}): raw worst overshoot "
                     f"{c.get('raw_worst_overshoot')} m/s, safety factor {c.get('safety_factor')}")
    result_line("\n".join(lines))


@app.command()
def lookup(
    table_file: TableArg,
    position: Annotated[str | None, typer.Option(
        "--position", help="Tool position X,Y,Z in m (base frame), for tables over positions.",
        show_default=False)] = None,
    q: Annotated[str | None, typer.Option(
        "--q", help="Measured joint angles Q1,...,Q7 in rad: the query of a joint-space table, and for every table "
        "the posture to check against the table's certified posture tolerance (with --position for a position "
        "table). Without --q a position-table answer holds only at the table's own node postures.",
        show_default=False)] = None,
    material: Annotated[str | None, typer.Option(
        "--material", help="Material name (a label of the table's material axis).", show_default=False)] = None,
    stiffness: Annotated[float | None, typer.Option("--stiffness", help="k, N/m (continuous material axes).",
                                                    show_default=False)] = None,
    damping: Annotated[float | None, typer.Option("--damping", help="d, N s/m (continuous material axes).",
                                                  show_default=False)] = None,
    max_penetration: Annotated[float | None, typer.Option(
        "--max-penetration", help="z_max, m (continuous material axes).", show_default=False)] = None,
    json_out: JsonOption = False,
) -> None:
    """Answer one query through the runtime reader: the safe pre-impact velocity (m/s) and its status.

    A query outside the grid, a material outside the table's range or a
    non-finite value gives 0 with a status that is not ok; never an extrapolation.
    With --q the lookup is posture-checked: joint angles outside the table's
    certified posture tolerance give status posture_mismatch (a table built
    before posture certification: posture_unavailable).
    """
    from impact.tables.format import AxisKind, Status
    from impact.tables.reader import Table

    table = Table.open(table_file)
    spec = table.metadata.get("spec", {}) if isinstance(table.metadata.get("spec"), dict) else {}
    names = [a.name for a in table.axes]
    coords: dict[str, float] = {}
    measured: list[float] | None = None
    if q is not None:
        measured = list(parse_vector(q, None, "--q"))
        robot_names = table.metadata.get("joint_names") or [f"panda_joint{i}" for i in range(1, len(measured) + 1)]
        if len(measured) != len(robot_names):
            raise InputError(f"--q: give {len(robot_names)} joint angles ({', '.join(robot_names)}), "
                             f"got {len(measured)}")
    if position is not None:
        if "x" not in names:
            raise InputError(f"{table_file} is a table over joint axes {names}; give --q instead of --position")
        coords.update(zip(("x", "y", "z"), parse_vector(position, 3, "--position"), strict=True))
    elif q is not None:
        joint_axes = [n for n in names if n not in ("x", "y", "z", "material", "stiffness", "damping",
                                                     "max_penetration")]
        if not joint_axes:
            raise InputError(f"{table_file} is a table over tool positions; give --position X,Y,Z")
        values = parse_vector(q, None, "--q")
        robot_names = table.metadata.get("joint_names") or [f"panda_joint{i}" for i in range(1, len(values) + 1)]
        if len(values) != len(robot_names):
            raise InputError(f"--q: give {len(robot_names)} joint angles ({', '.join(robot_names)}), got {len(values)}")
        by_name = dict(zip(robot_names, values, strict=True))
        missing = [n for n in joint_axes if n not in by_name]
        if missing:
            raise InputError(f"--q gives {len(values)} angles; the table needs {', '.join(missing)}")
        coords.update({n: by_name[n] for n in joint_axes})
    else:
        raise InputError("give the query: --position X,Y,Z (m) or --q Q1,...,Q7 (rad)")

    given = {"stiffness": stiffness, "damping": damping, "max_penetration": max_penetration}
    out_of_range: list[str] = []
    if "material" in names:
        if any(v is not None for v in given.values()):
            labels = table.axes[names.index("material")].labels
            raise InputError(f"{table_file} has a discrete material axis; give --material NAME "
                             f"(one of {', '.join(labels)}) instead of --stiffness/--damping/--max-penetration")
        if material is None:
            labels = table.axes[names.index("material")].labels
            raise InputError(f"give --material NAME, one of {', '.join(labels)}")
        coords["material"] = float(table.label_index("material", material))
    else:
        if material is not None:
            raise InputError(f"{table_file} has continuous material axes; give --stiffness, --damping and "
                             "--max-penetration instead of --material")
        fixed = spec.get("material_fixed", {}) if isinstance(spec.get("material_fixed"), dict) else {}
        for key, value in given.items():
            if key in names:
                if value is None:
                    raise InputError(f"{table_file} has a {key} axis; give --{key.replace('_', '-')}")
                coords[key] = value
            elif value is not None and key in fixed and not math.isclose(value, fixed[key], rel_tol=1e-9):
                out_of_range.append(f"{key} = {value} (the table holds only {fixed[key]})")

    point = np.array([coords[n] for n in names], dtype=float)
    result = table.lookup_one(point) if measured is None else table.lookup_checked_one(point, measured)
    status = Status.OUT_OF_RANGE if out_of_range else result.status
    value = 0.0 if out_of_range else result.value
    extras = {}
    if status == Status.OK:
        for ch in ("v_max", "effective_mass"):
            if any(c.name == ch for c in table.channels):
                extras[ch] = table.lookup_one(point, ch).value
    answer = {
        "v_safe": value, "status": status.name.lower(), "status_code": int(status), "ok": status == Status.OK,
        "point": {n: (table.axes[i].labels[int(point[i])] if table.axes[i].kind == AxisKind.DISCRETE
                      and status != Status.BAD_INDEX else float(point[i])) for i, n in enumerate(names)},
        "margin": table.margin, "interpolated": extras, "posture_checked": measured is not None,
    }
    if status == Status.POSTURE_MISMATCH:
        tol = table.metadata.get("posture", {}).get("tolerance_rad") if isinstance(
            table.metadata.get("posture"), dict) else None
        tol_text = f"{tol:.6g} rad" if isinstance(tol, (int, float)) else "not recorded"
        answer["reason"] = (f"the measured joint angles differ from the table's node posture by more than its "
                            f"certified posture tolerance ({tol_text}); the table promises nothing for this posture")
    elif status == Status.POSTURE_UNAVAILABLE:
        answer["reason"] = ("the table holds no posture data (built before posture certification); rebuild it "
                            "to look it up with measured joint angles")
    if out_of_range:
        answer["reason"] = "material outside the table: " + "; ".join(out_of_range)
    if json_out:
        print_json(answer)
        return
    if status == Status.OK:
        checked = "posture checked" if measured is not None else \
            "posture not checked: valid only at the table's node posture; give --q"
        result_line(f"v_safe = {value:.4f} m/s (status ok; margin {table.margin:.3g} m/s; {checked})")
    else:
        result_line(f"v_safe = 0 m/s: status {status.name.lower()}" +
                    (f" ({answer['reason']})" if "reason" in answer else ""))


@app.command()
def verify(
    table_file: TableArg,
    samples: Annotated[int, typer.Option("--samples", help="Random off-grid points to check with the exact MPC "
                                         f"(at most {MAX_VERIFY_SAMPLES}).", min=1)] = 200,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the random points.")] = 0,
    tolerance: Annotated[float, typer.Option(
        "--tolerance", help="m/s: a lookup above the optimum by more than this is a violation (solver accuracy).")
    ] = 1e-6,
    certify: Annotated[bool, typer.Option(
        "--certify", help="Rewrite the file (atomically) with margin = safety factor x worst overshoot of the "
        "margin-free interpolant found at the samples, or the table's current margin if that is larger "
        "(certifying never lowers a margin; only a rebuild resets it).")] = False,
    safety_factor: Annotated[float, typer.Option("--safety-factor", help="Factor on the measured overshoot "
                                                 "for --certify (>= 1).")] = 2.0,
    workers: Annotated[int | None, typer.Option(
        "--workers", help=f"Processes solving the exact MPC (default: all cores; 1 runs in this process; at most "
        f"{MAX_WORKERS}).", show_default=False, min=1)] = None,
    json_out: JsonOption = False,
) -> None:
    """Solve the exact MPC at random points inside the grid and compare with the table's lookups.

    Reports violations (lookup above the optimum), the worst overshoot (m/s)
    and the conservatism (median lookup/optimum). Exit code 1 when there is a
    violation (after --certify: when one remains).
    """
    from impact.tables.build import default_workers
    from impact.tables.reader import Table
    from impact.tables.verify import certify as certify_file
    from impact.tables.verify import summarise, verify_table

    at_most("--samples", samples, MAX_VERIFY_SAMPLES, "", "one exact MPC solve each")
    at_most("--workers", workers, MAX_WORKERS, "processes")
    if certify and not (math.isfinite(safety_factor) and safety_factor >= 1.0):
        raise InputError(f"--safety-factor {safety_factor}: give a finite factor >= 1")
    if certify:  # --certify rewrites the table (through a symlink, keeping its mode): refuse now, not after the work
        from impact.atomic import check_output

        check_output(table_file, True)
    workers = default_workers() if workers is None else workers
    report, comparison = verify_table(table_file, samples, seed, tolerance, workers)
    out = report.to_dict()
    violations = report.violations + report.posture_violations
    report2 = None
    if certify:
        margin = certify_file(table_file, report, safety_factor)
        # the same points and optima, looked up in the rewritten file
        table = Table.open(table_file)
        looked = table.lookup(comparison.points)
        again = replace(comparison, lookup=looked.value.astype(float), status=looked.status)
        if comparison.posture is not None:  # and the moved postures, posture-checked
            p = comparison.posture
            checked = table.lookup_checked(p.points, np.where(p.solved[:, None], p.q, 0.0))
            again = replace(again, posture=replace(p, lookup=checked.value.astype(float), status=checked.status))
        report2 = summarise(table, again, seed, tolerance)
        out["certified_margin"] = margin
        out["after_certify"] = report2.to_dict()
        violations = report2.violations + report2.posture_violations
    if json_out:
        print_json(out)
    else:
        def ratios(r) -> str:
            if r.conservatism_median is None:
                return "n/a"
            return f"median {r.conservatism_median:.3f}, 5th percentile {r.conservatism_p05:.3f}"

        result_line(
            f"{table_file}: {report.samples} random points ({report.solved} solved, {report.unreachable} unreachable); "
            f"violations {report.violations} (tolerance {report.tolerance:g} m/s); worst overshoot "
            f"{report.worst_overshoot:+.6f} m/s; lookup/optimum {ratios(report)}"
            + (f"; postures moved within +-{report.posture_tolerance:.4g} rad: {report.posture_samples} accepted, "
               f"violations {report.posture_violations}, worst raw overshoot {report.posture_raw_worst_overshoot:+.6f} m/s"
               if report.posture_tolerance else "")
            + (f"; margin now {out['certified_margin']:.6g} m/s, violations after: {violations}, lookup/optimum "
               f"after: {ratios(report2)}" if report2 is not None else ""))
    if violations:
        raise typer.Exit(1)


@app.command()
def export(
    table_file: TableArg,
    csv: Annotated[Path | None, typer.Option("--csv", help="Write one row per node as CSV (- : stdout).",
                                             show_default=False)] = None,
    parquet: Annotated[Path | None, typer.Option(
        "--parquet", help="Write one row per node as Parquet, with the margin, spec and provenance in its "
        "metadata (- : stdout).", show_default=False)] = None,
    npz: Annotated[Path | None, typer.Option(
        "--npz", help="Write one array per column as NumPy .npz, with the same metadata (- : stdout).",
        show_default=False)] = None,
    force: ForceOption = False,
    json_out: JsonOption = False,
) -> None:
    """Export the nodes (axis coordinates, every channel, code names) for analysis in pandas or NumPy.

    The column v_safe_lookup_m_per_s is what the runtime lookup answers at each node: the certified margin
    applied (node value less the margin, never below 0; 0 where the status is not ok). Parquet and .npz also
    carry the margin, the grid spec and the provenance (input digests, package versions) as impact.* metadata.
    """
    from impact.atomic import check_outputs
    from impact.cli.common import file_outputs, is_std, write_stdout
    from impact.tables.export import export_table

    given = {fmt: path for fmt, path in (("csv", csv), ("parquet", parquet), ("npz", npz)) if path is not None}
    if len(given) != 1:
        raise InputError("give exactly one of --csv OUT, --parquet OUT or --npz OUT")
    (fmt, out), = given.items()
    outputs = check_outputs(file_outputs({f"--{fmt}": out}, json_out), force, inputs=[table_file])
    if is_std(out):
        rows = write_stdout(lambda p: export_table(table_file, p, fmt), f".{fmt}")
    else:
        with outputs.staged() as stage:
            rows = export_table(table_file, stage[out], fmt)
    if json_out:
        from impact.tables.reader import Table

        print_json({"output": str(out), "format": fmt, "rows": rows, "margin_m_per_s": Table.open(table_file).margin})
    elif not is_std(out):
        say(f"wrote {out}: {rows} rows")


@app.command()
def plot(
    table_file: TableArg,
    output: Annotated[Path, typer.Option("-o", "--output", help="Figure to write: PNG, PDF or SVG by the "
                                         "extension; - writes a PNG to stdout.", show_default=False)],
    channel: Annotated[str, typer.Option("--channel", help="Channel to draw (v_safe, v_max, effective_mass).")
                       ] = "v_safe",
    material: Annotated[str | None, typer.Option("--material", help="Material label to draw (default: the first).",
                                                 show_default=False)] = None,
    force: ForceOption = False,
    json_out: JsonOption = False,
) -> None:
    """Draw velocity maps over the workspace: one heat map over the first two axes per slice of the third."""
    from impact.atomic import check_outputs
    from impact.cli.common import file_outputs, is_std, write_stdout
    from impact.figure_files import figure_format
    from impact.tables.plot import plot_table

    if channel in ("binding", "status"):
        raise TableError(f"--channel {channel} holds codes; draw v_safe, v_max or effective_mass")
    outputs = check_outputs(file_outputs({"-o": output}, json_out), force, inputs=[table_file])
    fmt = figure_format(output, "-o")
    if is_std(output):
        write_stdout(lambda p: plot_table(table_file, p, channel=channel, material=material), ".png")
    else:
        with outputs.staged() as stage:
            plot_table(table_file, stage[output], channel=channel, material=material)
    if json_out:
        print_json({"output": str(output), "format": fmt, "channel": channel, "material": material})
    elif not is_std(output):
        say(f"wrote {output}")
