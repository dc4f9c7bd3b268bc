"""The scene's root and the overlay of pinned runs, without a browser (app/scene/view.py, app/scene/overlay.py)."""

from __future__ import annotations

import numpy as np
import pytest
import viser

from app.scene.overlay import MAX_PINS, OverlayPath, PathLayer, Pins, pin_label
from app.scene.view import TRAIL_CHUNK, SceneView, dash_segments
from app.views.colors import RUN_HUES, RUN_HUES_HEX
from app.views.run import prepare_view
from wmr_core import Scenario, simulate


def scene_names(server: viser.ViserServer) -> set[str]:
    return set(server.scene._handle_from_node_name)


def test_scene_view_draws_under_its_root_and_hides_it(viser_server: viser.ViserServer) -> None:
    view = SceneView(viser_server.scene, root="/presenter")
    run = prepare_view(simulate(Scenario(duration=1.0)))
    view.ensure_vehicle(run.result.scenario.vehicle)
    view.show_paths(run.paths)
    names = scene_names(viser_server)
    assert "/presenter/tricycle" in names and "/presenter/paths/actual" in names
    assert not any(n.startswith("/tricycle") or n.startswith("/paths") for n in names)
    assert "/tricycle" in view.pose_nodes  # keys stay relative to the root
    root = viser_server.scene._handle_from_node_name["/presenter"]
    view.root_visible = False
    assert not root.visible and not view.root_visible
    view.root_visible = True
    assert root.visible
    view.remove_all()
    assert not any(n.startswith("/presenter") for n in scene_names(viser_server))


def test_scene_view_without_root_keeps_its_names(viser_server: viser.ViserServer) -> None:
    view = SceneView(viser_server.scene)
    view.ensure_vehicle(Scenario().vehicle)
    assert "/tricycle/body" in scene_names(viser_server)
    view.root_visible = False
    assert not viser_server.scene._handle_from_node_name["/tricycle"].visible
    view.root_visible = True
    assert viser_server.scene._handle_from_node_name["/tricycle"].visible


