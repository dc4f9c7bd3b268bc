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


def _claims(results) -> dict[str, list[str]]:
    """Every figure each preset's words print, formatted again from its run (or its scenario): a run
    that drifts from its text, or a figure added to the text and not here, fails below."""
    from app.views.status import error_floor, format_length

    def sc(name: str) -> Scenario:
        return PRESETS.get(name).scenario

    def floor(name: str) -> str:
        f = error_floor(results[name])
        assert f is not None
        return (
            f"floor of {format_length(f.median)} (median of the last {f.seconds:.0f} s, peaks {format_length(f.peak)}"
        )

    def settled(name: str) -> float:
        from app.views.status import settled_after

        at = settled_after(results[name].t, results[name].error_norm)
        assert at is not None
        return at

    ex1 = results["paper-example-1"]
    tau1 = ex1.tau[len(ex1.tau) // 10 :]
    fast, slow = results["lambda-fast"], results["lambda-slow"]
    e0_fast, lam_fast = float(fast.error_norm[0]), 8.0
    v = sc("lambda-fast").vehicle
    default_start = simulate(variant("lambda-fast", initial=Scenario().initial.model_dump()))
    assert default_start.contact.tips_at is not None  # "the ground cannot carry that: a rear wheel lifts"
    drift = results["open-loop-drift"]
    noise = sc("noisy-encoders").robustness
    tips = results["tips-over"].contact
    lifted = next(w for w in tips.wheels if w.lifts_at is not None)
    circle = sc("tips-over").trajectory
    assert sc("lambda-fast").controller.lam == lam_fast and sc("lambda-slow").controller.lam == 0.5
    assert float(np.abs(tau1[:, 1]).max()) < 1e-6  # "τ_α = 0"
    return {
        "paper-example-1": [
            f"a = {sc('paper-example-1').trajectory.accel:g} m/s²",
            f"= {np.median(tau1[:, 0]):.2f} N m and τ_α = 0",
        ],
        "paper-example-2": [
            f"R = {sc('paper-example-2').trajectory.radius:g} m at ω = {sc('paper-example-2').trajectory.omega:g} rad/s"
        ],
        "lambda-slow": [
            f"|e| < 1 mm only after {settled('lambda-slow'):.1f} s",
            f"2 % of e0 at 5.83/λ = {5.83 / 0.5:.1f} s",
            f"τ_f peaks at {np.abs(slow.tau[:, 0]).max():.2f} N m",
        ],
        "lambda-fast": [
            f"from {e0_fast * 1e3:.0f} mm off",
            f"|e| < 1 mm after {settled('lambda-fast'):.1f} s",
            f"2 % of e0 at 5.83/λ = {5.83 / lam_fast:.2f} s",
            f"τ_f peaks at {np.abs(fast.tau[:, 0]).max():.1f} N m",
            f"λ² e0 = {lam_fast**2 * e0_fast:.1f} m/s²",
            f"μ g = {v.mu * v.g:.1f} m/s²",
            f"from the default {Scenario().initial.lateral:g} m offset λ² e0 = {lam_fast**2 * Scenario().initial.lateral:.0f} m/s²",
        ],
        "unknown-payload": [f"a {sc('unknown-payload').payload:g} kg payload", floor("unknown-payload")],
        "open-loop-drift": [
            "α̇(0) = 0",
            f"|e| grows to {format_length(float(drift.error_norm[-1]))} at {drift.t[-1]:.0f} s",
        ],
        "wheel-slides": [
            "for about 0.34 s",
            "by about 135 mm",
            f"λ = {sc('wheel-slides').controller.lam:g}",
            "up to 3.3 times",
            f"h = {sc('wheel-slides').vehicle.h:g} m",
        ],
        "torque-limit": [
            f"saturates at {sc('torque-limit').robustness.tau_f_max:g} N m",
            "needs up to 1.8 N m",
            "asks for up to 3.7 N m",
            "the first 5 s is about 1.5x",
        ],
        "noisy-encoders": [
            f"({noise.noise_position * 1e3:g} mm, {noise.noise_heading * 1e3:g} mrad, {noise.noise_speed:g} m/s)",
            floor("noisy-encoders"),
        ],
        "tips-over": [
            f"{sc('tips-over').vehicle.h:g} m high on R = {circle.radius:g} m at ω = {circle.omega:g} rad/s",
            "(4 m/s², 0.41 g sideways)",
            f"the {lifted.wheel} wheel lifts from t = {lifted.lifts_at:.2f} s and stays off the ground for "
            f"{lifted.time_lifted:.2f} s",
        ],
    }


#: Formulas in the words: digits that are not measured figures.
_FORMULAS = ("e0(1+λt)e^(−λt)", "5.83/λ", "2 % of e0", "λ² e0", "M_uu(0)", "e0")


def test_every_figure_in_every_presets_words_is_recomputed_from_its_run(results):
    """Each preset's words state its claim as numbers, each formatted again here from the run
    (wheel-slides', torque-limit's and tips-over's finer figures are recomputed in the test above)."""
    import re

    claims = _claims(results)
    assert set(claims) == set(PRESETS.names())
    for preset in PRESETS:
        text = preset.shows
        for phrase in claims[preset.name]:
            assert phrase in text, (preset.name, phrase, text)
            text = text.replace(phrase, " ")
        text = re.sub(r"docs/physics\.md( §[\d.a-z]+(, §[\d.a-z]+)*)?( robustness)?", " ", text)
        for formula in _FORMULAS:
            text = text.replace(formula, " ")
        assert not re.search(r"\d", text), (preset.name, "a figure no test recomputes", text)


def test_presets_bring_their_own_view_and_comparison():
    """The view a preset opens with is data on the Preset (the session applies it in one place)."""
    fast, slides = PRESETS.get("lambda-fast"), PRESETS.get("wheel-slides")
    assert fast.time_window == "transient" and slides.time_window == "transient" and slides.plan_view
    assert PRESETS.get("noisy-encoders").log_error and PRESETS.get("unknown-payload").log_error
    (rigid,) = slides.comparison()
    assert rigid.plant.kind == "rigid" and rigid.controller == slides.scenario.controller
    assert all(p.comparison() == () for p in PRESETS if p is not slides)
    # λ = 8 is feasible from the preset's start (the text says why the default start is not)
    assert simulate(fast.scenario).contact.feasible


def test_the_teaching_notes_floors_are_the_runs(results):
    """static/teaching.md quotes the status line's floor of noisy-encoders and unknown-payload."""
    from pathlib import Path

    from app.views.status import error_floor, format_length, status_sentence
    from app.views.status import facts_from_result as facts

    note = Path(__file__).resolve().parents[1].joinpath("static", "teaching.md").read_text(encoding="utf-8")
    note = " ".join(note.split())
    noisy, payload = error_floor(results["noisy-encoders"]), error_floor(results["unknown-payload"])
    assert noisy is not None and payload is not None
    line = status_sentence(facts(results["noisy-encoders"]))
    assert f'"{line}"' in note  # the status line quoted whole
    assert f"a floor of about {format_length(noisy.median)} (the median of the last {noisy.seconds:.0f} s;" in note
    assert f"peaks of about {format_length(noisy.peak)})" in note
    assert f"a floor of about {format_length(payload.median)}, the median of the last {payload.seconds:.0f} s" in note


def test_the_teaching_notes_reading_of_the_charts_is_the_labs(results):
    """static/teaching.md's "Reading the charts": the auto window's rule and its two examples, the
    lift's legend words on tips-over, and the presenter's whose-run line, recomputed."""
    from pathlib import Path

    from app.panels.presenter import whose_run_text
    from app.views import charts

    note = Path(__file__).resolve().parents[1].joinpath("static", "teaching.md").read_text(encoding="utf-8")
    note = " ".join(note.split())
    assert charts.TRANSIENT_FACTOR == 6.0 and charts.AUTO_SHARE == 0.15
    assert "the first 6/λ s, when it is under 15 % of the run" in note
    end = charts.x_window(20.0, charts.WINDOWS[1], 4.0)[1]  # λ = 4 on 20 s: the transient
    assert f"λ = 4 on a 20 s run opens on its first {end:g} s ({100 * end / 20.0:g} % of the run)" in note
    assert end < charts.AUTO_SHARE * 20.0
    slow = PRESETS.get("lambda-slow").scenario
    end = charts.x_window(slow.duration, charts.WINDOWS[1], slow.controller.lam)[1]
    assert f"λ = 0.5 on {slow.duration:g} s (lambda-slow) shows all of it (its {end:g} s transient is" in note
    assert f"{100 * end / slow.duration:g} % of the run)" in note and end >= charts.AUTO_SHARE * slow.duration
    lifts = results["tips-over"].contact.wheels[1].lifts_at
    assert lifts is not None
    label = charts.LIFT_LABEL.format(wheel="right rear")
    assert f'("⚠ {label} from {lifts:.2f} s")' in note and PRESETS.get("tips-over").top_charts == ("demand",)
    line = whose_run_text("#3 λ=4", None, "#1 λ=2", "free camera")
    assert (
        line.startswith("**On screen: run #3 λ=4 of the presenter**")
        and "On screen: run #3 λ=4 of the presenter" in note
    )
