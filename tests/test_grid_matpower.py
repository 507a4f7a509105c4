"""MATPOWER reader: comments, commas, continuations, dynamics TOML, malformed matrices."""

from pathlib import Path

import numpy as np
import pytest

from sccopt.errors import SccoptInputError
from sccopt.grid.matpower import MACHINE_DEFAULTS, parse_matpower, read_matpower

DATA = Path(__file__).parent / "data"


def test_three_bus_case_is_read():
    net = read_matpower(DATA / "grid_three_bus.m")
    assert net.bus_numbers.tolist() == [10, 20, 30]
    assert net.reference_bus == 10
    assert net.buses[2].pd_mw == 150.0
    # the out-of-service branch and generator are dropped; the continued row is joined
    assert [(ln.from_bus, ln.to_bus, ln.x) for ln in net.lines] == [(10, 20, 0.1), (20, 30, 0.2), (10, 30, 0.25)]
    assert [g.bus for g in net.generators] == [10, 20]
    # quadratic and linear polynomial costs
    assert net.generators[0].cost == (0.01, 10.0, 100.0)
    assert net.generators[1].cost == (0.0, 20.0, 0.0)


def test_dynamics_toml_beside_the_case_and_defaults():
    g1, g2 = read_matpower(DATA / "grid_three_bus.m").generators
    assert (g1.inertia_s, g1.transient_reactance_pu, g1.droop_pu, g1.damping_pu) == (10.0, 0.1, 0.04, 1.0)
    # generator 2 (mBase 100 = baseMVA) takes the machine defaults, damping from [defaults]
    assert g2.inertia_s == MACHINE_DEFAULTS["inertia_s"]
    assert g2.transient_reactance_pu == MACHINE_DEFAULTS["transient_reactance_pu"]
    assert g2.damping_pu == 1.0


def test_defaults_scale_with_the_machine_base(tmp_path):
    case = tmp_path / "c.m"
    case.write_text((DATA / "grid_three_bus.m").read_text())
    g1 = read_matpower(case).generators[0]  # no dynamics file beside this copy; mBase = 200 MVA
    assert g1.inertia_s == pytest.approx(MACHINE_DEFAULTS["inertia_s"] * 2)
    assert g1.transient_reactance_pu == pytest.approx(MACHINE_DEFAULTS["transient_reactance_pu"] / 2)
    assert g1.droop_pu == pytest.approx(MACHINE_DEFAULTS["droop_pu"] / 2)


def test_ragged_matrix_names_matrix_and_line():
    with pytest.raises(SccoptInputError, match=r"grid_ragged.m line 7: mpc.bus row 3 has 12 entries"):
        read_matpower(DATA / "grid_ragged.m")


def test_non_numeric_entry_names_matrix_line_and_token():
    with pytest.raises(SccoptInputError, match=r"line 6: mpc.bus has a non-numeric entry 'fifty'"):
        read_matpower(DATA / "grid_nonnumeric.m")


def test_missing_matrix_and_unclosed_bracket():
    with pytest.raises(SccoptInputError, match="mpc.branch is missing"):
        parse_matpower("mpc.baseMVA = 100;\nmpc.bus = [1 3 0 0 0 0 1 1 0 1 1 1 1];\nmpc.gen = [1 0 0 0 0 1 1 1 1 0];")
    with pytest.raises(SccoptInputError, match=r"line 2: mpc.bus = \[ is never closed"):
        parse_matpower("mpc.baseMVA = 100;\nmpc.bus = [\n 1 3 0 0 0 0 1 1 0 1 1 1 1;\n")


def test_dynamics_with_a_wrong_bus_or_key(tmp_path):
    case = tmp_path / "c.m"
    case.write_text((DATA / "grid_three_bus.m").read_text())
    dyn = tmp_path / "d.toml"
    dyn.write_text("[[generator]]\nbus = 10\n[[generator]]\nbus = 30\n")
    with pytest.raises(SccoptInputError, match=r"generator\[1\].bus = 30 but generator 2 of the case is at bus 20"):
        read_matpower(case, dyn)
    dyn.write_text("[[generator]]\ninertia = 3.0\n[[generator]]\n")
    with pytest.raises(SccoptInputError, match=r"generator\[0\].inertia is not a known key"):
        read_matpower(case, dyn)
    dyn.write_text("[[generator]]\ninertia_s = -3.0\n[[generator]]\n")
    with pytest.raises(SccoptInputError, match=r"generator\[0\].inertia_s = -3.0 is not allowed"):
        read_matpower(case, dyn)


def write_matpower(path: Path, case: dict) -> None:
    """A MATPOWER text file from a pypower case dict (tab-separated rows, a comment per row)."""
    parts = ["function mpc = written", f"mpc.baseMVA = {case['baseMVA']!r};"]
    for name in ("bus", "gen", "branch", "gencost"):
        rows = "\n".join("\t" + "\t".join(repr(float(v)) for v in row) + ";\t% row" for row in case[name])
        parts.append(f"mpc.{name} = [\n{rows}\n];")
    path.write_text("\n".join(parts) + "\n")


def test_a_written_pypower_case_reads_back(tmp_path):
    pypower = pytest.importorskip("pypower.api", reason="pypower is a test-only dependency (pip install pypower)")
    case = pypower.case30()
    write_matpower(tmp_path / "case30.m", case)
    net = read_matpower(tmp_path / "case30.m")
    assert net.n_bus == case["bus"].shape[0] and len(net.lines) == case["branch"].shape[0]
    assert np.allclose([ln.x for ln in net.lines], case["branch"][:, 3])
    assert np.allclose([g.pg_mw for g in net.generators], case["gen"][:, 1])
