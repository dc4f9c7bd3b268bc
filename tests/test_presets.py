"""Presets (wmr_core.presets): each one simulated, checked for what it is meant to show; the registry is scoped."""

from __future__ import annotations

import signal

import numpy as np
import pytest

from wmr_core import PRESETS, Preset, Scenario, ScenarioError, TrackingController, simulate
from wmr_core.cli import build_parser
from wmr_core.presets import PAPER_EXAMPLES, paper_example


def settle_time(result, fraction: float = 0.01) -> float:
    """First time after which |e| stays below ``fraction`` of its start value."""
    e, t = result.error_norm, result.t
    above = np.nonzero(e > fraction * e[0])[0]
    return float(t[above[-1] + 1]) if above.size else float(t[0])


def late_error(result, after: float = 10.0) -> float:
    """Largest |e| from ``after`` seconds on."""
    return float(result.error_norm[result.t >= after].max())


def variant(preset_name: str, **changes) -> Scenario:
    """The preset's scenario with top-level fields or nested ones (``controller={...}``) changed."""
    data = PRESETS.get(preset_name).scenario.model_dump()
    for key, value in changes.items():
        data[key] = {**data[key], **value} if isinstance(value, dict) else value
    return Scenario.model_validate(data)


@pytest.fixture(scope="module")
def results():
    return {preset.name: simulate(preset.scenario) for preset in PRESETS}


def test_every_preset_is_declared_completely_and_runs(results):
    assert len(set(PRESETS.names())) == len(PRESETS) >= 6
    for preset in PRESETS:
        assert preset.name == preset.name.lower() and " " not in preset.name
        assert preset.title and preset.shows and "docs/physics.md §" in preset.shows
        assert results[preset.name].status == "completed", (preset.name, results[preset.name].reason)


