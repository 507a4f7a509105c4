"""Problem-file validation: every error names the key, the value and what is allowed."""

import re
from pathlib import Path

import pytest

from sccopt.errors import ProblemFileError
from sccopt.scenario import load_problem, parse_problem
from sccopt.scenario.problem import documented_keys

ROOT = Path(__file__).resolve().parents[1]

MINIMAL = """
name = "t"
[period]
start = "2013-07-08"
days = 1
[weather]
file = "pvlib:723170TYA.CSV"
[buildings]
[[buildings.group]]
archetype = "medium_office"
count = 2
[[controller]]
name = "thermostat"
type = "thermostat"
"""


def test_minimal_problem_gets_defaults():
    spec = parse_problem(MINIMAL)
    assert spec.period["warmup_days"] == 2.0
    assert spec.schedule["occupied_setpoint_c"] == 22.22
    assert spec.simulation["plant_step_s"] == 60.0
    assert spec.groups[0]["randomize"] is True
    assert spec.controllers[0]["step_s"] is None


@pytest.mark.parametrize(
    "old, new, match",
    [
        ('days = 1', 'dayz = 1', r"period\.dayz is not a known key; allowed in \[period\]: start, days"),
        ('days = 1\n', '', r"period\.days is missing"),
        ('days = 1', 'days = "one"', r"period\.days = 'one' is not a number"),
        ('days = 1', 'days = -1', r"period\.days = -1 is not allowed; a value > 0"),
        ('type = "thermostat"', 'type = "fuzzy"',
         r"controller\[0\]\.type = 'fuzzy' is not known; allowed: thermostat, lp_mpc"),
        ('count = 2', 'count = 0', r"buildings\.group\[0\]\.count = 0 is out of range"),
        ('start = "2013-07-08"', 'start = "July 8"', r"period\.start = 'July 8' is not allowed; an ISO date"),
        ('name = "t"', 'nmae = "t"', r"nmae is not a known key"),
        ('[[controller]]\nname = "thermostat"\ntype = "thermostat"\n', '', r"controller is missing"),
    ],
)
def test_bad_keys_are_named(old, new, match):
    assert old in MINIMAL
    with pytest.raises(ProblemFileError, match=match):
        parse_problem(MINIMAL.replace(old, new))


def test_schedule_and_plant_step_cross_checks():
    with pytest.raises(ProblemFileError, match="occupied_start = '19:00' is not before"):
        parse_problem(MINIMAL + '[schedule]\noccupied_start = "19:00"\noccupied_end = "07:00"\n')
    with pytest.raises(ProblemFileError, match="plant_step_s = 7.0 does not divide a day"):
        parse_problem(MINIMAL + "[simulation]\nplant_step_s = 7\n")
    with pytest.raises(ProblemFileError, match="occupied_days contains 'funday'"):
        parse_problem(MINIMAL + '[schedule]\noccupied_days = ["mon", "funday"]\n')
    with pytest.raises(ProblemFileError, match="report.baseline = 'nope' is not a controller"):
        parse_problem(MINIMAL + '[report]\nbaseline = "nope"\n')
    with pytest.raises(ProblemFileError, match="'thermostat' is used twice"):
        parse_problem(MINIMAL + '[[controller]]\nname = "thermostat"\ntype = "thermostat"\n')


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(ProblemFileError, match="not valid TOML"):
        parse_problem("name = ")
    with pytest.raises(ProblemFileError, match="does not exist"):
        load_problem(tmp_path / "nope.toml")


def test_shipped_problems_validate():
    assert load_problem(None).name == "default"
    from sccopt.grid.problem import is_grid_problem, load_grid_problem

    for path in sorted((ROOT / "problems").glob("*.toml")):
        loader = load_grid_problem if is_grid_problem(path.read_text()) else load_problem
        assert loader(path).name == path.stem


def test_every_key_is_documented_in_problems_readme():
    text = (ROOT / "problems" / "README.md").read_text()
    missing = [k for k in documented_keys() if not re.search(rf"`{re.escape(k)}`", text)]
    assert not missing, f"problems/README.md does not document: {missing}"
