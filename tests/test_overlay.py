"""The scene's root and the overlay of pinned runs, without a browser (app/scene.py, app/overlay.py)."""

from __future__ import annotations

import viser

from app.scene import SceneView
from app.view import prepare_view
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
