"""Benchmark: the joint building–grid QP of one window (Eq. 10) for communities on case9.

For each community size: build time (declare + transcribe; the QP built with
``implied_bounds=False``, the exact reformulation the ``osqp_joint`` profile is meant for), then OSQP
through sccopt (the profile ``osqp_joint`` unless ``--osqp`` names another): the first (cold) solve
and warm re-solves, against a bare persistent ``osqp.OSQP``
object on the same exported scaled matrices with the same settings (set up once; per re-solve
``update(q, l, u)`` and ``solve``), measured in the same run. Clarabel through sccopt is solved on
the same parameters for comparison and as the objective reference. Prints the growth exponent of
the re-solve times against the number of buildings and whether the issue's targets are met.

Re-solves (``--resolve``): ``next-window`` (default, an MPC step) starts each window from the
reference solution one building step on (zones, walls, grid state, generator powers) with new
seeded random gains, solar, loads and building plan; ``initial-zone`` changes only the initial
zone temperature (the earlier, much easier measurement). Usage::

    python benchmarks/joint_window.py [--buildings 300 1000 2500] [--slow-steps 12] [--resolves 3]
                                      [--resolve next-window|initial-zone]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse as sp

from sccopt.backends.osqp_backend import OsqpBackend, _csc32
from sccopt.backends.profiles import load_profile
from sccopt.buildings.population import generate_population
from sccopt.control.joint_problem import DEFAULT_BACKEND, joint_problem
from sccopt.grid import case9, swing_model
from sccopt.ocp.grid import MultiRateGrid

TARGET_S, TARGET_RATIO = 0.15, 1.5  # the targets for 300 buildings and a 1-h window


class BareOsqp:
    """A persistent osqp.OSQP on a transcription's scaled matrices (no sccopt in the solve loop)."""

    def __init__(self, transcription, p: np.ndarray, settings: dict) -> None:
        import osqp

        self.transcription = transcription
        form = transcription.sparse_problem(p, scaled=True).osqp_form()
        self.solver = osqp.OSQP()
        started = time.perf_counter()
        self.solver.setup(_csc32(form["P"]), form["q"], _csc32(form["A"]), form["l"], form["u"], **settings)
        self.setup_time = time.perf_counter() - started

    def solve(self, p: np.ndarray | None = None) -> tuple[float, int, float]:
        """``(seconds of update + solve, iterations, SI objective)`` at parameters ``p``."""
        t = self.transcription
        if p is not None:
            v = t.vectors(p, scaled=True)
            q, lo, hi = v["q"], np.concatenate([v["l"], v["lb"]]), np.concatenate([v["u"], v["ub"]])
        started = time.perf_counter()
        if p is not None:
            self.solver.update(q=q, l=lo, u=hi)
        result = self.solver.solve(raise_error=False)
        elapsed = time.perf_counter() - started
        assert result.info.status == "solved", result.info.status
        problem = t.sparse_problem(p if p is not None else t.parameter_vector(), scaled=True)
        return elapsed, int(result.info.iter), problem.objective(np.array(result.x)) / t.objective_scale


def community(n: int, slow_steps: int):
    """``n`` medium offices on buses 5/7/9 of case9 in the paper's proportions 70/100/130."""
    counts = np.array([70, 100, 130]) * n // 300
    counts[-1] = n - counts[:-1].sum()
    cluster = generate_population({"medium_office": n}, seed=9).cluster
    grid_model = swing_model(case9(), building_bus=np.repeat([5, 7, 9], counts).tolist())
    return cluster, grid_model, MultiRateGrid.from_steps(300.0, 10.0, slow_steps)


