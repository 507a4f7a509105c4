"""Where time runs in a variable or constraint block, so that a solution can be moved one MPC step on.

A block is a (rows, cols) matrix vectorised column-major. Its :class:`TimeLayout` says which of
its columns follow a uniform time grid of ``step`` seconds: one or more *lanes*, each an ordered
list of column indices one step apart (a state on the grid points is one lane of ``n + 1``
columns; collocation stage states stacked stage by stage are one lane per stage). Columns in no
lane (e.g. the start-up stages of a BDF scheme) are not moved.

Shifting by ``τ`` seconds (a whole number ``s = τ / step`` of steps; otherwise the block is left
as it is) moves each lane ``s`` columns towards its start; the ``s`` vacated columns at its end
repeat the lane's last column (the usual MPC warm start: hold the end of the horizon). So column
``c_i`` of a lane takes the old column ``c_min(i+s, L-1)``: the value the previous window had at
the same absolute time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sccopt.errors import SccoptInputError

#: relative tolerance for "τ is a whole number of steps"
WHOLE_STEPS_TOLERANCE = 1e-9


@dataclass(frozen=True)
class TimeLayout:
    """The time lanes of a block: ``step`` s between consecutive columns of a lane, ``lanes`` a
    tuple of column-index tuples (each in time order)."""

    step: float
    lanes: tuple[tuple[int, ...], ...]

    def __post_init__(self) -> None:
        if not np.isfinite(self.step) or self.step <= 0:
            raise SccoptInputError(f"time layout step = {self.step!r} s is not allowed; a finite number > 0 is "
                                   "required")

    @classmethod
    def uniform(cls, step: float, columns: int) -> TimeLayout:
        """All ``columns`` columns on one lane (a state on grid points, a control on intervals)."""
        return cls(float(step), (tuple(range(columns)),))

    @classmethod
    def stage_major(cls, step: float, columns: int, per_lane: int) -> TimeLayout:
        """``columns // per_lane`` lanes of ``per_lane`` consecutive columns (stage-major stacking)."""
        return cls(float(step), tuple(tuple(range(k, k + per_lane)) for k in range(0, columns, per_lane)))

    @classmethod
    def tail(cls, step: float, columns: int, lane_length: int) -> TimeLayout:
        """One lane on the last ``lane_length`` columns (the others, e.g. start-up stages, stay)."""
        return cls(float(step), (tuple(range(columns - lane_length, columns)),))

    def steps(self, seconds: float) -> int | None:
        """``seconds`` as a whole number of steps, or None if it is not one."""
        ratio = seconds / self.step
        whole = round(ratio)
        return int(whole) if abs(ratio - whole) <= WHOLE_STEPS_TOLERANCE * max(1.0, abs(ratio)) else None

    def column_map(self, columns: int, seconds: float) -> np.ndarray:
        """(columns,) index of the old column each new column takes after a shift by ``seconds``."""
        source = np.arange(columns)
        s = self.steps(seconds)
        if not s:
            return source
        for lane in self.lanes:
            lane = np.asarray(lane, dtype=int)
            if s > 0:
                source[lane] = lane[np.minimum(np.arange(lane.size) + s, lane.size - 1)]
            else:
                source[lane] = lane[np.maximum(np.arange(lane.size) + s, 0)]
        return source


def block_shift_index(rows: int, columns: int, layout: TimeLayout | None, seconds: float) -> np.ndarray:
    """(rows·columns,) gather index of a column-major block shifted by ``seconds`` (identity without a
    layout)."""
    identity = np.arange(rows * columns)
    if layout is None:
        return identity
    source = layout.column_map(columns, seconds)
    return (source[None, :] * rows + np.arange(rows)[:, None]).ravel(order="F")


def dynamics_layout(step: float, intervals: int, residual_columns: int, startup_columns: int = 0) -> TimeLayout | None:
    """The layout of a dynamics residual of ``residual_columns`` columns on ``intervals`` intervals:
    one lane if one column per interval, one lane per stage if stage-major (a multiple of the
    intervals), the tail lane after ``startup_columns`` start-up columns; None otherwise."""
    if residual_columns == intervals:
        return TimeLayout.uniform(step, intervals)
    if startup_columns and residual_columns > startup_columns:
        return TimeLayout.tail(step, residual_columns, residual_columns - startup_columns)
    if intervals and residual_columns % intervals == 0:
        return TimeLayout.stage_major(step, residual_columns, intervals)
    return None
