"""The CLI's conventions (docs/cli.md): --force overwrites, --f-des is the desired force, results on stdout,
--json everywhere, `-` for stdout/stdin, `python -m impact`, completion, figure formats, export metadata."""
from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import SAMPLE_LOGS, run_cli

from impact.material import Material, MaterialDocument, write_material
from impact.plan import Planner, PlanOptions
from impact.robot import READY_POSE
from impact.tables import Table

Q = ",".join(f"{v:.10f}" for v in READY_POSE)
DICE = ["--stiffness", "1000", "--damping", "20", "--max-penetration", "0.05"]
IMPACT = [sys.executable, "-m", "impact"]
PNG, PDF = b"\x89PNG\r\n\x1a\n", b"%PDF"
MARGIN = 0.0375  # m/s, written into a copy of the built table
GRID = """
[configuration]
x = { min = 0.40, max = 0.50, count = 3 }
y = { min = -0.05, max = 0.05, count = 2 }
z = { min = 0.20, max = 0.30, count = 2 }
[material]
files = ["dice.toml"]
[build]
interior = "none"
"""


def shell(*args: str, stdin: bytes | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    return subprocess.run([*IMPACT, *args], input=stdin, capture_output=True, env=env, timeout=300, check=False)


def commands():
    """(path, click command) of every leaf command of the application.

    Commands are resolved by name (as the command line does): a group imports a command's module on first use.
    """
    import typer.main

    from impact.cli.app import app

    out = []

    def walk(cmd, path):
        if hasattr(cmd, "list_commands"):
            ctx = typer.Context(cmd)
            for name in cmd.list_commands(ctx):
                walk(cmd.resolve_command(ctx, [name])[1], [*path, name])
        else:
            out.append((" ".join(path), cmd))

    walk(typer.main.get_command(app), [])
    return out


@pytest.fixture(scope="module")
def table(tmp_path_factory) -> Path:
    """A small built table, rewritten with a non-zero certified margin (as `verify --certify` would)."""
    from impact.tables.format import write_table

    tmp = tmp_path_factory.mktemp("conv")
    write_material(tmp / "dice.toml", MaterialDocument(Material("dice", 1000.0, 20.0, 0.05)))
    (tmp / "grid.toml").write_text(GRID)
    built = tmp / "built.table"
    r = run_cli("tables", "build", str(tmp / "grid.toml"), "-o", str(built), "--workers", "1", "--json")
    assert r.exit_code == 0, r.stderr
    t = Table.open(built)
    out = tmp / "t.table"
    write_table(out, t.axes, {c.name: np.array(t.channel(c.name)) for c in t.channels}, t.metadata,
                margin=MARGIN, units={c.name: c.unit for c in t.channels})
    return out


# -- names --------------------------------------------------------------------
def test_every_command_reports_with_json_and_force_only_overwrites():
    found = commands()
    assert {p for p, _ in found} >= {"identify", "plan", "tables build", "tables export", "tables plot", "logs info",
                                     "simulate impact", "simulate campaign", "robot impact"}
    for path, cmd in found:
        opts = {o: p for p in cmd.params for o in p.opts}
        assert "--json" in opts, f"{path} has no --json"
        assert "--overwrite" not in opts, path
        if "--force" in opts:  # a boolean flag that allows overwriting, never a number
            assert opts["--force"].is_flag and "verwrite" in (opts["--force"].help or ""), path
    with_f_des = {p for p, cmd in found if any("--f-des" in prm.opts for prm in cmd.params)}
    assert with_f_des == {"plan", "simulate impact", "simulate campaign", "robot impact"}


def test_help_lists_json_and_the_renamed_force(cli):
    for args in (["tables", "export"], ["tables", "plot"], ["logs", "info"], ["plan"]):
        r = cli(*args, "--help")
        assert r.exit_code == 0 and "--json" in r.stdout, args
    assert "--f-des" in cli("plan", "--help").stdout


def test_plan_f_des_is_the_force_target_of_the_secondary_qp(cli, robot):
    r = cli("plan", "--q", Q, *DICE, "--f-des", "30", "--json")
    assert r.exit_code == 0, r.stderr
    f_cli = np.asarray(json.loads(r.stdout)["trajectory"]["f"])
    ref = Planner(robot, PlanOptions(f_des=30.0)).solve(READY_POSE, Material("x", 1000.0, 20.0, 0.05))
    ref60 = Planner(robot, PlanOptions(f_des=60.0)).solve(READY_POSE, Material("x", 1000.0, 20.0, 0.05))
    assert np.allclose(f_cli, ref.trajectory.f, atol=1e-6)
    assert not np.allclose(f_cli, ref60.trajectory.f, atol=1e-3)  # the option reached the planner
    old = cli("plan", "--q", Q, *DICE, "--force", "30")  # the old spelling: --force is a flag now
    assert old.exit_code == 2 and "30" in old.stderr


# -- standard streams -----------------------------------------------------------
def test_logs_info_writes_its_result_to_stdout_and_simulate_info_is_a_deprecated_alias(tmp_path):
    log = SAMPLE_LOGS / "soft_soft.mcap"
    target = tmp_path / "summary.txt"
    with open(target, "wb") as fh:
        r = subprocess.run([*IMPACT, "logs", "info", str(log)], stdout=fh, stderr=subprocess.PIPE, check=False,
                           env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])})
    assert r.returncode == 0 and r.stderr == b""
    text = target.read_text()
    from impact.logs.summary import summarize_log

    for topic in summarize_log(log).topics:  # every topic of the log, counted by the library
        assert topic.name in text and str(topic.count) in text
    alias = shell("simulate", "info", str(log))
    assert alias.returncode == 0 and alias.stdout.decode() == text
    assert "deprecated" in alias.stderr.decode() and "impact logs info" in alias.stderr.decode()
    as_json = shell("logs", "info", str(log), "--json")
    assert json.loads(as_json.stdout) == summarize_log(log).as_dict() | json.loads(as_json.stdout)


