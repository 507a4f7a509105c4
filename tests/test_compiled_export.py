"""Compiled-solver export: generated C built, loaded back and checked against independent solvers.

Truths: scipy's ``linprog`` (HiGHS, a separate build from CasADi's) for the LP, the ``osqp`` Python
package (a separate OSQP build, polished to 1e-10) for the QP, and the same CasADi Function
evaluated in-process for the compiled-vs-interpreted comparison. One compile per backend and
problem (module-scoped).
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
import tempfile
from datetime import datetime
from pathlib import Path

import casadi as ca
import numpy as np
import osqp
import pytest
import scipy.optimize
import scipy.sparse as sp

from sccopt.codegen import (
    EXPORTABLE_BACKENDS,
    BuildError,
    CompiledSolver,
    export_compiled,
    load_compiled,
    solver_function,
)
from sccopt.codegen.demo import one_building_mpc
from sccopt.errors import SccoptInputError

ROOT = Path(__file__).resolve().parents[1]
HOURS = 8
GAMMA = 0.5  # $/K² of the QP's comfort term
X0_OTHER = (26.5, 25.5)  # another MPC step's initial state, °C


@pytest.fixture(scope="module")
def problems():
    return {"lp": one_building_mpc(HOURS), "qp": one_building_mpc(HOURS, comfort_weight=GAMMA)}


@pytest.fixture(scope="module")
def exports(problems, tmp_path_factory):
    """Every exportable backend × {LP, QP}: (directory, loaded solver)."""
    out = {}
    for backend in EXPORTABLE_BACKENDS:
        for kind, problem in problems.items():
            directory = tmp_path_factory.mktemp(f"{backend}_{kind}")
            export_compiled(problem, directory, backend)
            out[backend, kind] = directory, load_compiled(directory)
    return out


def _bounds(lb, ub):
    return [(None if np.isinf(lo) else lo, None if np.isinf(hi) else hi) for lo, hi in zip(lb, ub, strict=True)]


def _linprog(problem):
    res = scipy.optimize.linprog(problem.q, A_eq=problem.A, b_eq=problem.l, bounds=_bounds(problem.lb, problem.ub),
                                 method="highs")
    assert res.status == 0
    return res.x, res.fun + problem.offset


def _osqp_python(problem):
    form = problem.osqp_form()
    c = lambda m: sp.csc_matrix((m.data, m.indices.astype(np.int32), m.indptr.astype(np.int32)), shape=m.shape)  # noqa: E731
    solver = osqp.OSQP()
    solver.setup(c(form["P"]), form["q"], c(form["A"]), form["l"], form["u"], verbose=False, eps_abs=1e-10,
                 eps_rel=1e-10, polishing=True, max_iter=200000)
    res = solver.solve(raise_error=False)
    assert res.info.status == "solved" and res.info.status_polish == 1
    return res.x, problem.objective(res.x)


def _reference(problem):
    return _linprog(problem) if problem.is_lp else _osqp_python(problem)


def test_demo_problem_shapes(problems):
    lp, qp = problems["lp"], problems["qp"]
    assert (lp.n_variables, lp.n_rows) == (3 * HOURS, 2 * HOURS)
    assert lp.is_lp and not qp.is_lp
    # the QP adds γ (T_zone − 23)² per step: at y with every zone at 23 °C it adds nothing
    y = np.zeros(lp.n_variables)
    y[HOURS + 1::2] = 23.0
    assert qp.objective(y) == pytest.approx(lp.objective(y), abs=1e-9)


@pytest.mark.parametrize("backend", EXPORTABLE_BACKENDS)
@pytest.mark.parametrize("kind", ["lp", "qp"])
def test_compiled_solves_to_the_independent_solution(exports, problems, backend, kind):
    problem = problems[kind]
    y_ref, objective_ref = _reference(problem)
    result = exports[backend, kind][1].solve()
    assert result.success and result.feasible, result.message
    assert result.objective == pytest.approx(objective_ref, rel=1e-6)
    np.testing.assert_allclose(result.y, y_ref, atol=1e-6)
    assert result.violation <= 1e-6 and abs(result.reported_violation - result.violation) <= 1e-9
    assert result.solve_time > 0


@pytest.mark.parametrize("backend", EXPORTABLE_BACKENDS)
@pytest.mark.parametrize("kind", ["lp", "qp"])
def test_new_initial_state_matches_in_process_and_reference(exports, problems, backend, kind):
    problem = problems[kind]
    nxt = one_building_mpc(HOURS, x0=X0_OTHER, comfort_weight=GAMMA if kind == "qp" else 0.0)
    assert (nxt.A != problem.A).nnz == 0 and not np.array_equal(nxt.l, problem.l)  # only vectors change
    result = exports[backend, kind][1].solve(l=nxt.l, u=nxt.u)
    assert result.success and result.feasible, result.message
    y_in, objective_in, _ = solver_function(problem, backend)(nxt.q, nxt.l, nxt.u, nxt.lb, nxt.ub)
    np.testing.assert_allclose(result.y, y_in.full().ravel(), atol=1e-6)
    assert result.objective == pytest.approx(float(objective_in), rel=1e-9)
    y_ref, objective_ref = _reference(nxt)
    np.testing.assert_allclose(result.y, y_ref, atol=1e-6)
    assert result.objective == pytest.approx(objective_ref, rel=1e-6)


@pytest.mark.parametrize("backend", EXPORTABLE_BACKENDS)
def test_infeasible_step_is_flagged(exports, problems, backend):
    no_cooling = problems["qp"].ub.copy()
    no_cooling[:HOURS] = 0.0  # the zone then cannot be held in 21–24 °C
    assert scipy.optimize.linprog(np.zeros(3 * HOURS), A_eq=problems["qp"].A, b_eq=problems["qp"].l,
                                  bounds=_bounds(problems["qp"].lb, no_cooling)).status == 2  # infeasible
    result = exports[backend, "qp"][1].solve(ub=no_cooling)
    assert not result.success and not result.feasible
    assert np.isnan(result.y).all() and "nonzero status" in result.message


def test_feasibility_is_checked_independently_of_the_library(exports, problems):
    """A library that 'succeeds' with y = 0 and claims no violation is still reported infeasible."""
    directory, real = exports["daqp", "qp"]
    n, m = problems["qp"].n_variables, problems["qp"].n_rows
    inputs = [ca.MX.sym(k, size) for k, size in zip("q l u lb ub".split(), (n, m, m, n, n), strict=True)]
    liar = ca.Function("liar", inputs, [ca.DM.zeros(n), ca.DM(0.0), ca.DM(0.0)])
    result = CompiledSolver(directory, real.manifest, liar, real.problem).solve()
    # y = 0 breaks x_1 = A_d x_0 + B_w w_0 (≈ 25 °C) and the comfort bounds (≥ 15 °C)
    assert result.success and not result.feasible and result.reported_violation == 0.0
    assert result.violation == pytest.approx(np.abs(problems["qp"].l).max(), rel=1e-12)
    assert "violates the constraints" in result.message


def test_manifest_records_the_build(exports, problems):
    directory, solver = exports["osqp", "qp"]
    data = json.loads((directory / "manifest.json").read_text())
    n, m = problems["qp"].n_variables, problems["qp"].n_rows
    assert data["backend"] == "osqp" and data["function_name"] == "sccopt_mpc_step"
    assert data["inputs"] == {"q": [n, 1], "l": [m, 1], "u": [m, 1], "lb": [n, 1], "ub": [n, 1]}
    assert data["outputs"] == {"y": [n, 1], "objective": [1, 1], "max_violation": [1, 1]}
    assert (data["n_variables"], data["n_rows"], data["is_lp"]) == (n, m, False)
    assert data["variable_names"] == list(problems["qp"].variable_names)
    assert {"-O2", "-fPIC", "-shared", "-losqp"} <= set(data["flags"]) and Path(data["compiler"]).exists()
    assert datetime.fromisoformat(data["created"]).tzinfo is not None
    assert data["sccopt_version"] and data["casadi_version"]
    for key in ("library", "source", "header", "defaults"):
        assert (directory / data[key]).is_file()
    assert "int sccopt_mpc_step(const casadi_real** arg" in (directory / data["header"]).read_text()
    assert solver.manifest.library == data["library"]


def test_libraries_load_without_ld_library_path(exports):
    """The rpath to CasADi's folder resolves libosqp/libhighs/libdaqp in a fresh process (no casadi import)."""
    paths = [str(exports[b, "lp"][0] / exports[b, "lp"][1].manifest.library) for b in ("osqp", "highs", "daqp")]
    code = "import ctypes, sys\nfor p in sys.argv[1:]: ctypes.CDLL(p)\nprint('loaded')"
    env = {"PATH": "/usr/bin:/bin"}
    done = subprocess.run([sys.executable, "-c", code, *paths], capture_output=True, text=True, env=env, timeout=60)
    assert done.returncode == 0 and "loaded" in done.stdout, done.stderr


