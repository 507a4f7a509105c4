"""Where the block agents run: in this process (:class:`SerialAgentPool`) or on Dask (:class:`DaskAgentPool`).

Both call the task functions of :mod:`sccopt.distributed.agent` on the same inputs, so they give
the same bits. On Dask, each block's :class:`~sccopt.distributed.agent.AgentState` is the result
of a task chained window to window (``agent_start`` → ``agent_advance`` → ...) and stays on the
block's worker: the coordinator holds only its future. A worker lost mid-run is handled by the
Dask scheduler: it recomputes the lost states from their lineage (the chain of tasks and their
public inputs: sources, times, prices, ρ) on a live worker, whose agent is rebuilt from the source;
every task depends only on its inputs, so the result is unchanged.

What crosses the wire (tested in ``tests/test_distributed_private.py``): coordinator → block the
source and settings (once), times, prices (S,) and ρ; block → coordinator the round summaries
(power (S,) MW, cost, status, timing), the per-window aggregates of :class:`AgentPublic`, and once
at the end the disclosure of :class:`BlockTrajectories`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sccopt.distributed.agent import (
    AgentPublic,
    AgentSettings,
    AgentState,
    BlockTrajectories,
    agent_advance,
    agent_disclosure,
    agent_public,
    agent_round,
    agent_start,
)
from sccopt.distributed.dask_pool import DaskPool, _hold, open_pool
from sccopt.distributed.subproblems import BlockSolve


class SerialAgentPool:
    """Block agents in this process, one after the other (no Dask): tests and small cases."""

    kind = "serial"
    address = "serial"
    n_workers = 1

    def __init__(self) -> None:
        self._sources: list = []
        self._states: list[AgentState] = []
        self.settings: AgentSettings | None = None

    def start(self, sources: Sequence, settings: AgentSettings) -> list[AgentPublic]:
        """Build every block's agent from its source; the first window's public aggregates."""
        self._sources, self.settings = list(sources), settings
        self._states = [agent_start(s, settings) for s in self._sources]
        return [agent_public(x) for x in self._states]

    def solve_round(self, prices: np.ndarray, rho: float) -> list[BlockSolve]:
        """Every block's answer to its price row (B, S) and ρ (summaries only)."""
        return [agent_round(s, self.settings, x, prices[b], rho)
                for b, (s, x) in enumerate(zip(self._sources, self._states, strict=True))]

    def advance(self, prices: np.ndarray, rho: float, next_time: float | None) -> list[AgentPublic]:
        """Every block applies its decision for ``prices`` and prepares the window at ``next_time``."""
        self._states = [agent_advance(s, self.settings, x, prices[b], rho, next_time)
                        for b, (s, x) in enumerate(zip(self._sources, self._states, strict=True))]
        return [agent_public(x) for x in self._states]

    def disclose(self) -> list[BlockTrajectories]:
        """Every block's per-building trajectories (once, at the end)."""
        return [agent_disclosure(s, self.settings, x) for s, x in zip(self._sources, self._states, strict=True)]

    def close(self) -> None:
        """Drop the states."""
        self._states = []


class DaskAgentPool(DaskPool):
    """Block agents as chained Dask tasks on the blocks' workers (module docstring)."""

    def __init__(self, client, cluster=None, *, retries: int = 2) -> None:
        super().__init__(client, cluster, retries=retries)
        self._source_futures: list = []
        self._settings_future = None
        self._state_futures: list = []
        self._window = 0
        self._round_in_window = 0

    def start(self, sources: Sequence, settings: AgentSettings) -> list[AgentPublic]:
        """Send every block its source once; start its agent on its worker; the first window's aggregates."""
        self._specs = list(sources)  # DaskPool's block → worker map counts these
        where = self._assign()
        self._settings_future = settings  # small and public: sent with every task
        self._source_futures = [self._submit(_hold, s, where=where.get(b), key=f"sccopt-source-{s.token}-{self._tag}")
                                for b, s in enumerate(self._specs)]
        self._state_futures = [self._submit(agent_start, self._source_futures[b], self._settings_future,
                                            where=where.get(b), key=f"sccopt-agent-0-{self._tag}-{b}")
                               for b in range(len(self._specs))]
        return self._publics()

    def solve_round(self, prices: np.ndarray, rho: float) -> list[BlockSolve]:
        """One round: one task per worker for its blocks' agents, returning only their summaries."""
        self._round_in_window += 1
        arguments = [(self._source_futures[b], self._settings_future, self._state_futures[b], np.array(prices[b]),
                      float(rho)) for b in range(len(self._specs))]
        return self._per_worker(agent_round, arguments,
                                f"sccopt-round-{self._tag}-{self._window}-{self._round_in_window}")

    def advance(self, prices: np.ndarray, rho: float, next_time: float | None) -> list[AgentPublic]:
        """Every block applies its decision and moves to the next window (its new state stays on its worker)."""
        self._window += 1
        self._round_in_window = 0
        where = self._assign()
        self._state_futures = [
            self._submit(agent_advance, self._source_futures[b], self._settings_future, self._state_futures[b],
                         np.array(prices[b]), float(rho), None if next_time is None else float(next_time),
                         where=where.get(b), key=f"sccopt-agent-{self._window}-{self._tag}-{b}")
            for b in range(len(self._specs))]
        return self._publics()

    def _publics(self) -> list[AgentPublic]:
        where = self._assign()
        return self.client.gather([self._submit(agent_public, self._state_futures[b], where=where.get(b),
                                                key=f"sccopt-public-{self._window}-{self._tag}-{b}")
                                   for b in range(len(self._specs))])

    def disclose(self) -> list[BlockTrajectories]:
        """Every block's per-building trajectories (once, at the end)."""
        where = self._assign()
        return self.client.gather([self._submit(agent_disclosure, self._source_futures[b], self._settings_future,
                                                self._state_futures[b], where=where.get(b),
                                                key=f"sccopt-disclosure-{self._tag}-{b}")
                                   for b in range(len(self._specs))])

    def cached_agents(self) -> dict[str, list[str]]:
        """Each worker's cached block agents (diagnostics)."""
        return self.client.run(_cached_agents)

    def close(self) -> None:
        """Release the futures; close the client and the cluster if this pool started them."""
        self._state_futures, self._source_futures, self._settings_future = [], [], None
        super().close()


def _cached_agents(dask_worker=None) -> list[str]:
    return list(getattr(dask_worker, "_sccopt_block_agents", {}))


def open_agent_pool(scheduler=None, *, n_workers: int | None = None, connect_timeout: float = 5.0,
                    retries: int = 2, work_stealing: bool = True) -> SerialAgentPool | DaskAgentPool:
    """The agent pool for ``scheduler`` (the values of :func:`~sccopt.distributed.dask_pool.open_pool`)."""
    return open_pool(scheduler, n_workers=n_workers, connect_timeout=connect_timeout, retries=retries,
                     work_stealing=work_stealing, kinds=(SerialAgentPool, DaskAgentPool))


__all__ = ["DaskAgentPool", "SerialAgentPool", "open_agent_pool"]