@pytest.mark.parametrize("name", ["paper-example-1", "paper-example-2"])
def test_paper_examples_reproduce_the_papers_torques(results, name):
    """docs/physics.md §5a/§5b: on the path from t0 the simulated torques are the paper's predictions."""
    preset = PRESETS.get(name)
    result = results[name]
    assert preset.paper_torques is not None
    tau = result.tau[len(result.tau) // 10 :]  # past the start-up transient, like the Teaching panel
    np.testing.assert_allclose(np.median(tau[:, 0]), preset.paper_torques[0], rtol=0.01, atol=1e-6)
    np.testing.assert_allclose(np.abs(tau[:, 1]).max(), preset.paper_torques[1], atol=1e-6)
    assert result.error_norm.max() < 1e-6  # starts on the path and stays there


def test_paper_example_keeps_the_teaching_panels_names():
    for label, name in PAPER_EXAMPLES.items():
        assert paper_example(label) == PRESETS.get(name).scenario == paper_example(name)
    with pytest.raises(ScenarioError, match="unknown preset 'Example 3'"):
        paper_example("Example 3")


def test_lambda_fast_settles_faster_than_lambda_slow(results):
    """docs/physics.md §6.2: the error follows e0(1+λt)e^(−λt); a larger λ settles sooner, and costs torque."""
    slow, fast, default = (
        s.controller for s in (PRESETS.get("lambda-slow").scenario, PRESETS.get("lambda-fast").scenario, Scenario())
    )
    assert isinstance(slow, TrackingController) and isinstance(fast, TrackingController)
    assert isinstance(default, TrackingController) and slow.lam < default.lam < fast.lam
    t_slow, t_fast = settle_time(results["lambda-slow"]), settle_time(results["lambda-fast"])
    assert t_fast < t_slow
    # both settle about when their ideal curve does (it falls below 1 % at λt ≈ 6.64)
    for t_settle, lam in ((t_slow, slow.lam), (t_fast, fast.lam)):
        assert t_settle == pytest.approx(6.64 / lam, rel=0.25)
    peak = {name: np.abs(results[name].tau[:, 1]).max() for name in ("lambda-slow", "lambda-fast")}
    assert peak["lambda-fast"] > peak["lambda-slow"]


def test_unknown_payload_leaves_a_larger_error_than_none(results):
    """docs/physics.md §6.3 robustness: a payload the controller does not model leaves a residual error."""
    preset = PRESETS.get("unknown-payload").scenario
    assert preset.payload > 0.0 and preset.trajectory.kind == "spline"
    without = simulate(variant("unknown-payload", payload=0.0))
    assert late_error(results["unknown-payload"]) > 10.0 * late_error(without)


def test_open_loop_drifts_more_than_tracking(results):
    """docs/physics.md §6.3: the paper's open-loop route from α̇(0) = 0 never corrects the error; tracking does."""
    drift = results["open-loop-drift"]
    assert PRESETS.get("open-loop-drift").scenario.controller.kind == "open_loop"
    tracked = simulate(variant("open-loop-drift", controller={"kind": "tracking"}))
    e0 = drift.error_norm[0]
    assert drift.error_norm.max() > 10.0 * e0  # it drifts away from the path
    assert tracked.error_norm[-1] < 1e-3 * e0  # the same start, tracked, converges
    assert late_error(drift) > 1e3 * late_error(tracked)


def test_registration_is_scoped_and_read_by_the_cli(capsys):
    demo = Preset(name="test-demo", title="Test demo", shows="docs/physics.md §9", scenario=Scenario(duration=1.0))
    with PRESETS.registered(demo):
        assert "test-demo" in PRESETS and PRESETS.get("test-demo") is demo
        args = build_parser().parse_args(["simulate", "--preset", "test-demo"])
        assert args.preset == "test-demo"
        with pytest.raises(ValueError, match="already registered"):
            PRESETS.register(Preset(name="test-demo", title="other", shows="", scenario=Scenario()))
    assert "test-demo" not in PRESETS
    with pytest.raises(ScenarioError, match=r"--preset: unknown preset 'test-demo'; choose one of paper-example-1"):
        PRESETS.get("test-demo")
    with pytest.raises(SystemExit):
        build_parser().parse_args(["simulate", "--preset", "test-demo"])
    assert "invalid choice: 'test-demo'" in capsys.readouterr().err


def test_the_servers_preset_option(tmp_path, capsys):
    """``wmr-lab --preset NAME`` offers the same presets; with ``--scenario`` too it is one clear line, status 2."""
    from app.server.cli import build_parser as server_parser
    from app.server.cli import main as server_main

    assert server_parser().parse_args(["--preset", "lambda-fast"]).preset == "lambda-fast"
    path = tmp_path / "s.json"
    path.write_text("{}")
    before = signal.getsignal(signal.SIGTERM)
    try:
        assert server_main(["--preset", "lambda-fast", "--scenario", str(path), "--port", "0"]) == 2
    finally:  # start-up sets its own SIGTERM handler: leave the test process as it was
        signal.signal(signal.SIGTERM, before)
    err = capsys.readouterr().err.strip()
    assert err.startswith("wmr-lab: invalid value: --preset:") and "\n" not in err
    with pytest.raises(SystemExit):
        server_parser().parse_args(["--preset", "no-such-preset"])
    assert "invalid choice: 'no-such-preset'" in capsys.readouterr().err


def _without(preset_name: str, **changes) -> Scenario:
    return variant(preset_name, **changes)


def test_wheel_slides_preset_slides_and_departs_from_the_rigid_run(results):
    r = results["wheel-slides"]
    rigid = simulate(Scenario.model_validate({**PRESETS.get("wheel-slides").scenario.model_dump(), "plant": {}}))
    assert r.sliding[:, 0].any() and not rigid.sliding.any()
    assert np.hypot(*(r.state[:, :2] - rigid.state[:, :2]).T).max() > 0.03


def test_the_numbers_the_robustness_presets_print_come_from_their_runs(results):
    """Every figure in the words of these presets, recomputed: a drift fails here (docs/physics.md §10, §11)."""
    shows = {name: PRESETS.get(name).shows for name in ("wheel-slides", "torque-limit", "tips-over")}
    # wheel-slides: the rigid run's peak demand, the friction run's slide and departure
    slides = results["wheel-slides"]
    rigid = simulate(Scenario.model_validate({**PRESETS.get("wheel-slides").scenario.model_dump(), "plant": {}}))
    assert "up to 3.3 times its grip" in shows["wheel-slides"]
    assert rigid.contact.wheels[0].peak_demand == pytest.approx(3.3, abs=0.05)
    front = slides.sliding[:, 0]
    assert "for about 0.34 s from the start" in shows["wheel-slides"]
    assert front.sum() * slides.scenario.dt == pytest.approx(0.34, abs=0.005) and slides.t[np.argmax(front)] < 0.05
    assert "by about 135 mm" in shows["wheel-slides"]
    assert np.hypot(*(slides.state[:, :2] - rigid.state[:, :2]).T).max() == pytest.approx(0.135, abs=5e-4)
    # the teaching note on the same preset (static/teaching.md)
    from pathlib import Path

    note = Path(__file__).resolve().parents[1].joinpath("static", "teaching.md").read_text(encoding="utf-8")
    note = " ".join(note.split())
    assert "asks the front wheel for 3.3 times what μ = 0.7 can give (|F|/N ≈ 2.3;" in note
    assert rigid.contact.wheels[0].mu_needed == pytest.approx(2.3, abs=0.05)
    assert "slides for about 0.34 s and the robot leaves the rigid run's path by about 135 mm" in note
    assert "(0.74 mm at the end)" in note and slides.error_norm[-1] == pytest.approx(7.4e-4, abs=5e-6)
    # torque-limit: the unlimited run's peak, the saturated controller's peak demand, the error ratio
    limited = results["torque-limit"]
    free = simulate(_without("torque-limit", robustness={"tau_f_max": None}))
    assert "needs up to 1.8 N m" in shows["torque-limit"] and "asks for up to 3.7 N m" in shows["torque-limit"]
    assert np.abs(free.tau[:, 0]).max() == pytest.approx(1.8, abs=0.05)
    assert np.abs(limited.commanded_tau[:, 0]).max() == pytest.approx(3.7, abs=0.05)
    assert "about 1.5x the unlimited run's" in shows["torque-limit"]
    ratio = limited.error_norm[limited.t < 5].mean() / free.error_norm[free.t < 5].mean()
    assert ratio == pytest.approx(1.5, abs=0.05)
    # tips-over: the circle's centripetal acceleration in m/s² and in g
    circle = PRESETS.get("tips-over").scenario.trajectory
    a_lat = circle.radius * circle.omega**2
    assert "(4 m/s², 0.41 g sideways)" in shows["tips-over"]
    assert a_lat == pytest.approx(4.0) and a_lat / PRESETS.get("tips-over").scenario.vehicle.g == pytest.approx(
        0.41, abs=0.005
    )


def test_torque_limit_preset_saturates_and_tracks_worse_than_unlimited(results):
    r = results["torque-limit"]
    free = simulate(_without("torque-limit", robustness={"tau_f_max": None}))
    assert r.saturated[:, 0].any() and np.abs(r.tau[:, 0]).max() <= 0.3
    assert r.error_norm[r.t < 5].mean() > 1.3 * free.error_norm[free.t < 5].mean()


def test_noisy_encoders_preset_has_an_error_floor_above_the_noiseless_run(results):
    r = results["noisy-encoders"]
    clean = simulate(
        _without(
            "noisy-encoders",
            robustness={
                "noise_position": 0.0,
                "noise_heading": 0.0,
                "noise_steering": 0.0,
                "noise_speed": 0.0,
                "noise_steering_rate": 0.0,
            },
        )
    )
    assert r.error_norm[r.t > 10].mean() > 100 * clean.error_norm[clean.t > 10].mean()


def test_tips_over_preset_tips_and_a_low_mass_centre_does_not(results):
    assert results["tips-over"].contact.tips_at is not None
    assert simulate(_without("tips-over", vehicle={"h": 0.1})).contact.tips_at is None
