"""Benchmark: per-solve time of an MPC step's QP, in-process CasADi conic vs the compiled library.

For each backend, the same CasADi Function ``solve(q, l, u, lb, ub)`` (P and A baked in) is called
in-process (CasADi's virtual machine calling the plugin) and as the compiled shared library from
``export_compiled`` (loaded with ``casadi.external``), on the one-building MPC of
``sccopt.codegen.demo``, both measured in this run. Prints the median µs per solve and the ratio.
Usage::

    python benchmarks/compiled_solver.py [--hours 24] [--repeat 200] [--backend qrqp osqp highs daqp] [--lp]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from sccopt.codegen import EXPORTABLE_BACKENDS, export_compiled, load_compiled, solver_function
from sccopt.codegen.demo import one_building_mpc


def per_solve(function, vectors, repeat: int) -> float:
    """Median wall time of one call of ``function(*vectors)``, s."""
    function(*vectors)  # warm up (first call allocates memory)
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        function(*vectors)
        times.append(time.perf_counter() - started)
    return float(np.median(times))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=int, default=24)
    parser.add_argument("--repeat", type=int, default=200)
    parser.add_argument("--backend", nargs="+", default=list(EXPORTABLE_BACKENDS), choices=EXPORTABLE_BACKENDS)
    parser.add_argument("--lp", action="store_true", help="the LP (no comfort term) instead of the QP")
    parser.add_argument("--smoke", action="store_true", help="tiny run for the test suite")
    args = parser.parse_args(argv)
    if args.smoke:
        args.hours, args.repeat, args.backend = 4, 3, ["daqp"]
    problem = one_building_mpc(args.hours, comfort_weight=0.0 if args.lp else 0.5)
    vectors = [problem.q, problem.l, problem.u, problem.lb, problem.ub]
    print(f"one-building MPC {'LP' if args.lp else 'QP'}: {problem.n_variables} variables, {problem.n_rows} rows, "
          f"median of {args.repeat} solves")
    print(f"{'backend':8s} {'in-process':>12s} {'compiled':>12s}  (µs per solve)  ratio in-process / compiled")
    with tempfile.TemporaryDirectory() as folder:
        for backend in args.backend:
            export_compiled(problem, f"{folder}/{backend}", backend)
            compiled = load_compiled(f"{folder}/{backend}")
            in_process = solver_function(problem, backend)
            y_in = in_process(*vectors)[0].full().ravel()
            y_out = compiled.function(*vectors)[0].full().ravel()
            t_in = per_solve(in_process, vectors, args.repeat)
            t_out = per_solve(compiled.function, vectors, args.repeat)
            print(f"{backend:8s} {t_in * 1e6:12.1f} {t_out * 1e6:12.1f}  {'':15s} {t_in / t_out:6.2f}"
                  f"   (max |Δy| = {np.abs(y_in - y_out).max():.1e})")


if __name__ == "__main__":
    main()