def test_tables_inspect_and_lookup_results_on_stdout_progress_on_stderr(table, cli):
    r = cli("tables", "lookup", str(table), "--position", "0.45,0,0.25", "--material", "dice", "--json")
    assert r.exit_code == 0 and r.stderr == ""
    want = Table.open(table).lookup_one(np.array([0.45, 0.0, 0.25, 0.0])).value
    assert json.loads(r.stdout)["v_safe"] == pytest.approx(float(want), abs=1e-7)
    text = cli("tables", "inspect", str(table))
    assert text.exit_code == 0 and f"margin {MARGIN:.6g} m/s" in text.stdout and text.stderr == ""


# -- `-` ----------------------------------------------------------------------------
def test_dash_writes_exports_and_figures_to_stdout(table, tmp_path):
    csv = shell("tables", "export", str(table), "--csv", "-")
    assert csv.returncode == 0, csv.stderr
    assert run_cli("tables", "export", str(table), "--csv", str(tmp_path / "t.csv")).exit_code == 0
    assert csv.stdout == (tmp_path / "t.csv").read_bytes()
    npz = shell("tables", "export", str(table), "--npz", "-")
    with np.load(io.BytesIO(npz.stdout)) as data:
        assert data["v_safe_lookup_m_per_s"].size == 12
    fig = shell("tables", "plot", str(table), "-o", "-")
    assert fig.returncode == 0 and fig.stdout.startswith(PNG) and b"wrote" not in fig.stderr
    assert not list(Path.cwd().glob("-"))  # no file named '-'
    both = shell("tables", "export", str(table), "--csv", "-", "--json")
    assert both.returncode == 2 and b"standard output" in both.stderr
    for args in (["simulate", "logs", "-o", "-"], ["tables", "build", str(table.parent / "grid.toml"), "-o", "-"]):
        refused = run_cli(*args)  # outputs that are files or folders only: `-` is refused, not a file named '-'
        assert refused.exit_code == 2 and "cannot go to standard output" in refused.stderr, args
        assert not Path("-").exists()


def test_identify_to_stdout_pipes_into_plan_from_stdin(tmp_path):
    log = str(SAMPLE_LOGS / "foam.csv")
    ident = shell("identify", log, "--max-penetration", "0.05", "-o", "-")
    assert ident.returncode == 0, ident.stderr
    assert b"k =" in ident.stderr or b"stiffness" in ident.stderr  # the fit's report moved to stderr
    assert run_cli("identify", log, "--max-penetration", "0.05", "-o", str(tmp_path / "m.toml")).exit_code == 0
    assert ident.stdout == (tmp_path / "m.toml").read_bytes()
    piped = shell("plan", "--q", Q, "--material", "-", "--json", stdin=ident.stdout)
    from_file = run_cli("plan", "--q", Q, "--material", str(tmp_path / "m.toml"), "--json")
    assert piped.returncode == 0, piped.stderr
    assert json.loads(piped.stdout)["v_max"] == pytest.approx(json.loads(from_file.stdout)["v_max"], rel=1e-12)


# -- figures ------------------------------------------------------------------------
def test_figures_are_in_the_format_their_extension_names(table, tmp_path, cli):
    for ext in ("png", "pdf", "svg"):
        out = tmp_path / f"map.{ext}"
        assert cli("tables", "plot", str(table), "-o", str(out)).exit_code == 0
        data = out.read_bytes()
        if ext == "png":
            assert data.startswith(PNG)
        elif ext == "pdf":
            assert data.startswith(PDF)
        else:
            root = ET.fromstring(data)  # well-formed XML whose root is an SVG element with drawn paths
            assert root.tag == "{http://www.w3.org/2000/svg}svg"
            assert sum(1 for e in root.iter() if e.tag.endswith("path")) > 10
    plan_pdf = tmp_path / "plan.pdf"
    assert cli("plan", "--q", Q, *DICE, "--plot", str(plan_pdf)).exit_code == 0
    assert plan_pdf.read_bytes().startswith(PDF)
    bad = cli("plan", "--q", Q, *DICE, "--plot", str(tmp_path / "plan.jpg"))
    assert bad.exit_code == 2 and ".pdf" in bad.stderr and not (tmp_path / "plan.jpg").exists()


