"""OSQP (ADMM for convex QPs and LPs), set up once: updates keep the KKT factorisation.

OSQP sees :meth:`~sccopt.ocp.canonical.SparseProblem.osqp_form` (variable bounds stacked under
``A`` as identity rows). :meth:`OsqpBackend.update` passes the new ``q`` and the stacked ``l, u``
to ``OSQP.update``, which changes vectors only; the matrices and their factorisation stay, and the
next solve warm-starts from the previous primal and dual iterates.
"""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp

from sccopt.backends.base import Backend, BackendResult, SolveStatus
from sccopt.errors import SccoptInputError
from sccopt.ocp.canonical import SparseProblem

#: Defaults (tight enough that OSQP's objective agrees with HiGHS's to 1e-6 on the well-scaled
#: MPC problems of the tests; polishing recovers the active set's exact solution).
DEFAULT_OPTIONS: dict[str, Any] = {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True,
                                   "max_iter": 200_000, "verbose": False, "warm_starting": True}
#: How ``solved inaccurate`` is treated: optimal if True (result flagged in
#: ``info["inaccurate"]``), ITERATION_LIMIT otherwise. Set with the option ``accept_inaccurate``.
ACCEPT_INACCURATE = False
#: ``tighten_until_polished``: the factor eps_abs/eps_rel shrink by at each retry after a failed polish.
TIGHTEN_FACTOR = 10.0
#: ``bound_rows`` choices: identity rows for variables with a finite bound, or for every variable.
BOUND_ROWS = ("finite", "all")
#: OSQP's polish status "successful" (``info.status_polish``).
POLISH_SUCCESS = 1


