"""Fixtures shared by the test modules. Each is function-scoped unless it holds nothing a test
can change: every test gets its own servers and sessions, so no test depends on which ran
before it (the suite can run shuffled: ``pytest -p random_order --random-order``)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest
import viser

from labharness.browser import CHROMIUM

if TYPE_CHECKING:
    from app.server.lab import LabServer
    from app.tab.session import Session
    from tests.app_fakes import FakeClient
    from wmr_core import Scenario

#: Length of the short scenarios [s]: a real run takes milliseconds, not the default's tens.
SHORT_DURATION_S = 1.0

pytest_plugins = ["pytester"]  # runs a small suite in a subprocess (test isolation checks)


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels() -> None:
    """Compile (or load from numba's cache) every kernel once, before the first test: on a fresh
    clone with both cores busy that takes tens of seconds, which no test's deadline should pay
    (the first test of a shuffled run timed out on it). ``tests/test_warm_up.py`` and the
    read-only install tests check compiling itself, in processes of their own."""
    import numpy as np

    import wmr_core
    from app.views.simplify import rdp_keep

    wmr_core.warm_up()
    rdp_keep(np.arange(3.0), np.zeros(3), 0.1)  # the app's one kernel (app/views/simplify.py)


@pytest.fixture()
def viser_server() -> Iterator[viser.ViserServer]:
    """A fresh viser server on a free loopback port (a few ms to start)."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


@pytest.fixture()
def other_viser_server() -> Iterator[viser.ViserServer]:
    """A second server, for a test with two tabs on ``FakeClient``\\ s: a fake tab draws into its
    server's shared scene, so two on one server would overwrite each other's nodes (a real tab
    has a scene of its own)."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()


@pytest.fixture()
def session(viser_server: viser.ViserServer) -> Iterator[Callable[..., tuple[Session, FakeClient]]]:
    """Factory of tabs: ``session(scenario=None, *, server=None, **kw)`` is
    :func:`tests.app_fakes.open_session` on ``server`` (default: this test's :func:`viser_server`),
    a real Session on a fake client with its first run done; every tab it opened is closed after
    the test. A test with a second tab on :func:`other_viser_server` names that fixture before
    this one, so the server outlives the tabs on it."""
    from tests.app_fakes import open_session

    opened: list[Session] = []

    def open_tab(
        scenario: Scenario | None = None, *, server: viser.ViserServer | None = None, **kw: Any
    ) -> tuple[Session, FakeClient]:
        tab, client = open_session(server if server is not None else viser_server, scenario, **kw)
        opened.append(tab)
        return tab, client

    yield open_tab
    for tab in opened:
        tab.close()


# -- the tiers: `make test-fast` runs the tests marked neither browser nor slow -------------------
#: A test that uses one of these fixtures drives Chromium: it is a ``browser`` test, a new one too.
BROWSER_FIXTURES = frozenset({"browser", "new_page"})

#: Files whose every test waits long (the ``slow`` marker), and why. A test can also carry
#: ``@pytest.mark.slow`` itself.
SLOW_FILES: dict[str, str] = {
    "test_docker_commands.py": "builds and installs the wheel, starts the image's command in namespaces",
    "test_fuzz_gui.py": "hypothesis drives a real lab's GUI for many examples",
    "test_readonly_install.py": "starts the lab from a read-only tree, compiling every kernel afresh",
    "test_run_process.py": "starts labs with their run worker processes",
    "test_shared_link.py": "network namespaces and the shared-link benchmark",
    "test_soak_short.py": "a one-minute soak",
    "test_sweep_dask.py": "starts Dask clusters",
}

#: Slow files whose tests load both cores themselves (an image build, a compile of every kernel),
#: and why: ``make test`` runs them by themselves (the ``alone`` marker), after the other
#: slow tests, which run beside the browser tests.
ALONE_FILES: dict[str, str] = {
    "test_docker_commands.py": "builds the wheel and compiles every kernel, two starts at a time",
    "test_readonly_install.py": "compiles every kernel afresh, two starts at a time",
}

#: Tests (``file::name``, every parametrisation) that took a second or more each in a
#: ``pytest --durations=0`` of the rest on a 2-core machine beside other work: most start a fresh
#: interpreter (the CLI, a lab, an export worker), the others run many hypothesis examples or
#: long runs. Measure again when the fast tier nears its 3 minutes (docs/performance.md).
SLOW_TESTS: frozenset[str] = frozenset(
    {
        "test_app_cli.py::test_bad_option_is_invalid_input_naming_it",
        "test_app_cli.py::test_bind_advice_fits_the_error",
        "test_app_cli.py::test_busy_port_exits_with_clear_message",
        "test_app_cli.py::test_ctrl_c_after_start_up_stops_with_status_0",
        "test_app_cli.py::test_ctrl_c_during_start_up_exits_quietly",
        "test_app_cli.py::test_ctrl_c_half_a_second_into_the_imports_exits_quietly",
        "test_app_cli.py::test_help_lists_the_exit_statuses",
        "test_app_cli.py::test_sigterm_that_lands_on_another_thread_still_stops_the_serving_lab",
        "test_app_cli.py::test_simulate_subcommand_is_delegated_to_wmr_core",
        "test_app_cli.py::test_unknown_host_gets_host_advice_not_port_advice",
        "test_app_cli.py::test_unusable_stats_file_is_one_line_at_start_up",
        "test_app_compare.py::test_a_first_comparison_after_warm_up_compiles_nothing",
        "test_app_compare.py::test_compare_draws_four_hued_paths_legend_table_and_csv",
        "test_app_exports.py::test_a_heavy_export_runs_off_the_gui_thread",
        "test_app_exports.py::test_a_worker_process_that_cannot_start_leaves_exports_on_a_thread",
        "test_app_exports.py::test_each_export_button_hands_over_a_file_that_decodes",
        "test_app_exports.py::test_the_export_queue_runs_one_export_at_a_time_at_a_lower_priority",
        "test_app_exports.py::test_the_export_worker_comes_back_after_it_died",
        "test_app_exports.py::test_the_pinned_runs_reach_the_exports",
        "test_app_memory.py::test_a_client_that_left_is_freed_with_its_run",
        "test_app_session.py::test_the_gui_waypoint_limit_is_its_own",
        "test_app_session.py::test_waypoint_drag_and_add_remove_rerun",
        "test_app_sweep.py::test_second_tab_slider_not_blocked_by_a_long_sweep",
        "test_cli_doors.py::test_a_full_standard_output_is_one_line_and_status_2",
        "test_cli_doors.py::test_a_reader_that_leaves_early_gives_141",
        "test_cli_doors.py::test_an_unreachable_scheduler_is_one_line",
        "test_cli_doors.py::test_compare_runs_the_default_scenario_and_a_preset",
        "test_cli_doors.py::test_devices_as_input_read_at_most_the_limit",
        "test_cli_doors.py::test_the_documented_command_lines_run_as_written",
        "test_code_rules.py::test_every_noqa_names_its_codes_and_a_reason",
        "test_code_rules.py::test_every_type_ignore_names_its_error_code",
        "test_code_rules.py::test_importing_the_view_models_loads_no_viser",
        "test_compare.py::test_cli_bad_file_is_one_line",
        "test_compare.py::test_cli_prints_and_writes_the_table",
        "test_control.py::test_on_the_steering_target_the_error_obeys_the_paper_dynamics",
        "test_dynamics.py::test_property_closed_forms_match_kkt",
        "test_dynamics.py::test_property_round_trip",
        "test_export_files.py::test_cli_csv_decimation_flags",
        "test_export_files.py::test_cli_out_writes_each_media_format",
        "test_export_files.py::test_exported_scenario_reproduces_the_run_bit_for_bit",
        "test_export_files.py::test_mp4_decodes_with_its_frames_size_and_motion",
        "test_export_files.py::test_png_charts_decode_and_show_the_series_colours",
        "test_export_files.py::test_svg_charts_carry_the_titles_labels_and_colours_of_the_screen",
        "test_export_files.py::test_the_library_alone_refuses_media_outputs_in_one_line_naming_the_app",
        "test_fuzz_scenario.py::test_any_scenario_ends_in_a_result_or_a_clear_message",
        "test_fuzz_scenario.py::test_extreme_values_end_in_a_result_or_a_clear_message",
        "test_io_cli.py::test_any_json_value_gives_a_scenario_or_a_clear_error",
        "test_io_cli.py::test_cli_bad_robustness_value_is_one_line_naming_the_field",
        "test_io_cli.py::test_cli_closed_stdout_exits_quietly",
        "test_io_cli.py::test_cli_every_robustness_flag_sets_its_scenario_field",
        "test_io_cli.py::test_cli_flags_and_scenario_file",
        "test_io_cli.py::test_cli_friction_plant_at_lambda_10_reports_the_front_wheel_sliding",
        "test_io_cli.py::test_cli_help_lists_the_exit_statuses",
        "test_io_cli.py::test_cli_missing_file_and_schema",
        "test_io_cli.py::test_cli_noise_seed_reproduces_the_run",
        "test_io_cli.py::test_cli_out_dash_is_csv_on_stdout_and_the_summary_on_stderr",
        "test_io_cli.py::test_cli_preset_and_a_scenario_file_together_are_one_clear_error",
        "test_io_cli.py::test_cli_preset_is_the_base_scenario_and_flags_change_it",
        "test_io_cli.py::test_cli_rejects_an_unknown_output_extension",
        "test_io_cli.py::test_cli_rejects_bad_input_without_a_traceback",
        "test_io_cli.py::test_cli_reports_a_run_that_ended_early",
        "test_io_cli.py::test_cli_simulates_the_default_scenario_and_writes_csv",
        "test_io_cli.py::test_cli_torque_limit_saturates_and_the_summary_says_so",
        "test_kinematics.py::test_S_columns_satisfy_the_constraints",
        "test_kinematics.py::test_vectorised_over_leading_axes_and_broadcasting",
        "test_presenter.py::test_a_presenter_and_followers_that_leave_leave_nothing_behind",
        "test_presenter.py::test_followers_see_the_presenters_run_and_cannot_change_it",
        "test_presenter.py::test_presenter_playback_is_live_and_the_charts_follow_at_most_twice_a_second",
        "test_reference.py::test_random_circles_closed_form_equals_integration",
        "test_reference.py::test_random_splines_pose_satisfies_constraints",
        "test_simulation.py::test_a_lean_result_drops_the_cached_series_but_derives_the_same_values",
        "test_simulation.py::test_long_line_run_records_no_subnormal_floats",
        "test_simulation.py::test_the_same_source_runs_uncompiled",
        "test_sweep.py::test_cli_ctrl_c_keeps_what_finished",
        "test_sweep.py::test_cli_refuses_a_malformed_file_in_one_line",
        "test_sweep.py::test_cli_writes_the_csv",
        "test_sweep.py::test_wmr_lab_sweep_is_a_subcommand",
        "test_viser_speedups.py::test_a_fresh_interpreter_skips_them_and_logs_why",
        "test_warm_up.py::test_warm_up_covers_every_compiled_signature",
        "test_wire_bytes.py::test_each_pinned_run_costs_at_most_10_kib_more",
    }
)


def _is_slow(item: pytest.Item) -> bool:
    file = item.path.name
    return file in SLOW_FILES or f"{file}::{getattr(item, 'originalname', item.name)}" in SLOW_TESTS


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.path.name.startswith("test_browser") or BROWSER_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.browser)
        if _is_slow(item):
            item.add_marker(pytest.mark.slow)
        if item.path.name in ALONE_FILES and item.get_closest_marker("slow") is not None:
            item.add_marker(pytest.mark.alone)


# -- viser's "already removed node" warning fails the run --------------------------------------
#: Tests in which viser warned that a node was removed twice. Two tabs sharing one scene, or a
#: close that removes what a parent's removal already took, show up here; pytest reports the
#: warnings only after an item's teardown, so the run, not the test, fails on them.
_DOUBLE_REMOVALS: list[str] = []


def pytest_warning_recorded(warning_message: Any, when: str, nodeid: str, location: Any) -> None:
    if "Attempted to remove already removed node" in str(warning_message.message):
        _DOUBLE_REMOVALS.append(nodeid)


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if _DOUBLE_REMOVALS:
        where = sorted(set(_DOUBLE_REMOVALS))
        terminalreporter.write_line(
            f"viser removed a scene node twice ({len(_DOUBLE_REMOVALS)} warnings) in: {', '.join(where)}", red=True
        )


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if _DOUBLE_REMOVALS and exitstatus == 0:
        session.exitstatus = 1


@pytest.fixture()
def make_lab() -> Iterator[Callable[..., LabServer]]:
    """Factory of real ``LabServer``\\ s on free loopback ports, all stopped after the test.

    Keyword arguments go to ``LabServer``; ``warm_up`` defaults to False (the kernels are
    compiled once per process by the first run anyway)."""
    from app.server.lab import LabServer

    labs: list[LabServer] = []

    def make(**kw: Any) -> LabServer:
        kw.setdefault("warm_up", False)
        lab = LabServer("127.0.0.1", 0, **kw)
        labs.append(lab)
        return lab

    yield make
    for lab in labs:
        lab.stop()


@pytest.fixture()
def short_scenario() -> Scenario:
    """The default scenario cut to :data:`SHORT_DURATION_S`: real runs, fast."""
    from wmr_core import Scenario

    return Scenario(duration=SHORT_DURATION_S)


@pytest.fixture()
def short_lab(make_lab: Callable[..., LabServer], short_scenario: Scenario) -> LabServer:
    """A real ``LabServer`` on a free loopback port whose sessions start on :func:`short_scenario`
    and simulate with the real ``wmr_core.simulate``; stopped after the test."""
    return make_lab(scenario=short_scenario)


# -- the browser ---------------------------------------------------------------------------
def _playwright_sync():
    """playwright's sync API; on CI a missing browser or package fails, elsewhere it skips."""
    if os.environ.get("CI"):
        import playwright.sync_api as sync_api

        assert Path(CHROMIUM).exists(), f"CI needs Debian's chromium at {CHROMIUM} (make test installs it)"
        return sync_api
    sync_api = pytest.importorskip("playwright.sync_api")
    if not Path(CHROMIUM).exists():  # pragma: no cover
        pytest.skip(f"Debian's chromium is not installed at {CHROMIUM} (make test installs it)")
    return sync_api


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium context per module. It keeps no state a test relies on: each test
    opens its own pages (``new_page``) on its own server."""
    from labharness.browser import launch_chromium

    sync_api = _playwright_sync()
    with sync_api.sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        ctx = launch_chromium(p, profile, viewport={"width": 1400, "height": 900}, accept_downloads=True)
        # The lab saves each tab's scenario in localStorage (app/tab/store.py), per origin, and a later
        # test's server may get an earlier one's port: every new page starts with an empty
        # localStorage. sessionStorage survives a reload, so a reload still restores.
        ctx.add_init_script(
            "if (!sessionStorage.getItem('wmr-test-page')) {"
            " sessionStorage.setItem('wmr-test-page', '1'); localStorage.clear(); }"
        )
        yield ctx
        ctx.close()


@pytest.fixture()
def new_page(browser):
    """Factory of browser pages at a URL, all closed after the test."""
    pages = []

    def open_page(url: str):
        page = browser.new_page()
        pages.append(page)
        page.goto(url)
        return page

    yield open_page
    for page in pages:
        if not page.is_closed():
            page.close()
