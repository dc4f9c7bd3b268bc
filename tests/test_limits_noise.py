"""Actuator limits and sensor noise (docs/physics.md §11): applied in the plant / the measurement, unknown to the controller."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from wmr_core import Scenario, ScenarioError, describe_error, simulate
from wmr_core.fields import field_specs
from wmr_core.plants import Robustness


def test_off_by_default_commanded_is_applied():
    r = simulate(Scenario(duration=2.0))
    np.testing.assert_array_equal(r.commanded_tau, r.tau)
    assert not r.saturated.any() and r.summary().robustness.lines == ()


def test_torque_limit_saturates_in_the_plant_and_tracking_degrades():
    free = simulate(Scenario(duration=10.0))
    limit = 0.5 * float(np.abs(free.tau[:, 0]).max())
    r = simulate(Scenario(duration=10.0, robustness={"tau_f_max": limit}))
    assert np.abs(r.tau[:, 0]).max() <= limit
    assert np.abs(r.commanded_tau[:, 0]).max() > limit  # the controller asked for more
    sat = r.saturated[:, 0]
    np.testing.assert_array_equal(r.tau[sat, 0], np.sign(r.commanded_tau[sat, 0]) * limit)
    np.testing.assert_array_equal(r.tau[~sat], r.commanded_tau[~sat])
    assert r.error_norm[: r.t.size // 4].mean() > free.error_norm[: free.t.size // 4].mean()
    assert r.summary().robustness.saturated_time["tau_f"] > 0


def test_steering_rate_limit_holds_alpha_dot():
    free = simulate(Scenario(duration=3.0))
    cap = 0.3 * float(np.abs(free.state[:, 5]).max())
    r = simulate(Scenario(duration=3.0, robustness={"steering_rate_max": cap}))
    assert np.abs(r.state[:, 5]).max() <= cap + 1e-12
    assert np.abs(r.state[:, 5]).max() > 0.9 * cap  # it was reached


def test_noise_is_seeded_reproducible_and_raises_the_error_floor():
    noise = {"noise_position": 0.005, "noise_heading": 0.005, "noise_steering": 0.005, "seed": 7}
    clean = simulate(Scenario(duration=10.0))
    a = simulate(Scenario(duration=10.0, robustness=noise))
    b = simulate(Scenario(duration=10.0, robustness=noise))
    c = simulate(Scenario(duration=10.0, robustness={**noise, "seed": 8}))
    np.testing.assert_array_equal(a.state, b.state)  # same seed: bit for bit
    assert not np.array_equal(a.state, c.state)
    late = a.t > 5.0
    assert a.error_norm[late].mean() > 10 * clean.error_norm[late].mean() + 1e-4
    assert a.error_norm[late].mean() < 0.1  # still tracks
    # the recorded state is the true one: noise enters through the controller only
    assert np.all(np.abs(np.diff(a.state[:, 0])) < 0.01)


def test_robustness_fields_are_declared_for_forms_and_validated():
    specs = field_specs(Robustness)
    assert {"tau_f_max", "tau_alpha_max", "steering_rate_max", "noise_position", "noise_speed"} <= set(specs)
    assert all(spec.unit for spec in specs.values())
    for bad in ({"tau_f_max": -1.0}, {"noise_heading": float("nan")}, {"steering_rate_max": 0.0}, {"seed": -1}):
        with pytest.raises((ValidationError, ScenarioError)) as err:
            Scenario(robustness=bad)
        line = describe_error(err.value)
        assert line.startswith("robustness." + next(iter(bad))) and "\n" not in line


def test_a_scenario_file_round_trips_the_robustness(tmp_path):
    scenario = Scenario(robustness={"tau_f_max": 3.0, "noise_speed": 0.01, "seed": 3}, plant={"kind": "friction"})
    path = tmp_path / "s.json"
    path.write_text(scenario.model_dump_json())
    assert Scenario.model_validate_json(path.read_text()) == scenario


# ---- the fast paths of the friction plant and the noise (bench/bench_simulate.py budgets) -----------------


def test_shifted_sincos_is_sincos_of_the_sum():
    from wmr_core.kernel import SHIFT_SERIES_BELOW, shifted_sincos

    rng = np.random.default_rng(3)
    x0 = rng.uniform(-40.0, 40.0, 400)
    for d in (0.0, 1e-12, -3e-7, 2e-4, -5e-3, SHIFT_SERIES_BELOW, -0.02, 0.7):  # series and the sincos fallback
        for x in x0:
            got = shifted_sincos(np.sin(x), np.cos(x), x, d)
            # the exact sum x + d, not its rounding, is what the series shifts by: compare in long double
            want = np.sin(np.longdouble(x) + np.longdouble(d)), np.cos(np.longdouble(x) + np.longdouble(d))
            assert abs(got[0] - float(want[0])) < 4e-16 * (1.0 + abs(x)) and abs(got[1] - float(want[1])) < 4e-16 * (
                1.0 + abs(x)
            ), (x, d)


def test_noise_is_numpys_standard_normal_stream_scaled():
    """The seed's contract: the noise is ``default_rng(seed).standard_normal((rows, 6)) * sigma``."""
    r = Robustness(noise_position=0.01, noise_heading=0.002, noise_speed=0.1, noise_steering_rate=0.3, seed=5)
    sigma = np.array([0.01, 0.01, 0.002, 0.0, 0.1, 0.3])
    np.testing.assert_array_equal(r.noise(2001), np.random.default_rng(5).standard_normal((2001, 6)) * sigma)
    assert Robustness().noise(2001).shape == (1, 6)  # noiseless: no draw


@pytest.mark.parametrize("plant", ["rigid", "friction"])
def test_substeps_converge_with_limits_and_noise(monkeypatch, plant):
    """Four steps per control period agree with one (RK4's error is O(h⁴), the friction plant's ROS2 O(h²),
    docs/physics.md §11): each step's first stage is the state's own rates, never those of the step before."""
    scenario = Scenario(
        duration=2.0,
        plant={"kind": plant},
        controller={"lam": 10.0},  # the friction plant slides
        robustness={"tau_f_max": 5.0, "noise_heading": 0.003, "noise_steering": 0.003},
    )
    one = simulate(scenario)
    monkeypatch.setattr(Scenario, "substeps", property(lambda self: 4))
    four = simulate(scenario)
    if plant == "friction":
        assert one.sliding[:, 0].any()
    assert np.abs(four.state[:, :2] - one.state[:, :2]).max() < (1e-5 if plant == "friction" else 1e-6)
    assert np.abs(four.state[:, :2] - one.state[:, :2]).max() > 0.0  # it did step differently
