"""Smoke run of benchmarks/backend_resolve.py and a check of its stacked problem (no timing asserts)."""


import numpy as np
import pytest

from sccopt.backends import require_optimal, solve_problem
from sccopt.buildings import generate_population


def test_backend_resolve_smoke(load_benchmark, capsys):
    figures = load_benchmark("backend_resolve").main(["--smoke"])
    out = capsys.readouterr().out
    assert "persistent re-solve" in out and "ratio fresh / persistent" in out
    assert set(figures) == {"highs_lp", "osqp_qp"} and all(v["warm"] > 0 for v in figures.values())


@pytest.mark.parametrize("gamma", [0.0, 5.0])
def test_stacked_optimum_is_the_sum_of_the_single_building_optima(load_benchmark, gamma):
    """The buildings are independent: the stacked problem separates into one problem per building."""
    bench = load_benchmark("backend_resolve")
    cluster = generate_population({"small_office": 2, "medium_office": 1}, seed=3).cluster
    model = bench.discretise(cluster)
    n, start = 36, 150
    x0 = np.column_stack([np.full(3, 23.6), np.full(3, 22.5)])
    stacked = require_optimal(solve_problem(bench.stacked_problem(cluster, model, start, n, x0, gamma)))
    parts = []
    for i in range(3):
        one = cluster.__class__(**{f: getattr(cluster, f)[i:i + 1] for f in
                                   ("r1", "r2", "r_win", "c_wall", "c_zone", "cooling_capacity", "cop",
                                    "floor_area")})
        single = bench.stacked_problem(one, bench.discretise(one), start, n, x0[i:i + 1], gamma)
        parts.append(require_optimal(solve_problem(single, "clarabel")).objective)
    assert stacked.objective > 1.0
    assert stacked.objective == pytest.approx(sum(parts), rel=1e-6)


def test_vectorised_builder_matches_the_loop_builder_of_the_backend_tests(load_benchmark, office):
    """One building: the benchmark's vectorised stacking and the tests' explicit loop give one optimum."""
    from test_backends import mpc_problem

    from sccopt.buildings import BuildingCluster

    bench = load_benchmark("backend_resolve")
    cluster = BuildingCluster.from_parameters([office])
    x0 = np.array([[24.0, 23.5]])
    for gamma in (0.0, 5.0):
        vectorised = bench.stacked_problem(cluster, bench.discretise(cluster), 96, 144, x0, gamma)
        loop = mpc_problem(office, gamma=gamma, x0=(24.0, 23.5), start=96, n=144)
        assert (vectorised.A != loop.A).nnz == 0
        np.testing.assert_allclose(vectorised.l, loop.l, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(vectorised.q, loop.q, rtol=1e-12)
        assert vectorised.offset == pytest.approx(loop.offset, rel=1e-12)
        assert solve_problem(vectorised).objective == pytest.approx(solve_problem(loop).objective, rel=1e-9)
