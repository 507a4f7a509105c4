"""The joint building–grid QP (Eq. 10): solvers agree, the grid follows Gear/BDF, inputs are held."""

import numpy as np
import pytest

from sccopt.buildings.population import generate_population
from sccopt.control.joint_problem import JointWeights, joint_problem
from sccopt.errors import SccoptInputError
from sccopt.grid import case9, swing_model
from sccopt.ocp.grid import MultiRateGrid


@pytest.fixture(scope="module")
def joint():
    cluster = generate_population({"medium_office": 6}, seed=2).cluster
    grid_model = swing_model(case9(), building_bus=[5, 5, 7, 7, 9, 9])
    grid = MultiRateGrid.from_steps(300.0, 10.0, 2)
    problem = joint_problem(cluster, grid_model, grid)
    return cluster, grid_model, grid, problem


@pytest.fixture(scope="module")
def reference(joint):
    return joint[3].ocp.solver("clarabel").solve(require_optimal=True)


def test_objective_matches_ipopt_on_the_same_qp(joint, reference):
    ipopt = joint[3].ocp.solver("ipopt").solve(require_optimal=True)
    assert ipopt.objective == pytest.approx(reference.objective, rel=1e-4)


def test_osqp_solves_the_scaled_joint_qp(joint, reference):
    osqp = joint[3].ocp.solver("osqp").solve(require_optimal=True)  # declared scales, OSQP's own equilibration
    assert osqp.objective == pytest.approx(reference.objective, rel=1e-4)


def test_grid_follows_the_gear_discretisation_and_inputs_are_held(joint, reference):
    cluster, grid_model, grid, problem = joint
    t = reference.transcription
    si = t.sparse_problem(reference.p)
    rows = np.concatenate([np.arange(s.start, s.stop) for s in t.row_slices["grid_dynamics"]])
    residual = (si.A @ reference.y)[rows] - si.l[rows]
    assert np.max(np.abs(residual)) < 1e-6  # pu and rad/s: the BDF equations hold
    held = reference.value(problem.hvac_pu)  # (n_bus, 60) on the fast grid
    for k in range(grid.n_slow):
        block = held[:, k * grid.fast_per_slow:(k + 1) * grid.fast_per_slow]
        assert np.all(block == block[:, :1])  # exactly constant within each 5-min step
    # the per-bus aggregate is the buildings' electric power u / COP in pu
    cooling = reference.value(problem.cooling)
    electric_pu = cooling / np.asarray(cluster.cop)[:, None] / 100e6
    np.testing.assert_allclose(held[:, 0], grid_model.building_incidence @ electric_pu[:, 0], atol=1e-9)


@pytest.mark.parametrize("field", ["comfort", "frequency", "ramp", "generator_cost"])
def test_negative_weights_are_refused_as_non_convex(field):
    with pytest.raises(SccoptInputError, match=rf"weights.{field} = -1.0 .* non-convex"):
        JointWeights(**{field: -1.0})


def test_bad_grid_and_mapping():
    with pytest.raises(SccoptInputError, match="does not divide"):
        MultiRateGrid.from_steps(300.0, 7.0, 2)
    with pytest.raises(SccoptInputError, match="42"):
        swing_model(case9(), building_bus=[5, 42])
    cluster = generate_population({"medium_office": 3}, seed=2).cluster
    with pytest.raises(SccoptInputError, match="connects 2 buildings; the cluster has 3"):
        joint_problem(cluster, swing_model(case9(), building_bus=[5, 7]), MultiRateGrid.from_steps(300.0, 10.0, 1))