def next_window(rng: np.random.Generator, cluster, grid_model, grid: MultiRateGrid, problem, previous=None) -> dict:
    """Parameters of an MPC window: the state one building step into ``previous`` (a solution),
    new random internal gains (W), solar (W), ambient (°C), building plan (W) and bus loads (pu)."""
    n, S, F = cluster.n_buildings, grid.n_slow, grid.fast.n
    x0, u0, w0 = grid_model.operating_point()
    base = w0[grid_model.fixed_load_disturbances]
    capacity = np.asarray(cluster.cooling_capacity)[:, None]
    values = {"internal": rng.uniform(1.0e4, 4.0e4, (n, S + 1)), "solar": rng.uniform(0.0, 2.0e4, (n, S + 1)),
              "ambient": 28.0 + rng.normal(0.0, 0.5, (1, S + 1)), "plan": rng.uniform(0.0, 0.5, (n, S)) * capacity,
              "fixed_load": base[:, None] * (1.0 + 0.03 * rng.normal(size=(base.size, 1))) * np.ones((1, F + 1)),
              "misc_load": (grid_model.building_incidence @ rng.uniform(2.0e4, 6.0e4, n) / 100e6)[:, None]
              * np.ones((1, F + 1))}
    if previous is not None:
        fast = grid.fast_per_slow
        values.update(initial_wall=previous.value(problem.wall)[:, 1], initial_zone=previous.value(problem.zone)[:, 1],
                      grid_initial=previous.value(problem.grid_state)[:, fast],
                      previous_power=previous.value(problem.mechanical_power)[:, fast - 1])
    return values


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--buildings", type=int, nargs="+", default=[300, 1000, 2500])
    parser.add_argument("--slow-steps", type=int, default=12, help="5-min steps in the window (default 1 h)")
    parser.add_argument("--resolves", type=int, default=3, help="warm re-solves per size (median reported)")
    parser.add_argument("--osqp", default="osqp_joint", help="OSQP profile or backend name")
    parser.add_argument("--resolve", choices=("next-window", "initial-zone"), default="next-window",
                        help="what changes between re-solves (module docstring)")
    args = parser.parse_args(argv)
    profile = load_profile(args.osqp) if args.osqp != "osqp" else None
    settings = dict(OsqpBackend(**(profile.options if profile else {})).options)  # OSQP settings only
    print(f"re-solves: {args.resolve}; OSQP settings ({args.osqp}): "
          + ", ".join(f"{k}={v}" for k, v in sorted(settings.items())))
    sizes, osqp_times, clarabel_times, ratios = [], [], [], []
    for n in args.buildings:
        cluster, grid_model, grid = community(n, args.slow_steps)
        started = time.perf_counter()
        problem = joint_problem(cluster, grid_model, grid, implied_bounds=False)
        solver = problem.solver(args.osqp)
        build = time.perf_counter() - started
        reference = problem.solver("clarabel")
        tr = solver.transcription
        rng = np.random.default_rng(6)
        if args.resolve == "next-window":
            v = next_window(rng, cluster, grid_model, grid, problem)
        else:
            zones = 23.0 + 0.3 * np.sin(1.0 + np.arange(args.resolves + 1))  # a new initial state per solve
            v = {"initial_zone": np.full(n, zones[0])}
        first = solver.solve(v, require_optimal=True)
        bare = BareOsqp(tr, tr.parameter_vector(v), settings)
        bare_first = bare.solve()
        again, again_bare, again_clarabel, errors = [], [], [], []
        c = reference.solve(v)
        previous = c if c.ok else first
        for k in range(args.resolves):
            v = (next_window(rng, cluster, grid_model, grid, problem, previous)
                 if args.resolve == "next-window" else {"initial_zone": np.full(n, zones[k + 1])})
            s = solver.solve(v, require_optimal=True)
            b = bare.solve(tr.parameter_vector(v))
            c = reference.solve(v)  # Clarabel fails now and then ("AlmostSolved", docs/joint.md): reported as nan
            previous = c if c.ok else s
            again.append(s)
            again_bare.append(b)
            again_clarabel.append(c)
            errors.append(abs(s.objective - c.objective) / abs(c.objective) if c.ok else np.nan)
        t_osqp = float(np.median([s.timings["total"] for s in again]))
        t_bare = float(np.median([b[0] for b in again_bare]))
        t_clarabel = float(np.median([c.timings["total"] for c in again_clarabel]))
        its = "/".join(str(s.iterations) for s in again)
        bare_its = "/".join(str(b[1]) for b in again_bare)
        print(f"{n:5d} buildings: {tr.n_variables:,} variables, {tr.n_rows:,} rows, P nnz {sp.triu(tr.P).nnz:,}, "
              f"A nnz {tr.A.nnz:,}; build {build:.2f} s")
        polish = "/".join(f"{s.result.info['polish_status']}" for s in again)
        retries = "/".join(f"{s.result.info['retries']}" for s in [first, *again])
        print(f"      sccopt osqp: setup + first {first.timings['total']:.3f} s ({first.iterations} it), warm re-solve "
              f"{t_osqp:.3f} s ({its} it), polish status {polish}, tightenings {retries}")
        print(f"      bare osqp:   setup + first {bare.setup_time + bare_first[0]:.3f} s ({bare_first[1]} it), "
              f"warm re-solve {t_bare:.3f} s ({bare_its} it); ratio sccopt/bare {t_osqp / t_bare:.2f}")
        print(f"      clarabel:    re-solve {t_clarabel:.3f} s ({again_clarabel[0].iterations} it); objective osqp vs "
              f"clarabel: largest relative difference {np.nanmax(errors):.1e} "
              f"(clarabel failed {int(np.isnan(errors).sum())} "
              f"of {len(errors)})")
        sizes.append(n)
        osqp_times.append(t_osqp)
        clarabel_times.append(t_clarabel)
        ratios.append(t_osqp / t_bare)
    if len(sizes) > 1:
        for label, times in (("osqp", osqp_times), ("clarabel", clarabel_times)):
            slope = np.polyfit(np.log(sizes), np.log(times), 1)[0]
            print(f"growth exponent of the {label} re-solve time against buildings: {slope:.2f} (1 = linear)")
    if sizes and sizes[0] == 300 and args.slow_steps == 12:
        met = osqp_times[0] < TARGET_S and ratios[0] <= TARGET_RATIO
        print(f"target (300 buildings, 1-h window): osqp warm re-solve {osqp_times[0]:.3f} s < {TARGET_S} s and "
              f"ratio {ratios[0]:.2f} <= {TARGET_RATIO}: {'met' if met else 'NOT met'}")
    else:
        print("target (300 buildings, 1-h window): not measured in this run")
    print(f"default backend of the joint QP: {DEFAULT_BACKEND}")


if __name__ == "__main__":
    main()