def test_a_tabs_scene_is_lit_without_the_environment_map_and_shadows(
    viser_server: viser.ViserServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The lighting of app.scene.view.light_scene: sent for a tab's (or a server's) own scene, not for
    a tree under a root, and left on while the tree is hidden (a tab that follows a presenter)."""
    from viser import _messages

    sent: list[object] = []
    interface = viser_server.scene._websock_interface
    queue = interface.queue_message

    def record(message: _messages.Message) -> None:
        sent.append(message)
        queue(message)

    monkeypatch.setattr(interface, "queue_message", record)
    SceneView(viser_server.scene, root="/presenter")
    assert not any(isinstance(m, (_messages.EnvironmentMapMessage, _messages.EnableLightsMessage)) for m in sent)
    assert "/lights/sky" not in scene_names(viser_server)
    view = SceneView(viser_server.scene)
    env = [m for m in sent if isinstance(m, _messages.EnvironmentMapMessage)]
    lights = [m for m in sent if isinstance(m, _messages.EnableLightsMessage)]
    assert len(env) == 1 and env[0].hdri_data is None
    assert len(lights) == 1 and lights[0].enabled and not lights[0].cast_shadow
    sky = viser_server.scene._handle_from_node_name["/lights/sky"]
    assert view.light is sky
    view.root_visible = False
    assert sky.visible


# -- pins: labels and slots ---------------------------------------------------------------------
def test_pin_labels_say_what_differs_with_the_fields_titles() -> None:
    base = Scenario()
    assert pin_label(base, base.model_copy(update={"payload": 10.0}), 2) == "Payload = 10 kg"
    lam = Scenario.model_validate({**base.model_dump(), "controller": {**base.controller.model_dump(), "lam": 0.5}})
    assert pin_label(base, lam, 3) == "λ = 0.5"
    open_loop = Scenario.model_validate({**base.model_dump(), "controller": {"kind": "open_loop"}})
    assert pin_label(base, open_loop, 4) == "open loop"  # a kind stands for its whole group
    assert pin_label(base, base, 5) == "same as on screen (#5)"
    both = lam.model_copy(update={"payload": 5.0, "duration": 12.0})
    label = pin_label(base, both, 6)
    assert label.startswith("λ = 0.5, ") and "(+1 more)" in label


def test_at_most_four_pins_the_oldest_goes_and_each_keeps_its_hue() -> None:
    run = prepare_view(simulate(Scenario(duration=1.0)))
    pins = Pins()
    scenarios = [Scenario(duration=1.0, payload=float(k)) for k in range(6)]
    for n, s in enumerate(scenarios[:4], start=1):
        assert pins.pin(n, s, run)
    assert not pins.pin(4, scenarios[3], run)  # pinned already
    got = pins.pinned(scenarios[0])
    assert [p.slot for p in got] == [1, 2, 3, 4] and len(pins) == MAX_PINS == 4
    assert [p.color for p in got] == list(RUN_HUES_HEX[1:5])
    assert got[0].label == "same as on screen (#1)" and got[1].label == "Payload = 1 kg"
    assert pins.pin(5, scenarios[4], run)  # a fifth: the oldest (#1, slot 1) goes, its slot is reused
    got = pins.pinned(scenarios[0])
    assert len(got) == 4 and [p.slot for p in got] == [2, 3, 4, 1]
    assert got[-1].label == "Payload = 4 kg"
    pins.clear()
    assert pins.pinned(scenarios[0]) == []


def test_pins_draw_through_one_path_layer(viser_server: viser.ViserServer) -> None:
    view = SceneView(viser_server.scene)
    run = prepare_view(simulate(Scenario(duration=1.0)))
    pins = Pins()
    pins.pin(1, Scenario(duration=1.0), run)
    pins.pin(2, Scenario(duration=1.0, payload=3.0), run)
    view.show_pins(pins.pinned(Scenario(duration=1.0)))
    names = scene_names(viser_server)
    assert {"/pins/pin1", "/pins/pin2"} <= names
    node = viser_server.scene._handle_from_node_name["/pins/pin2"]
    assert tuple(int(c) for c in np.asarray(node._impl.props.colors).reshape(-1)[:3]) == RUN_HUES[2]
    pins.clear()
    view.show_pins(pins.pinned(None))
    assert not any(n.startswith("/pins/") for n in scene_names(viser_server))


def test_path_layer_sends_only_what_changed(viser_server: viser.ViserServer) -> None:
    layer = PathLayer(viser_server.scene, "/fan")
    segs = np.zeros((3, 2, 3), np.float32)
    segs[:, 1, 0] = 1.0
    layer.show([OverlayPath("a", segs, (1, 2, 3)), OverlayPath("b", segs, (4, 5, 6))])
    first = layer.nodes["a"]
    layer.show([OverlayPath("a", segs, (7, 8, 9))])
    assert layer.nodes["a"] is first and "b" not in layer.nodes  # updated in place, b removed
    assert tuple(np.asarray(first.colors).reshape(-1)[:3]) == (7, 8, 9)
    layer.clear()
    assert not any(n.startswith("/fan/") for n in scene_names(viser_server))


def test_dashes_keep_about_half_of_the_desired_path() -> None:
    t = np.linspace(0, 2 * np.pi, 1500)
    p = np.column_stack([2 * np.cos(t), 2 * np.sin(t), np.zeros_like(t)]).astype(np.float32)
    segs = np.stack([p[:-1], p[1:]], axis=1)
    dashed = dash_segments(segs, 0.1)
    length = float(np.linalg.norm(dashed[:, 1] - dashed[:, 0], axis=1).sum())
    assert length == pytest.approx(2 * np.pi * 2 / 2, rel=0.05)  # half of the circumference
    # A path simplified to two points (a straight line) is still dashed.
    line = np.array([[[0, 0, 0], [20, 0, 0]]], np.float32)
    dashed = dash_segments(line, 0.5)
    starts_of_dashes = 1 + int(np.sum(np.any(dashed[1:, 0] != dashed[:-1, 1], axis=1)))
    assert starts_of_dashes == 20 and float(np.sum(dashed[:, 1, 0] - dashed[:, 0, 0])) == pytest.approx(10.0)


def test_an_early_end_draws_the_whole_desired_path_and_marks_the_stop(viser_server: viser.ViserServer) -> None:
    result = simulate(Scenario(duration=10.0, steering_limit=0.4))
    assert result.ended_early
    run = prepare_view(result)
    stop = run.paths.stop
    assert stop is not None and stop.t < 10.0 and stop.text.startswith(f"stopped at {stop.t:.1f} s: steering")
    # The desired path covers the whole duration: the circle's full lap (R = 2 m, ω = 1 rad/s, 10 s).
    xy = run.paths.desired.reshape(-1, 3)[:, :2]
    assert np.ptp(xy[:, 0]) == pytest.approx(4.0, abs=0.05) and np.ptp(xy[:, 1]) == pytest.approx(4.0, abs=0.05)
    view = SceneView(viser_server.scene)
    view.show_paths(run.paths)
    assert view.stop_marker.visible and view.stop_label.text == stop.text
    done = prepare_view(simulate(Scenario(duration=1.0)))
    view.show_paths(done.paths)
    assert not view.stop_marker.visible and not view.stop_label.visible
    assert view.start_label.visible and view.start_label.text == "e0 = 0.3 m"


def test_force_arrows_follow_the_torques_and_hide(viser_server: viser.ViserServer) -> None:
    result = simulate(Scenario(duration=2.0))
    run = prepare_view(result)
    view = SceneView(viser_server.scene)
    view.ensure_vehicle(result.scenario.vehicle)
    view.show_track(run.track)
    view.show_torques(result.t, result.tau)
    tau_f = view.nodes["/tricycle/steer/tau_f"]
    assert not tau_f.visible  # off until "Force arrows" is ticked
    view.set_force_arrows(True)
    assert tau_f.visible
    tr = run.track
    i = tr.index(0.0)
    view.show_pose(tr.q[i], tr.r_d[i], float(tr.ref_theta[i]), float(tr.ref_alpha[i]), 0.0)
    pts = np.asarray(tau_f.points)  # type: ignore[attr-defined]
    peak = float(np.abs(result.tau[:, 0]).max())
    assert pts[0, 1, 0] == pytest.approx(0.6 * float(result.tau[0, 0]) / peak, rel=1e-3)  # signed, to scale
    view.set_force_arrows(False)
    assert not tau_f.visible


def test_force_arrows_draw_the_grounds_contact_forces_to_scale(viser_server: viser.ViserServer) -> None:
    """Each wheel's arrow is the signed contact force of the force chart (FORCE_SIGNS * λ) in its
    wheel's frame: front traction −λ1 along e_w and lateral λ2 along e_wn, rear rolling −λ3, −λ4,
    the axle's lateral −λ5; all to one scale (the run's peak force is FORCE_ARROW_M long)."""
    from app.scene.view import CONTACT_ARROWS, FORCE_ARROW_M
    from app.views.charts import FORCE_SIGNS

    result = simulate(Scenario(duration=2.0))
    run = prepare_view(result)
    view = SceneView(viser_server.scene)
    view.ensure_vehicle(result.scenario.vehicle)
    view.show_track(run.track)
    view.show_torques(result.t, result.tau, result)
    assert not any(view.nodes[name].visible for name in CONTACT_ARROWS)  # off until "Force arrows"
    view.set_force_arrows(True)
    assert all(view.nodes[name].visible for name in CONTACT_ARROWS)
    tr = run.track
    t = 1.0
    i = tr.index(t)
    view.show_pose(tr.q[i], tr.r_d[i], float(tr.ref_theta[i]), float(tr.ref_alpha[i]), t)
    forces = np.asarray(result.multipliers) * FORCE_SIGNS
    k = int(np.searchsorted(result.t, t))
    scale = FORCE_ARROW_M / float(np.abs(forces).max())
    front = np.asarray(view.nodes["/tricycle/steer/f_front"].points)  # type: ignore[attr-defined]
    np.testing.assert_allclose(front[0, 1, :2] - front[0, 0, :2], forces[k, :2] * scale, atol=0.02)
    lateral = np.asarray(view.nodes["/tricycle/f_rear_lateral"].points)  # type: ignore[attr-defined]
    assert lateral[0, 1, 1] - lateral[0, 0, 1] == pytest.approx(forces[k, 4] * scale, abs=0.02)
    assert lateral[0, 1, 0] == lateral[0, 0, 0]  # along e_n only
    view.set_force_arrows(False)
    assert not any(view.nodes[name].visible for name in CONTACT_ARROWS)


def test_the_legend_lists_the_force_arrows_while_they_show() -> None:
    from app.scene.legend import legend_html

    assert "contact forces" not in legend_html()
    shown = legend_html(forces=True)
    assert "contact forces" in shown and "τ<sub>f</sub>" in shown and "τ<sub>α</sub>" in shown


def test_the_legend_names_the_run_on_screen_and_lists_its_marks_together() -> None:
    from app.scene.legend import legend_html

    shown = legend_html(current="λ = 2", marks=(("#ff0000", "dots: where the front wheel slides"),))
    assert "actual path c(t), on screen: λ = 2" in shown and "dots: where the front wheel slides" in shown
    assert shown.index("on screen: λ = 2") < shown.index("dots: where")  # the run's own rows first


def test_the_trail_grows_in_small_chunks(viser_server: viser.ViserServer) -> None:
    run = prepare_view(simulate(Scenario(duration=10.0)))
    view = SceneView(viser_server.scene)
    view.ensure_vehicle(run.result.scenario.vehicle)
    view.show_track(run.track)
    tr = run.track

    def at(t: float) -> None:
        i = tr.index(t)
        view.show_pose(tr.q[i], tr.r_d[i], float(tr.ref_theta[i]), float(tr.ref_alpha[i]), t)

    at(0.0)
    assert not any(c.visible for c in view.trail_chunks)
    at(5.0)  # half the run: half of the 200 trail points, in chunks of at most 20 segments
    shown = [c for c in view.trail_chunks if c.visible]
    assert len(shown) == 5 and all(len(c.points) <= TRAIL_CHUNK for c in shown)
    drawn = np.concatenate([c.points for c in shown])
    assert drawn[-1, 1, 0] == pytest.approx(tr.q[tr.index(5.0), 0], abs=0.1)  # it ends at the robot
    at(2.0)  # scrubbed back: the later chunks hide
    assert sum(c.visible for c in view.trail_chunks) == 2


def test_spread_indices_are_the_unique_floored_linspace():
    from app.scene.view import spread_indices

    for k in (2, 3, 200, 1600):
        for n in (k + 1, k + 2, 2 * k - 1, 2 * k, 20_001, 1_000_003):
            expected = np.unique(np.linspace(0, n - 1, k).astype(np.intp))
            np.testing.assert_array_equal(spread_indices(n, k), expected)