class OsqpBackend(Backend):
    """OSQP with a persistent solver object.

    Options are OSQP settings (``eps_abs``, ``eps_rel``, ``polishing``, ``max_iter``,
    ``time_limit`` in s, ``rho``, ``scaling``, ``check_termination``, ...) plus

    - ``accept_inaccurate`` (bool, default False: ``solved inaccurate`` is reported as
      ITERATION_LIMIT with the iterate in ``info["y_inaccurate"]``; True reports it OPTIMAL with
      ``info["inaccurate"] = True``);
    - ``tighten_until_polished`` (a tolerance, default None = off): with polishing on, a solve
      whose polish fails (a wrong active-set guess) is continued from its iterate with
      ``eps_abs``/``eps_rel`` ten times tighter, until polishing succeeds or the tolerances reach
      this floor; the solver's tolerances are then restored. Loose ADMM tolerances plus polishing
      give the active set's exact solution in few iterations; this keeps the rare miss accurate.
      ``info["eps"]`` is the tolerance the answer was found at, ``info["retries"]`` the count;
    - ``bound_rows`` (``"finite"``, default, or ``"all"``): which variable bounds become identity
      rows of OSQP's ``A``. ``"finite"``: only variables with a finite bound at setup (a free
      variable needs no row; on the 300-building joint QP 12,144 rows instead of 28,116, and the
      first solve took 150 ADMM iterations instead of 1,140). An update that gives a variable
      without a row a finite bound sets the solver up again (``resetups`` counts it; the warm
      start is lost once).

    Unknown settings raise :class:`~sccopt.errors.SccoptInputError`. Duals are OSQP's ``y`` for
    the rows of ``A`` (positive on an active upper bound).
    """

    name: ClassVar[str] = "osqp"
    problem_classes: ClassVar[frozenset[str]] = frozenset({"lp", "qp"})
    native_module: ClassVar[str | None] = "osqp"

    def __init__(self, **options: Any) -> None:
        merged = {**DEFAULT_OPTIONS, **options}
        self.accept_inaccurate = bool(merged.pop("accept_inaccurate", ACCEPT_INACCURATE))
        floor = merged.pop("tighten_until_polished", None)
        if floor is not None and (isinstance(floor, bool) or not isinstance(floor, (int, float))
                                  or not 0 < floor < 1):
            raise SccoptInputError(f"OSQP option tighten_until_polished = {floor!r} is not allowed; a tolerance "
                                   "between 0 and 1 (e.g. 1e-7) or None is required")
        self.tighten_floor = None if floor is None else float(floor)
        rows = merged.pop("bound_rows", "finite")
        if rows not in BOUND_ROWS:
            raise SccoptInputError(f"OSQP option bound_rows = {rows!r} is not known; allowed: {', '.join(BOUND_ROWS)}")
        self.bound_rows = rows
        self.resetups = 0
        super().__init__(**merged)
        self._solver = None
        self._rows = None

    def setup(self, problem: SparseProblem) -> None:
        """Build the OSQP solver (scaling, factorisation) for ``problem``."""
        import osqp

        self._accept(problem)
        self._rows = problem.bounded_variables() if self.bound_rows == "finite" else np.arange(problem.n_variables)
        form = problem.osqp_form(self._rows)
        solver = osqp.OSQP()
        try:
            solver.setup(_csc32(form["P"]), form["q"], _csc32(form["A"]), form["l"], form["u"], **self.options)
        except ValueError as error:
            if "settings" not in str(error).lower():
                raise
            raise SccoptInputError(f"OSQP options: {error}; allowed: the OSQP settings (eps_abs, eps_rel, "
                                   "polishing, max_iter, time_limit, rho, ...) and accept_inaccurate") from None
        self._solver = solver
        self._last = None

    def update(self, *, q=None, l=None, u=None, lb=None, ub=None, offset=None) -> None:  # noqa: E741
        """Pass the changed vectors to ``OSQP.update`` (the factorisation is kept)."""
        self._require_setup()
        new = self._apply_update(q=q, l=l, u=u, lb=lb, ub=ub, offset=offset)
        p = self.problem
        vectors: dict[str, np.ndarray] = {}
        if "q" in new:
            vectors["q"] = p.q
        if new.keys() & {"l", "u", "lb", "ub"}:
            vectors["l"] = vectors["u"] = None
        if "l" in vectors:
            outside = np.ones(p.n_variables, dtype=bool)
            outside[self._rows] = False
            if np.any(np.isfinite(p.lb[outside]) | np.isfinite(p.ub[outside])):  # a new finite bound: rows again
                self.resetups += 1
                self.setup(p)
                return
            vectors["l"] = np.concatenate([p.l, p.lb[self._rows]])
            vectors["u"] = np.concatenate([p.u, p.ub[self._rows]])
        if vectors:
            self._solver.update(**vectors)

    def solve(self, warm_start: np.ndarray | None = None) -> BackendResult:
        """Run ADMM from the previous iterates (or from ``warm_start`` as the primal start)."""
        import osqp

        problem = self._require_setup()
        if warm_start is not None:
            x = np.asarray(warm_start, dtype=float).ravel()
            if x.shape != (problem.n_variables,):
                raise SccoptInputError(f"warm_start has shape {x.shape}; ({problem.n_variables},) is required")
            self._solver.warm_start(x=x)
        started = time.perf_counter()
        result, iterations, eps, retries = self._solve_polished()
        elapsed = time.perf_counter() - started
        status_value, text = result.info.status_val, result.info.status
        finite = result.x is not None and np.all(np.isfinite(result.x)) and np.all(np.isfinite(result.y))
        self._last = (np.array(result.x), np.array(result.y)) if finite else None
        codes = osqp.SolverStatus
        info: dict[str, Any] = {"polish_status": int(result.info.status_polish), "eps": eps, "retries": retries}
        if status_value == codes.OSQP_SOLVED or (status_value == codes.OSQP_SOLVED_INACCURATE
                                                 and self.accept_inaccurate):
            info["inaccurate"] = status_value != codes.OSQP_SOLVED
            y = np.array(result.x)
            return BackendResult(SolveStatus.OPTIMAL, text, y, problem.objective(y), iterations, elapsed,
                                 duals=np.array(result.y[: problem.n_rows]), info=info)
        common = {codes.OSQP_PRIMAL_INFEASIBLE: SolveStatus.INFEASIBLE,
                  codes.OSQP_PRIMAL_INFEASIBLE_INACCURATE: SolveStatus.INFEASIBLE,
                  codes.OSQP_DUAL_INFEASIBLE: SolveStatus.UNBOUNDED,
                  codes.OSQP_DUAL_INFEASIBLE_INACCURATE: SolveStatus.UNBOUNDED,
                  codes.OSQP_SOLVED_INACCURATE: SolveStatus.ITERATION_LIMIT,
                  codes.OSQP_MAX_ITER_REACHED: SolveStatus.ITERATION_LIMIT,
                  codes.OSQP_TIME_LIMIT_REACHED: SolveStatus.TIME_LIMIT}.get(status_value, SolveStatus.ERROR)
        if status_value in (codes.OSQP_SOLVED_INACCURATE, codes.OSQP_MAX_ITER_REACHED):
            info["y_inaccurate"] = np.array(result.x)
        return BackendResult(common, text, None, float("nan"), iterations, elapsed, info=info)

    def primal_dual(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The last solve's ``(x, row duals, variable-bound duals)`` (None before a solution)."""
        last = getattr(self, "_last", None)
        if last is None:
            return None
        x, y = last
        m = self.problem.n_rows
        bounds = np.zeros(self.problem.n_variables)
        bounds[self._rows] = y[m:]
        return x.copy(), y[:m].copy(), bounds

    def warm_start_primal_dual(self, x: np.ndarray, y: np.ndarray, bound_duals: np.ndarray) -> None:
        """Start the next solve from primal ``x`` and duals ``y`` (rows), ``bound_duals`` (variables)."""
        self._require_setup()
        self._solver.warm_start(x=np.asarray(x, dtype=float),
                                y=np.concatenate([y, np.asarray(bound_duals, dtype=float)[self._rows]]))

    def _solve_polished(self):
        """One OSQP solve; with ``tighten_until_polished``, continued at tighter tolerances while
        polishing fails. Returns ``(result, total iterations, final eps_rel, retries)``."""
        import osqp

        result = self._solver.solve(raise_error=False)
        iterations = int(result.info.iter)
        settings = self._solver.settings
        eps_abs, eps_rel = given = float(settings.eps_abs), float(settings.eps_rel)
        eps, retries = eps_rel, 0
        if self.tighten_floor is None or not settings.polishing:
            return result, iterations, eps, retries
        try:
            while (result.info.status_val in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
                   and result.info.status_polish != POLISH_SUCCESS and max(eps_abs, eps_rel) > self.tighten_floor):
                eps_abs = max(eps_abs / TIGHTEN_FACTOR, self.tighten_floor)
                eps_rel = max(eps_rel / TIGHTEN_FACTOR, self.tighten_floor)
                self._solver.update_settings(eps_abs=eps_abs, eps_rel=eps_rel)
                result = self._solver.solve(raise_error=False)  # continues from the last iterate
                iterations += int(result.info.iter)
                eps, retries = eps_rel, retries + 1
        finally:
            if retries:
                self._solver.update_settings(eps_abs=given[0], eps_rel=given[1])
        return result, iterations, eps, retries


def _csc32(matrix) -> sp.csc_matrix:
    """A csc_matrix with int32 indices, as OSQP's C interface wants (no conversion warning)."""
    out = sp.csc_matrix(matrix, dtype=float)
    out.sort_indices()
    out.indices = out.indices.astype(np.int32)
    out.indptr = out.indptr.astype(np.int32)
    return out
