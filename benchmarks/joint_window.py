"""Benchmark: the joint building–grid QP of one window (Eq. 10) for communities on case9.

For each community size: build time (declare + transcribe), the first solve and a warm re-solve
with a new initial state through sccopt (Clarabel by default), and the same through a bare solver
object on the exported scaled matrices (clarabel.DefaultSolver) measured in the same run, with the
growth exponent of solve time against the number of buildings. Usage::

    python benchmarks/joint_window.py [--buildings 300 1000 2500] [--slow-steps 12] [--backend clarabel]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sccopt.buildings.population import generate_population
from sccopt.control.joint_problem import joint_problem
from sccopt.grid import case9, swing_model
from sccopt.ocp.grid import MultiRateGrid


def bare_clarabel(problem) -> float:
    """Seconds of a bare Clarabel solve of a SparseProblem (its own cones, no sccopt in the loop)."""
    import clarabel
    import scipy.sparse as sp

    A = sp.vstack([problem.A, sp.identity(problem.n_variables)], format="csc")
    lo, hi = np.concatenate([problem.l, problem.lb]), np.concatenate([problem.u, problem.ub])
    eq = np.isfinite(lo) & (lo == hi)
    up, down = ~eq & np.isfinite(hi), ~eq & np.isfinite(lo)
    rows = sp.vstack([A[eq], A[up], -A[down]], format="csc")
    b = np.concatenate([hi[eq], hi[up], -lo[down]])
    cones = [clarabel.ZeroConeT(int(eq.sum())), clarabel.NonnegativeConeT(int(up.sum() + down.sum()))]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    t = time.perf_counter()
    solver = clarabel.DefaultSolver(sp.triu(problem.P, format="csc"), problem.q, rows, b, cones, settings)
    solution = solver.solve()
    elapsed = time.perf_counter() - t
    assert str(solution.status) == "Solved", solution.status
    return elapsed


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--buildings", type=int, nargs="+", default=[300, 1000, 2500])
    parser.add_argument("--slow-steps", type=int, default=12, help="5-min steps in the window (default 1 h)")
    parser.add_argument("--backend", default="clarabel")
    args = parser.parse_args(argv)
    sizes, solves = [], []
    for n in args.buildings:
        counts = np.array([70, 100, 130]) * n // 300
        counts[-1] = n - counts[:-1].sum()
        cluster = generate_population({"medium_office": n}, seed=9).cluster
        grid_model = swing_model(case9(), building_bus=np.repeat([5, 7, 9], counts).tolist())
        grid = MultiRateGrid.from_steps(300.0, 10.0, args.slow_steps)
        t = time.perf_counter()
        problem = joint_problem(cluster, grid_model, grid)
        solver = problem.ocp.solver(args.backend)
        build = time.perf_counter() - t
        tr = solver.transcription
        first = solver.solve(require_optimal=True)
        second = solver.solve({"initial_zone": np.full(n, 23.3)}, require_optimal=True)
        bare = bare_clarabel(tr.sparse_problem(second.p, scaled=True))
        print(f"{n:5d} buildings: {tr.n_variables:,} variables, {tr.n_rows:,} rows; build {build:.2f} s; "
              f"{args.backend} first {first.timings['total']:.3f} s ({first.iterations} it), re-solve "
              f"{second.timings['total']:.3f} s ({second.iterations} it); bare clarabel {bare:.3f} s; "
              f"ratio {second.timings['total'] / bare:.2f}")
        sizes.append(n)
        solves.append(second.timings["total"])
    if len(sizes) > 1:
        slope = np.polyfit(np.log(sizes), np.log(solves), 1)[0]
        print(f"growth exponent of the re-solve time against buildings: {slope:.2f} (1 = linear)")
    print("target (300 buildings, 1-h window): warm re-solve under 0.15 s - "
          + ("met" if sizes and sizes[0] == 300 and solves[0] < 0.15 else "not met / not measured"))


if __name__ == "__main__":
    main()