def test_bad_vectors_are_rejected(exports):
    solver = exports["daqp", "lp"][1]
    with pytest.raises(SccoptInputError, match="q has 3 entries; 24 are required"):
        solver.solve(q=[1.0, 2.0, 3.0])
    with pytest.raises(SccoptInputError, match="l contains NaN"):
        solver.solve(l=np.full(2 * HOURS, np.nan))


def test_missing_compiler_is_an_input_error(problems, tmp_path, monkeypatch):
    with pytest.raises(SccoptInputError, match="'/nonexistent/cc'.*not found"):
        export_compiled(problems["lp"], tmp_path, compiler="/nonexistent/cc")
    monkeypatch.setenv("CC", "no-such-c-compiler-sccopt")
    with pytest.raises(SccoptInputError, match="no-such-c-compiler-sccopt.*CC environment variable"):
        export_compiled(problems["lp"], tmp_path)
    assert not (tmp_path / "manifest.json").exists()


def test_failed_compile_leaves_no_manifest(exports, problems, tmp_path):
    directory = tmp_path / "again"
    shutil.copytree(exports["daqp", "lp"][0], directory)
    with pytest.raises(BuildError, match="exited with status"):
        export_compiled(problems["lp"], directory, "daqp", compiler="false")  # a 'compiler' that always fails
    assert not (directory / "manifest.json").exists()
    with pytest.raises(SccoptInputError, match="no manifest.json"):
        load_compiled(directory)


