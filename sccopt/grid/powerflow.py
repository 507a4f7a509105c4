"""DC power flow: bus angles, line flows and the slack generator's dispatch.

``B θ = P_gen − P_load − G_s − P_shift`` with ``B = Cᵀ diag(1/(x·tap)) C``, the reference bus's
angle fixed at its case value (MATPOWER's convention) and its first generator picking up the
balance. Line flow ``P_ft = (θ_f − θ_t − φ) / (x·tap)``. The same equations as MATPOWER's
``rundcpf``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from sccopt.errors import SccoptInputError
from sccopt.grid.network import Network


@dataclass(frozen=True)
class PowerFlow:
    """A DC power-flow solution.

    Attributes
    ----------
    network : the solved network
    angle_rad : (n_bus,) bus voltage angles, rad (order of ``network.buses``)
    line_flow_pu : (n_line,) active flow from ``from_bus`` to ``to_bus``, pu
    generator_pu : (n_gen,) generator dispatch, pu (the slack generator's includes the balance)
    injection_pu : (n_bus,) net injection into the network ``B θ``, pu
    """

    network: Network
    angle_rad: np.ndarray
    line_flow_pu: np.ndarray
    generator_pu: np.ndarray
    injection_pu: np.ndarray

    @property
    def angle_deg(self) -> np.ndarray:
        """(n_bus,) bus angles, degrees."""
        return np.rad2deg(self.angle_rad)

    @property
    def line_flow_mw(self) -> np.ndarray:
        """(n_line,) line flows, MW."""
        return self.line_flow_pu * self.network.base_mva

    @property
    def generator_mw(self) -> np.ndarray:
        """(n_gen,) generator dispatch, MW."""
        return self.generator_pu * self.network.base_mva

    @property
    def line_loading(self) -> np.ndarray:
        """(n_line,) |flow| / rating (NaN where the rating is 0 = unlimited)."""
        rating = np.array([ln.rating_mw for ln in self.network.lines], dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(rating > 0, np.abs(self.line_flow_mw) / rating, np.nan)


def fixed_injection_pu(network: Network) -> np.ndarray:
    """(n_bus,) the constant withdrawals per bus, pu: load Pd + shunt Gs + phase-shifter injections."""
    gs = np.array([b.gs_mw for b in network.buses]) / network.base_mva
    return network.load_pu + gs + network.shift_injection_pu()


def dc_power_flow(network: Network, generator_mw: np.ndarray | None = None) -> PowerFlow:
    """Solve the DC power flow of ``network``.

    Parameters
    ----------
    network : Network
    generator_mw : (n_gen,) dispatch, MW (default: each generator's ``pg_mw``); the first
        generator at the reference bus is replaced by the balance.

    Raises
    ------
    SccoptInputError
        If no generator sits at the reference bus.
    """
    n = network.n_bus
    ref = network.bus_index(network.reference_bus)
    gen = np.array([g.pg_mw for g in network.generators], dtype=float) if generator_mw is None else \
        np.asarray(generator_mw, dtype=float).reshape(network.n_gen)
    gen_pu = gen / network.base_mva
    slack = [i for i, g in enumerate(network.generators) if g.bus == network.reference_bus]
    if not slack:
        raise SccoptInputError(f"{network.name}: no generator at the reference bus {network.reference_bus}; "
                               "the DC power flow needs one to pick up the balance")
    B = network.susceptance_matrix().tocsc()
    C_gen = network.generator_bus_matrix()
    p_bus = C_gen @ gen_pu - fixed_injection_pu(network)
    theta = np.zeros(n)
    theta[ref] = np.deg2rad(network.buses[ref].angle_deg)
    others = np.array([i for i in range(n) if i != ref], dtype=int)
    if others.size:
        rhs = p_bus[others] - B[others][:, [ref]].toarray().reshape(-1) * theta[ref]
        theta[others] = spla.spsolve(B[others][:, others].tocsc(), rhs)
    injection = B @ theta
    gen_pu = gen_pu.copy()
    gen_pu[slack[0]] += injection[ref] - p_bus[ref]
    susceptance = network.line_susceptances()
    shift = np.deg2rad([ln.shift_deg for ln in network.lines])
    flows = susceptance * (network.line_incidence() @ theta - shift) if network.lines else np.zeros(0)
    return PowerFlow(network=network, angle_rad=theta, line_flow_pu=flows, generator_pu=gen_pu,
                     injection_pu=injection)
