"""`impact tables` commands end to end through the real entry point."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from impact.material import Material, MaterialDocument, write_material
from impact.tables import Status, Table

GRID = """
[configuration]
x = { min = 0.40, max = 0.50, count = 2 }
y = { min = -0.05, max = 0.05, count = 2 }
z = { min = 0.20, max = 0.30, count = 2 }
[material]
files = ["dice.toml", "sponge.toml"]
[build]
interior = "centres"
"""


def run_cli(*args: str):
    """``impact ARGS`` in-process (the ``cli`` fixture, usable from a module-scoped fixture)."""
    import io
    from contextlib import redirect_stderr, redirect_stdout
    from types import SimpleNamespace

    from impact.cli.app import main

    out, err, code = io.StringIO(), io.StringIO(), 0
    with redirect_stdout(out), redirect_stderr(err):
        try:
            main(list(args))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return SimpleNamespace(exit_code=code, stdout=out.getvalue(), stderr=err.getvalue())


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("cli")
    write_material(tmp / "dice.toml", MaterialDocument(Material("dice", 1000.0, 20.0, 0.05)))
    write_material(tmp / "sponge.toml", MaterialDocument(Material("sponge", 300.0, 8.0, 0.03)))
    (tmp / "grid.toml").write_text(GRID)
    out = tmp / "t.tbl"
    result = run_cli("tables", "build", str(tmp / "grid.toml"), "-o", str(out), "--workers", "1", "--json")
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["complete"] and summary["nodes"] == 16 and summary["samples"] == 2 * (8 + 1)
    return out


def test_build_refuses_an_existing_output_and_stops_resumably(built, cli):
    again = cli("tables", "build", str(built.parent / "grid.toml"), "-o", str(built))
    assert again.exit_code == 2 and "--force" in again.stderr
    part = built.parent / "part.tbl"
    stopped = cli("tables", "build", str(built.parent / "grid.toml"), "-o", str(part), "--workers", "1",
                  "--max-chunks", "0")
    assert stopped.exit_code == 3 and "resume" in stopped.stderr and not part.exists()
    robust = cli("tables", "build", str(built.parent / "grid.toml"), "-o", str(built.parent / "r.tbl"), "--robust")
    assert robust.exit_code == 2 and "95 %" in robust.stderr  # these materials have no intervals


def test_inspect_json(built, cli):
    r = cli("tables", "inspect", str(built), "--json")
    assert r.exit_code == 0
    info = json.loads(r.stdout)
    assert [a["name"] for a in info["axes"]] == ["x", "y", "z", "material"]
    assert info["axes"][3]["labels"] == ["dice", "sponge"]
    assert info["summary"]["status_counts"] == {"ok": 16}
    assert info["metadata"]["planner"]["horizon"] == 20 and info["margin_m_per_s"] == 0.0
    text = cli("tables", "inspect", str(built))
    assert text.exit_code == 0 and "conservative rule" in text.stdout


def test_lookup_goes_through_the_runtime_reader(built, cli):
    r = cli("tables", "lookup", str(built), "--position", "0.43,0.01,0.27", "--material", "sponge", "--json")
    assert r.exit_code == 0, r.stderr
    answer = json.loads(r.stdout)
    direct = Table.open(built).lookup(np.array([[0.43, 0.01, 0.27, 1.0]]))
    assert answer["status"] == "ok" and answer["v_safe"] == float(direct.value[0]) > 0
    out = json.loads(cli("tables", "lookup", str(built), "--position", "0.9,0,0.27", "--material", "dice",
                         "--json").stdout)
    assert out["v_safe"] == 0.0 and out["status_code"] == Status.OUT_OF_RANGE
    bad = cli("tables", "lookup", str(built), "--position", "0.43,0,0.27", "--material", "glass")
    assert bad.exit_code == 2 and "glass" in bad.stderr and "Traceback" not in bad.stderr
    wrong = cli("tables", "lookup", str(built), "--position", "0.43,0,0.27", "--stiffness", "1000",
                "--damping", "20", "--max-penetration", "0.05")
    assert wrong.exit_code == 2 and "--material" in wrong.stderr


def test_verify_json(built, cli):
    r = cli("tables", "verify", str(built), "--samples", "10", "--json")
    assert r.exit_code == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["violations"] == 0 and report["solved"] == 10
    assert 0.0 < report["conservatism_median"] <= 1.0 and report["worst_overshoot"] <= 1e-6
    copy = built.parent / "certified.tbl"
    copy.write_bytes(built.read_bytes())
    r = cli("tables", "verify", str(copy), "--samples", "6", "--certify", "--workers", "1", "--json")
    assert r.exit_code == 0, r.stderr
    done = json.loads(r.stdout)
    assert done["certified_margin"] == 2.0 * max(0.0, done["raw_worst_overshoot"])
    assert Table.open(copy).metadata["certification"]["samples"] == 6
    assert done["after_certify"]["violations"] == 0


def test_export_csv_and_parquet(built, cli, tmp_path):
    table = Table.open(built)
    r = cli("tables", "export", str(built), "--csv", str(tmp_path / "t.csv"))
    assert r.exit_code == 0, r.stderr
    frame = pd.read_csv(tmp_path / "t.csv")
    assert len(frame) == 16 and set(frame["material"]) == {"dice", "sponge"}
    np.testing.assert_allclose(frame["v_safe_m_per_s"].to_numpy(), table.channel("v_safe").reshape(-1), rtol=1e-7)
    r = cli("tables", "export", str(built), "--parquet", str(tmp_path / "t.parquet"))
    assert r.exit_code == 0
    parquet = pd.read_parquet(tmp_path / "t.parquet")
    np.testing.assert_array_equal(parquet["v_safe_m_per_s"].to_numpy(), table.channel("v_safe").reshape(-1))
    assert (parquet["x_m"].to_numpy() == frame["x_m"].to_numpy()).all()
    both = cli("tables", "export", str(built), "--csv", "a.csv", "--parquet", "b.parquet")
    assert both.exit_code == 2


def test_plot_writes_a_png(built, cli, tmp_path):
    png = tmp_path / "map.png"
    r = cli("tables", "plot", str(built), "-o", str(png), "--material", "sponge")
    assert r.exit_code == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = cli("tables", "plot", str(built), "-o", str(png))
    assert again.exit_code == 2  # exists, no --force


def test_help_teaches_units(cli):
    r = cli("tables", "lookup", "--help")
    assert r.exit_code == 0 and "N/m" in r.stdout and "m/s" in r.stdout
