"""The power grid: network data, DC power flow, the swing descriptor model (Eq. 4–6), simulation,
frequency metrics, plots and grid problem files. See docs/grid.md."""

from sccopt.grid.cases import case9
from sccopt.grid.matpower import read_matpower
from sccopt.grid.network import Bus, Generator, Line, Network
from sccopt.grid.powerflow import PowerFlow, dc_power_flow
from sccopt.grid.swing import GridModel, small_signal_modes, swing_model

__all__ = ["Bus", "Generator", "GridModel", "Line", "Network", "PowerFlow", "case9", "dc_power_flow",
           "read_matpower", "small_signal_modes", "swing_model"]