@pytest.mark.parametrize(("backend", "match"), [
    ("ipqp", "cannot be exported.*qrqp, osqp, highs, daqp"),
    ("qpoases", "cannot be exported"),
    ("no_such_solver", "not a known CasADi conic plugin.*qrqp, osqp, highs, daqp"),
])
def test_non_exportable_backend(problems, tmp_path, backend, match):
    with pytest.raises(SccoptInputError, match=match):
        export_compiled(problems["lp"], tmp_path, backend)


def test_bad_name_and_options(problems, tmp_path):
    with pytest.raises(SccoptInputError, match="name='9lives' must be a C identifier"):
        export_compiled(problems["lp"], tmp_path, name="9lives")
    with pytest.raises(SccoptInputError, match="not accepted by CasADi's 'qrqp' conic"):
        export_compiled(problems["lp"], tmp_path, options={"no_such_option": 1})


def test_loading_broken_directories(exports, tmp_path):
    with pytest.raises(SccoptInputError, match="has no manifest.json"):
        load_compiled(tmp_path)
    source = exports["daqp", "qp"][0]
    corrupt = shutil.copytree(source, tmp_path / "corrupt")
    (corrupt / "manifest.json").write_text("{not json")
    with pytest.raises(SccoptInputError, match="is corrupt"):
        load_compiled(corrupt)
    manifest = json.loads((source / "manifest.json").read_text())
    no_library = shutil.copytree(source, tmp_path / "no_library")
    (no_library / manifest["library"]).unlink()
    with pytest.raises(SccoptInputError, match="which is missing"):
        load_compiled(no_library)
    junk = shutil.copytree(source, tmp_path / "junk")
    (junk / manifest["library"]).write_bytes(b"not a shared library")
    with pytest.raises(SccoptInputError, match="could not be loaded"):
        load_compiled(junk)
    wrong = shutil.copytree(source, tmp_path / "wrong_shapes")
    manifest["inputs"]["q"] = [99, 1]
    (wrong / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(SccoptInputError, match="the manifest says"):
        load_compiled(wrong)


def test_docs_example_runs(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # the example's mkdtemp() lands in tmp_path
    text = (ROOT / "docs" / "compiled.md").read_text()
    blocks = [b.split("```")[0] for b in text.split("```python\n")[1:]]
    assert blocks, "docs/compiled.md has no python example"
    exec(compile(blocks[0], "docs/compiled.md", "exec"), {})
    assert "same as in-process: True" in capsys.readouterr().out


def test_c_driver_from_docs(exports, problems, tmp_path):
    """The C example of docs/compiled.md, compiled against an exported library, solves like Python does."""
    text = (ROOT / "docs" / "compiled.md").read_text()
    driver = next(b.split("```")[0] for b in text.split("```c\n")[1:] if "int main" in b)
    (tmp_path / "main.c").write_text(driver)
    directory, solver = exports["osqp", "qp"]
    compiler = json.loads((directory / "manifest.json").read_text())["compiler"]
    build = subprocess.run([compiler, "main.c", f"-I{directory}", f"-L{directory}", f"-l:{solver.manifest.library}",
                            f"-Wl,-rpath,{directory}", "-o", "main"], cwd=tmp_path, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    problem = problems["qp"]
    numbers = " ".join(repr(float(v)) for key in ("q", "l", "u", "lb", "ub") for v in getattr(problem, key))
    run = subprocess.run(["./main"], cwd=tmp_path, input=numbers, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    status, objective = run.stdout.split()[1], float(run.stdout.split()[3])
    assert status == "0" and objective == pytest.approx(solver.solve().objective, rel=1e-12)


def test_benchmark_smoke(capsys):
    spec = importlib.util.spec_from_file_location("compiled_solver", ROOT / "benchmarks" / "compiled_solver.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(["--smoke"])
    out = capsys.readouterr().out
    assert "µs per solve" in out and "ratio in-process / compiled" in out
