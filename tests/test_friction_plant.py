"""The friction plant (docs/physics.md §11): rolls like the rigid plant below the limit, slides above it."""

from __future__ import annotations

import numpy as np
import pytest

from wmr_core import Scenario, simulate
from wmr_core.plants.friction import SLIDE_FACTOR


def departure(a, b) -> float:
    """Largest distance between the two runs' positions of c [m]."""
    return float(np.hypot(*(a.state[:, :2] - b.state[:, :2]).T).max())


def runs(**changes):
    rigid = simulate(Scenario(**changes))
    sliding = simulate(Scenario(plant={"kind": "friction"}, **changes))
    return rigid, sliding


def test_below_the_limit_it_rolls_like_the_rigid_plant():
    """λ = 2 on the default circle needs |F|/(μN) ≈ 0.4 (docs/physics.md §10): no wheel slides, and the
    regularised friction only creeps by v_lat ~ v_ε: within a few mm over 20 s."""
    rigid, sliding = runs()
    assert rigid.contact.feasible
    assert departure(rigid, sliding) < 5e-3
    assert not sliding.sliding.any()
    assert np.abs(sliding.slip_speed).max() < SLIDE_FACTOR * sliding.scenario.plant.v_eps


def test_with_a_huge_mu_it_is_the_rigid_plant():
    rigid, sliding = runs(vehicle={"mu": 5.0})
    assert departure(rigid, sliding) < 3e-3


def test_above_the_limit_the_front_wheel_slides_off_the_path():
    """λ = 10 needs |F|/(μN) ≈ 2.7 at the front wheel: the wheel slides and the robot departs by tens of mm."""
    rigid, sliding = runs(controller={"kind": "tracking", "lam": 10.0})
    assert not rigid.contact.feasible
    assert departure(rigid, sliding) > 0.03
    front = sliding.sliding[:, 0]
    assert front.any() and front[sliding.t < 0.5].any()  # where the demand exceeds 1: at the start
    assert 0.05 < front.sum() * sliding.scenario.dt < 1.0
    assert sliding.summary()["robustness"]["sliding"]["front"]["slides"]
    assert any("front wheel slides" in line for line in sliding.summary()["robustness"]["lines"])


def test_friction_opposes_the_slip():
    """A robot sliding sideways at rest (v > 0, no rolling, no yaw) is braked: v̇ < 0, with the
    Coulomb limit μ(N_f + N_r)/m once |v| >> v_ε. A flipped tanh sign would accelerate the slide."""
    from wmr_core.contact import static_loads
    from wmr_core.kernel import friction_rates
    from wmr_core.plants.friction import friction_constants

    vehicle = Scenario().vehicle
    cf = friction_constants(vehicle, 0.01)
    for v in (0.001, 0.5):
        rates, v_lat_f, v_lat_r = friction_rates(cf, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, v, 0.0, 0.0, 0.0)
        assert v_lat_f == v_lat_r == v and rates[9] < 0.0
    limit = vehicle.mu * static_loads(vehicle).sum() / vehicle.m  # μ g for a uniform μ
    np.testing.assert_allclose(-rates[9], limit, rtol=1e-9)  # at α = 0 the lateral row is m v̇ = F_f + F_r


def test_an_unrolling_start_rolls():
    """A run starts rolling (v = l_r ω, ω = u tanα/l_a): the first slip speeds are zero."""
    sliding = simulate(Scenario(plant={"kind": "friction"}, duration=0.5))
    np.testing.assert_allclose(sliding.slip_speed[0], 0.0, atol=1e-12)


@pytest.mark.parametrize("v_eps", [0.0, 1e-3, 2.0])
def test_v_eps_outside_its_range_is_one_clear_error(v_eps):
    from pydantic import ValidationError

    from wmr_core import ScenarioError, describe_error

    with pytest.raises((ValidationError, ScenarioError)) as err:
        Scenario(plant={"kind": "friction", "v_eps": v_eps})
    assert describe_error(err.value).startswith("plant.friction.v_eps:")
