"""HiGHS through one persistent ``highspy.Highs``: the model is passed once, vectors change in place.

:meth:`HighsBackend.update` calls ``changeColsCost``, ``changeColsBounds`` and ``changeRowsBounds``
with the entries that changed, so HiGHS keeps its simplex basis and the next solve starts from it
(in an MPC sequence typically a handful of simplex iterations instead of thousands).
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp

from sccopt.backends.base import Backend, BackendResult, SolveStatus
from sccopt.errors import SccoptInputError
from sccopt.ocp.canonical import SparseProblem

#: Options set on every model unless the caller overrides them.
DEFAULT_OPTIONS: dict[str, Any] = {"output_flag": False}


def _status_map() -> dict[Any, SolveStatus]:
    import highspy

    s = highspy.HighsModelStatus
    return {s.kOptimal: SolveStatus.OPTIMAL, s.kInfeasible: SolveStatus.INFEASIBLE,
            s.kUnbounded: SolveStatus.UNBOUNDED, s.kUnboundedOrInfeasible: SolveStatus.INFEASIBLE,
            s.kIterationLimit: SolveStatus.ITERATION_LIMIT, s.kTimeLimit: SolveStatus.TIME_LIMIT}


class HighsBackend(Backend):
    """HiGHS (simplex, IPM or its active-set QP solver) with a persistent model.

    Options are HiGHS option names passed to ``setOptionValue`` (``solver = "simplex" | "ipm" |
    "choose"``, ``presolve = "on" | "off" | "choose"``, ``time_limit`` in s,
    ``primal_feasibility_tolerance``, ...); an unknown name or a bad value raises
    :class:`~sccopt.errors.SccoptInputError`. Output is off unless ``output_flag = True``.

    ``UnboundedOrInfeasible`` (HiGHS's presolve cannot tell) is resolved by one re-run with
    ``presolve = "off"``; if HiGHS still cannot tell, the status is INFEASIBLE and
    ``info["infeasible_or_unbounded"]`` is True. After the first optimal solve presolve is
    turned off (unless the caller set ``presolve``): re-solves start from the optimal basis.
    Duals are HiGHS's row duals (``∂objective/∂row bound``: positive on an active lower bound of a
    minimisation).
    """

    name: ClassVar[str] = "highs"
    problem_classes: ClassVar[frozenset[str]] = frozenset({"lp", "qp"})
    native_module: ClassVar[str | None] = "highspy"

    def __init__(self, **options: Any) -> None:
        super().__init__(**{**DEFAULT_OPTIONS, **options})
        self._highs = None
        self._warm = False
        if self.available():
            self._new_highs()  # checks the options now, not at the first setup

    def _new_highs(self):
        import highspy

        highs = quiet_highs()
        for key, value in self.options.items():
            if highs.setOptionValue(key, value) != highspy.HighsStatus.kOk:
                raise SccoptInputError(
                    f"HiGHS option {key} = {value!r} is not allowed (unknown option or bad value); "
                    "see https://ergo-code.github.io/HiGHS/stable/options/definitions/"
                )
        return highs

    def setup(self, problem: SparseProblem) -> None:
        """Create the ``Highs`` object, set the options and pass the model (with its Hessian)."""
        import highspy

        self._accept(problem)
        self._warm = False
        highs = self._new_highs()
        lp = highspy.HighsLp()
        lp.num_col_, lp.num_row_ = problem.n_variables, problem.n_rows
        lp.col_cost_, lp.col_lower_, lp.col_upper_ = problem.q, problem.lb, problem.ub
        lp.row_lower_, lp.row_upper_ = problem.l, problem.u
        lp.offset_ = problem.offset
        a = sp.csc_array(problem.A)
        a.sort_indices()
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = a.indptr, a.indices, a.data
        model = highspy.HighsModel()
        model.lp_ = lp
        if not problem.is_lp:
            lower = sp.csc_array(sp.tril(problem.P, format="csc"))
            lower.sort_indices()
            hessian = highspy.HighsHessian()
            hessian.dim_, hessian.format_ = problem.n_variables, highspy.HessianFormat.kTriangular
            hessian.start_, hessian.index_, hessian.value_ = lower.indptr, lower.indices, lower.data
            model.hessian_ = hessian
        if highs.passModel(model) == highspy.HighsStatus.kError:
            raise SccoptInputError("HiGHS rejected the model (passModel returned kError)")
        self._highs = highs

    def update(self, *, q=None, l=None, u=None, lb=None, ub=None, offset=None) -> None:  # noqa: E741
        """Change the entries of ``q`` and the bounds that differ from the current ones."""
        old = self._require_setup()
        new = self._apply_update(q=q, l=l, u=u, lb=lb, ub=ub, offset=offset)
        p, h = self.problem, self._highs
        if "q" in new:
            idx = np.flatnonzero(p.q != old.q).astype(np.int32)
            if idx.size:
                h.changeColsCost(idx.size, idx, p.q[idx])
        if "lb" in new or "ub" in new:
            idx = np.flatnonzero((p.lb != old.lb) | (p.ub != old.ub)).astype(np.int32)
            if idx.size:
                h.changeColsBounds(idx.size, idx, p.lb[idx], p.ub[idx])
        if "l" in new or "u" in new:
            idx = np.flatnonzero((p.l != old.l) | (p.u != old.u)).astype(np.int32)
            if idx.size:
                h.changeRowsBounds(idx.size, idx, p.l[idx], p.u[idx])
        if "offset" in new:
            h.changeObjectiveOffset(p.offset)

    def solve(self, warm_start: np.ndarray | None = None) -> BackendResult:
        """Run HiGHS from its current basis (or from ``warm_start`` as a primal start)."""
        problem = self._require_setup()
        h = self._highs
        if warm_start is not None:
            x = np.asarray(warm_start, dtype=float).ravel()
            if x.shape != (problem.n_variables,):
                raise SccoptInputError(f"warm_start has shape {x.shape}; ({problem.n_variables},) is required")
            h.setSolution(x.size, np.arange(x.size, dtype=np.int32), x)
        started = time.perf_counter()
        h.run()
        status, iterations = h.getModelStatus(), self._iterations()
        info: dict[str, Any] = {}
        import highspy

        if status == highspy.HighsModelStatus.kUnboundedOrInfeasible and h.getOptionValue("presolve")[1] != "off":
            h.setOptionValue("presolve", "off")
            try:
                h.run()
            finally:
                h.setOptionValue("presolve", self.options.get("presolve", "choose"))
            status, iterations = h.getModelStatus(), iterations + self._iterations()
            info["presolve_off_rerun"] = True
        if status != highspy.HighsModelStatus.kOptimal and self._warm:
            # a warm start from the previous basis can end in a spurious infeasibility (seen on
            # the building LP-MPC: a fresh solve of the same step is optimal); decide cold
            h.clearSolver()
            h.setOptionValue("presolve", self.options.get("presolve", "choose"))
            h.run()
            status, iterations = h.getModelStatus(), iterations + self._iterations()
            info["cold_rerun"] = True
        elapsed = time.perf_counter() - started
        self._warm = status == highspy.HighsModelStatus.kOptimal
        if status == highspy.HighsModelStatus.kOptimal and "presolve" not in self.options:
            # re-solves start from this optimal basis; presolve would only cost time (measured:
            # 61 -> 54 ms per step on a 130-building, 12-h LP-MPC)
            h.setOptionValue("presolve", "off")
        common = _status_map().get(status, SolveStatus.ERROR)
        info["infeasible_or_unbounded"] = status == highspy.HighsModelStatus.kUnboundedOrInfeasible
        text = h.modelStatusToString(status)
        if common is not SolveStatus.OPTIMAL:
            return BackendResult(common, text, None, float("nan"), iterations, elapsed, info=info)
        solution = h.getSolution()
        y = np.array(solution.col_value)
        return BackendResult(common, text, y, problem.objective(y), iterations, elapsed,
                             duals=np.array(solution.row_dual), info=info)

    def _iterations(self) -> int:
        info = self._highs.getInfo()
        return int(max(info.simplex_iteration_count, 0) + max(info.ipm_iteration_count, 0)
                   + max(info.qp_iteration_count, 0))


def quiet_highs():
    """A ``highspy.Highs`` with output off and without the banner its constructor prints.

    HiGHS writes its banner to the C-level standard output when the object is made, before any
    option can be set (ERGO-Code/HiGHS#2749), so file descriptor 1 is pointed at /dev/null for
    the construction only.
    """
    import highspy

    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no usable stdout (e.g. closed): nothing to protect
        highs = highspy.Highs()
    else:
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 1)
            highs = highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            os.close(null)
    highs.setOptionValue("output_flag", False)
    return highs
