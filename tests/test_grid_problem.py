"""Grid problem files: validation, the shipped problem, HDF5 round trip, summary, figures, docs."""

import json
import re
from pathlib import Path

import h5py
import numpy as np
import pytest

from sccopt.errors import ProblemFileError
from sccopt.grid.problem import GRID_SECTIONS, GRID_TOP, is_grid_problem, load_grid_problem, parse_grid_problem
from sccopt.grid.run import (
    format_grid_summary,
    grid_summary,
    load_grid_results,
    plot_grid_results,
    run_grid_problem,
    write_grid_results,
)

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "problems" / "case9_load_step.toml"
MINIMAL = 'name = "t"\n[grid]\ncase = "case9"\n'


@pytest.mark.parametrize("extra, message", [
    ("[grid]\ncase = \"case9\"\nfrequencies = 2\n", r"grid.frequencies is not a known key; allowed in \[grid\]"),
    ("[grid]\ncase = \"case99\"\n", r"grid.case = 'case99' is not known; allowed: case9"),
    ("[grid]\nfrequency_sensitivity = -1.0\n", r"grid.frequency_sensitivity = -1.0 is out of range"),
    ("[grid]\n[simulation]\nmethod = \"rk4\"\n", r"simulation.method = 'rk4' is not known; allowed: bdf"),
    ("[grid]\n[simulation]\norder = 7\n", r"simulation.order = 7 is out of range; allowed: 1 to 6"),
    ("[grid]\n[simulation]\nstep_s = 0\n", r"simulation.step_s = 0 is not allowed; a value > 0"),
    ("[grid]\n[governor]\ndroop = \"5%\"\n", r"governor.droop = '5%' is not a number"),
    ("[grid]\n[[disturbance]]\nbus = 42\nstep_mw = 1.0\n", r"disturbance\[0\].bus = 42 does not exist"),
    ("[grid]\n[[disturbance]]\nbus = 5\n", r"disturbance\[0\].step_mw is missing"),
    ("[grid]\n[[disturbance]]\nbus = 5\nstep_mw = 1.0\ntime_s = 99.0\n", r"disturbance\[0\].time_s = 99.0"),
    ("[grid]\ncase = \"missing.m\"\n", r"grid.case = 'missing.m'.*does not exist"),
])
def test_bad_keys_name_key_value_and_allowed(extra, message):
    with pytest.raises(ProblemFileError, match=message):
        parse_grid_problem('name = "t"\n' + extra)


def test_missing_name_and_grid_table():
    with pytest.raises(ProblemFileError, match="name is missing"):
        parse_grid_problem("[grid]\n")
    with pytest.raises(ProblemFileError, match="grid is missing"):
        parse_grid_problem('name = "t"\n')


def test_is_grid_problem():
    assert is_grid_problem(MINIMAL)
    assert not is_grid_problem(MINIMAL + "[buildings]\n")
    assert not is_grid_problem('name = "t"\n[period]\n')


def test_a_matpower_case_relative_to_the_problem_file(tmp_path):
    data = ROOT / "tests" / "data"
    (tmp_path / "p.toml").write_text(f'name = "p"\n[grid]\ncase = "{data / "grid_three_bus.m"}"\nbase_mva = 200.0\n'
                                     '[governor]\ndroop = 0.08\n')
    problem = load_grid_problem(tmp_path / "p.toml")
    assert problem.network.base_mva == 200.0
    assert [g.droop_pu for g in problem.network.generators] == [0.08, 0.08]
    assert problem.network.generators[0].inertia_s == pytest.approx(10.0 / 2)  # rebased from 100 MVA


def test_shipped_problem_runs_and_round_trips(tmp_path):
    results = run_grid_problem(SHIPPED)
    assert results.time[-1] == pytest.approx(30.0) and results.bus_angle.shape == (601, 9)
    path = write_grid_results(tmp_path / "grid.h5", results)
    assert [p.name for p in tmp_path.iterdir()] == ["grid.h5"]  # no temporary file left
    with h5py.File(path) as f:
        assert f.attrs["kind"] == "grid" and f.attrs["problem_toml"] == SHIPPED.read_text()
        assert "sccopt_version" in f.attrs
        assert f["grid/bus/frequency_deviation"].attrs["units"] == "rad/s"
        assert f["grid/generator/mechanical_power"].attrs["units"] == "pu"
    back = load_grid_results(path)
    assert np.array_equal(back.bus_omega, results.bus_omega)
    assert back.load_steps == [{"bus": 5, "step_mw": 10.0, "time_s": 1.0}]
    summary = grid_summary(back)
    json.dumps(summary)
    # governors on: the closed-form steady state in Hz, ω_ss/2π = −ΔP·f_s / (ΣD + ΣF_D + Σ1/R)
    expected_hz = -0.1 * 60 / (13.1 + 1.5 * 3.15 + 60)
    assert summary["coi"]["steady_state_deviation_hz"] == pytest.approx(expected_hz, rel=1e-3)
    assert summary["coi"]["nadir_hz"] < 60 + expected_hz
    text = format_grid_summary(summary)
    assert "centre of inertia" in text and "nadir" in text
    figures = plot_grid_results(back, tmp_path)
    assert len(figures) == 3 and all(p.stat().st_size > 10_000 for p in figures)


def test_load_refuses_other_files(tmp_path):
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f.attrs["kind"] = "buildings"
    with pytest.raises(Exception, match="'grid' is required"):
        load_grid_results(tmp_path / "other.h5")


def test_every_key_is_documented():
    text = (ROOT / "docs" / "grid.md").read_text()
    keys = [k for k, v in GRID_TOP.items() if v.kind not in ("table", "list[table]")]
    keys += [f"{section}.{k}" for section, table in GRID_SECTIONS.items() for k in table]
    missing = [k for k in keys if f"`{k}`" not in text]
    assert not missing, missing


def test_docs_example_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "grid.md").read_text(), flags=re.S)
    assert blocks
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "grid.md", "exec"), namespace)  # noqa: S102
    out = capsys.readouterr().out
    assert "closed form" in out and (tmp_path / "example.h5").exists()
