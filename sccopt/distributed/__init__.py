"""Distributed coordination of the joint building–grid MPC: ADMM over blocks of buildings on Dask.

See docs/distributed.md. Main entry: :class:`DistributedJointMPC` (built once, ``solve(values,
warm_start=previous)`` every window with the parameters of
:func:`sccopt.control.joint_problem.joint_problem`).
"""

from sccopt.distributed.admm import (
    AdmmConvergenceWarning,
    AdmmIteration,
    AdmmNotConverged,
    AdmmResult,
    AdmmSettings,
    DistributedJointMPC,
)
from sccopt.distributed.blocks import BlockPartition, partition_blocks
from sccopt.distributed.dask_pool import DaskPool, SerialPool, open_pool

__all__ = ["AdmmConvergenceWarning", "AdmmIteration", "AdmmNotConverged", "AdmmResult", "AdmmSettings",
           "BlockPartition", "DaskPool", "DistributedJointMPC", "SerialPool", "open_pool", "partition_blocks"]