def test_figure_axes_carry_units_and_colour_keys(table, tmp_path, robot):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from impact.cli.plan_run import plot_plan
    from impact.tables.plot import plot_table

    seen = []
    real_savefig = plt.Figure.savefig

    def keep(fig, *a, **k):  # look at the figure as it is saved (the real savefig still writes the file)
        seen.append(fig)
        return real_savefig(fig, *a, **k)

    plt.Figure.savefig = keep
    try:
        plot_table(table, tmp_path / "m.svg")
        res = Planner(robot, PlanOptions()).solve(READY_POSE, Material("x", 1000.0, 20.0, 0.05))
        plot_plan(tmp_path / "p.svg", res, Material("x", 1000.0, 20.0, 0.05), 60.0, False)
        r = run_cli("identify", str(SAMPLE_LOGS / "foam.csv"), "--max-penetration", "0.05", "--plot",
                    str(tmp_path / "fit.svg"))
        assert r.exit_code == 0, r.stderr
    finally:
        plt.Figure.savefig = real_savefig
    heat, plan, fit = seen
    fit_axes = [ax for ax in fit.axes if ax.get_label() != "<colorbar>"]
    assert [ax.get_ylabel() for ax in fit.axes if ax.get_label() == "<colorbar>"] == ["contact segment (index)"]
    assert fit_axes[0].get_xlabel() == "z (mm)" and fit_axes[0].get_zlabel() == "f (N)"
    assert fit_axes[1].get_xlabel() == "time (s)" and "(N)" in fit_axes[1].get_ylabel()
    assert all(ax.get_legend() is not None for ax in fit_axes)
    colorbar_labels = [ax.get_ylabel() for ax in heat.axes if ax.get_label() == "<colorbar>"]
    assert colorbar_labels == ["v_safe (m/s)"]
    for ax in heat.axes:
        if ax.get_label() != "<colorbar>" and ax.axison:
            assert "(m)" in ax.get_xlabel() and "(m)" in ax.get_ylabel()
    for ax in plan.axes:
        assert "(" in ax.get_ylabel() and ax.get_legend() is not None
    assert plan.axes[-1].get_xlabel() == "time after contact (s)"


# -- export ---------------------------------------------------------------------------
def test_parquet_and_npz_exports_keep_margin_spec_and_provenance(table, tmp_path, cli):
    import pyarrow.parquet as pq

    t = Table.open(table)
    pq_path, npz_path = tmp_path / "t.parquet", tmp_path / "t.npz"
    r = cli("tables", "export", str(table), "--parquet", str(pq_path), "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["margin_m_per_s"] == pytest.approx(MARGIN)
    assert cli("tables", "export", str(table), "--npz", str(npz_path)).exit_code == 0
    meta = {k.decode(): v.decode() for k, v in pq.read_schema(pq_path).metadata.items()}
    assert json.loads(meta["impact.spec"]) == json.loads(json.dumps(t.metadata["spec"]))
    prov = json.loads(meta["impact.provenance"])
    versions = prov["inputs"]["versions"]["value"]
    for package in ("pin", "casadi", "daqp"):
        from importlib import metadata

        assert f"{package} {metadata.version(package)}" in versions
    assert json.loads(meta["impact.margin_m_per_s"]) == pytest.approx(MARGIN)
    frame = pq.read_table(pq_path).to_pandas()
    # the margin applied: each row's lookup column is what the runtime reader answers at that node
    points = np.column_stack([frame["x_m"], frame["y_m"], frame["z_m"], frame["material_index"]])
    looked = t.lookup(points)
    assert np.array_equal(frame["v_safe_lookup_m_per_s"].to_numpy(), looked.value.astype(float))
    ok = frame["status_name"] == "ok"
    assert np.allclose(frame.loc[ok, "v_safe_m_per_s"] - frame.loc[ok, "v_safe_lookup_m_per_s"], MARGIN, atol=1e-6)
    with np.load(npz_path) as data:  # no pickles: loads with numpy's default allow_pickle=False
        assert json.loads(str(data["impact.spec"])) == json.loads(meta["impact.spec"])
        assert np.array_equal(data["v_safe_lookup_m_per_s"], frame["v_safe_lookup_m_per_s"].to_numpy())
        assert list(data["material"]) == list(frame["material"])
    csv = pd.read_csv(io.StringIO(shell("tables", "export", str(table), "--csv", "-").stdout.decode()))
    assert np.allclose(csv["v_safe_lookup_m_per_s"], frame["v_safe_lookup_m_per_s"], atol=1e-8)


# -- entry points --------------------------------------------------------------------------
def test_python_dash_m_impact_and_shell_completion():
    from impact import __version__

    r = shell("--version")
    assert r.returncode == 0 and r.stdout.decode().strip() == f"impact {__version__}"
    env = {**os.environ, "_IMPACT_COMPLETE": "complete_bash", "COMP_WORDS": "impact tables exp", "COMP_CWORD": "2",
           "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    done = subprocess.run([*IMPACT], env=env, capture_output=True, timeout=60, check=False)
    assert done.returncode == 0 and done.stdout.decode().split() == ["export"]
    assert "--show-completion" in shell("--help").stdout.decode()
