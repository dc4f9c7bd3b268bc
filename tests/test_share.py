"""The share link's pure part (app/tab/share.py): encode and decode, its limits and version, the
fingerprint (no browser; the link in a browser is tests/test_browser_share.py)."""

from __future__ import annotations

import base64
import dataclasses
import json
import zlib

import numpy as np
import pytest

from app.tab import share
from app.tab.share import MAX_VALUE_CHARS, ShareLinkError, decode, encode, fingerprint, fingerprint_figures
from wmr_core import Scenario, simulate
from wmr_core.presets import PRESETS


def _value(payload: object, version: int = share.VERSION) -> str:
    packer = zlib.compressobj(9, zlib.DEFLATED, -15)
    raw = packer.compress(json.dumps(payload).encode()) + packer.flush()
    return f"{version}." + base64.urlsafe_b64encode(raw).decode().rstrip("=")


def test_the_default_scenario_is_a_short_link_and_round_trips() -> None:
    value = encode(Scenario())
    assert value.startswith("1.") and len(value) < 20
    assert decode(value) == share.SharedRun(Scenario())


@pytest.mark.parametrize("preset", list(PRESETS), ids=lambda p: p.name)
def test_every_preset_round_trips_with_its_name_fingerprint_and_pins(preset) -> None:  # type: ignore[no-untyped-def]
    pins = [preset.scenario.model_copy(update={"duration": 3.0}), Scenario()]
    value = encode(preset.scenario, preset=preset.name, pins=pins, fingerprint="0123abcd")
    assert len(value) <= MAX_VALUE_CHARS
    assert all(c.isalnum() or c in "._-" for c in value)  # URL-safe: no percent-encoding needed
    got = decode(value)
    assert got.scenario == preset.scenario and got.preset == preset.name
    assert got.pins == tuple(pins) and got.fingerprint == "0123abcd"


def test_a_group_of_another_kind_is_written_whole_and_floats_exactly() -> None:
    s = Scenario.model_validate(
        {
            "controller": {"kind": "open_loop"},
            "trajectory": {"kind": "spline", "waypoints": [[0.0, 0.0], [1.0 / 3.0, 0.1], [2.0, 1e-7]]},
            "initial": {"steering_rate": 0.1 + 0.2},
            "duration": 3.0,
        }
    )
    diff = share.scenario_diff(Scenario(), s)
    assert diff["controller"]["kind"] == "open_loop" and "vehicle" not in diff
    assert decode(encode(s)).scenario == s  # repr floats: bit for bit


def test_too_long_links_are_refused_naming_the_limit() -> None:
    with pytest.raises(ShareLinkError, match=f"2500 characters long, more than the limit of {MAX_VALUE_CHARS}"):
        decode("1." + "A" * 2498)
    # a scenario whose link cannot fit: the encoder says so (and what to use instead)
    rng = np.random.default_rng(1)
    points = np.cumsum(rng.uniform(0.1, 1.0, size=(200, 2)), axis=0).tolist()
    big = Scenario.model_validate({"trajectory": {"kind": "spline", "waypoints": points}})
    with pytest.raises(ShareLinkError, match="more than the limit of 2000: share it with Save scenario JSON"):
        encode(big)


def test_pins_are_dropped_before_the_scenario_is_refused() -> None:
    rng = np.random.default_rng(2)

    def spline(n: int) -> Scenario:
        points = np.cumsum(rng.uniform(0.1, 1, (n, 2)), 0).tolist()
        return Scenario.model_validate({"trajectory": {"kind": "spline", "waypoints": points}})

    mid, pins = spline(50), [spline(20) for _ in range(3)]
    value = encode(mid, pins=pins)
    assert len(encode(mid)) == len(value) <= MAX_VALUE_CHARS  # with the pins it would not fit
    assert decode(value).scenario == mid and decode(value).pins == ()
    many = [Scenario(duration=float(d)) for d in range(1, 7)]
    assert decode(encode(Scenario(), pins=many)).pins == tuple(many[-4:])  # the newest MAX_PINS


def test_an_inflate_bomb_is_refused_by_its_inflated_size() -> None:
    value = _value({"s": {"x": "a" * 100_000}})
    assert len(value) < MAX_VALUE_CHARS
    with pytest.raises(ShareLinkError, match="more than the limit of 20000 bytes"):
        decode(value)


@pytest.mark.parametrize(
    ("value", "words"),
    [
        ("", "empty"),
        ("hello", "malformed: expected lab=<version>.<data>"),
        ("1.abc$def", "malformed"),
        ("1.AAAA", "damaged"),  # not a deflate stream
        ("1.A", "damaged"),  # not base64
        (_value([1, 2]), "data is malformed"),
        (_value({"s": {}, "extra": 1}), "data is malformed"),
        (_value({"f": "not-hex"}), "data is malformed"),
        (_value({"s": {"duration": -1}}), "scenario is invalid: duration"),
        (_value({"s": {"nonsense": 1}}), "scenario is invalid"),
        (_value({"s": {}}, version=0), "format version 0; this lab opens version 1 only"),
        (_value({"s": {}}, version=2), "format version 2; this lab opens version 1 only"),
    ],
)
def test_a_bad_link_raises_one_line_saying_what(value: str, words: str) -> None:
    with pytest.raises(ShareLinkError, match=words.replace("$", r"\$")) as info:
        decode(value)
    assert "\n" not in str(info.value)


def test_link_url_keeps_the_page_and_replaces_its_query() -> None:
    assert share.link_url("http://10.0.0.5:8080/", "1.q") == "http://10.0.0.5:8080/?lab=1.q"
    assert share.link_url("https://h/lab/?lab=old&x=1#f", "1.q") == "https://h/lab/?lab=1.q"


@pytest.fixture(scope="module")
def run():  # type: ignore[no-untyped-def]
    return simulate(Scenario(duration=2.0))


def _perturbed(result, rel: float):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(0)
    noisy = {
        name: getattr(result, name) * (1 + rel * rng.standard_normal(getattr(result, name).shape))
        for name in ("state", "tau", "reference")
    }
    return dataclasses.replace(result, **noisy)


def test_the_fingerprint_is_eight_hex_digits_of_rounded_figures(run) -> None:  # type: ignore[no-untyped-def]
    fp = fingerprint(run)
    assert len(fp) == 8 and int(fp, 16) >= 0
    figures = fingerprint_figures(run)
    assert figures.startswith("status=completed;samples=2001;t_end=2;")
    assert all(
        len(v.lstrip("-").replace(".", "").lstrip("0")) <= 4 for v in (f.split("=")[1] for f in figures.split(";")[2:])
    )
    assert fingerprint(run.lean()) == fp  # the session's lean run gives the same


@pytest.mark.parametrize("rel", [1e-13, 1e-11, 1e-9])
def test_the_fingerprint_survives_float_noise_below_its_rounding(run, rel: float) -> None:  # type: ignore[no-untyped-def]
    assert fingerprint(_perturbed(run, rel)) == fingerprint(run)


def test_the_fingerprint_changes_with_the_run(run) -> None:  # type: ignore[no-untyped-def]
    assert fingerprint(_perturbed(run, 1e-2)) != fingerprint(run)
    other = simulate(Scenario.model_validate({"duration": 2.0, "controller": {"lam": 2.5}}))
    assert fingerprint(other) != fingerprint(run)
    assert share._figure(3e-9) == "0" and share._figure(-0.0) == "0" and share._figure(float("nan")) == "nan"


# -- a tab opened from a link (real sessions on fake clients: no browser) -----------------------
PAGE = json.dumps({"base": "http://127.0.0.2:8080/", "secure": False})


def _tab(session, items: dict[str, str], start: Scenario | None = None):  # type: ignore[no-untyped-def]
    """A tab (the ``session`` fixture's) whose browser storage holds ``items``, once it has read them."""
    from app.tab.store import MemoryStorage

    storage = MemoryStorage()
    storage.items.update(items)
    tab, _ = session(start or Scenario(duration=1.0), storage=storage, wait=None)
    tab.store.ready.wait(10)
    return tab, storage


def test_a_tab_opened_from_a_link_runs_it_with_its_pins_and_says_it_reproduced(session) -> None:  # type: ignore[no-untyped-def]
    from app.panels.share import SharePanel
    from app.tab.store import LINK_KEY, PAGE_KEY, STORAGE_KEY
    from tests.helpers import wait_for

    sent = Scenario.model_validate({"duration": 1.5, "controller": {"lam": 3.0}})
    pins = (sent.model_copy(update={"payload": 5.0}),)
    value = encode(sent, pins=pins, fingerprint=fingerprint(simulate(sent)))
    saved = Scenario(duration=2.0).model_dump_json()
    tab, storage = _tab(session, {PAGE_KEY: PAGE, LINK_KEY: value, STORAGE_KEY: saved})
    panel = tab.panel(SharePanel)
    wait_for(lambda: tab.current is not None and tab.current.scenario == sent, 20, "the link's run")
    wait_for(lambda: len(tab.pinned()) == 1, 20, "the link's pin")
    assert LINK_KEY not in storage.items  # read once: a reload does not apply it again
    wait_for(lambda: panel.fingerprint.value.endswith("(same as the link's)"), 10, "the check")
    assert panel.url is not None and panel.url.startswith("http://127.0.0.2:8080/?lab=1.")
    back = decode(panel.url.split("?lab=", 1)[1])
    assert back.scenario == sent and back.pins == pins and back.fingerprint == panel.fingerprint.value[:8]
    assert panel.box.value == panel.url


@pytest.mark.parametrize(
    ("value", "words"),
    [
        ("1." + "A" * 2100, "more than the limit of 2000"),
        ("garbage", "malformed"),
        (_value({"s": {}}, version=0), "format version 0; this lab opens version 1 only"),
    ],
)
def test_a_bad_link_opens_the_start_scenario_with_one_line_and_keeps_the_saved_one(
    session,  # type: ignore[no-untyped-def]
    value: str,
    words: str,
) -> None:
    from app.tab.store import LINK_KEY, PAGE_KEY, STORAGE_KEY

    saved = Scenario(duration=2.0).model_dump_json()
    tab, storage = _tab(session, {PAGE_KEY: PAGE, LINK_KEY: value, STORAGE_KEY: saved})
    assert tab.wait_idle(20)
    assert tab.current is not None and tab.current.scenario == tab.start_scenario
    assert [t for t, _ in tab.notifications] == ["Share link not opened"]
    body = tab.notifications[0][1]
    assert words in body and body.endswith("the lab opened its default scenario.") and "\n" not in body
    tab.store.save_later(tab.start_scenario)  # the start run: the saved one stays
    tab.store.flush()
    assert storage.items[STORAGE_KEY] == saved and LINK_KEY not in storage.items


def test_a_preset_link_loads_the_preset_and_the_fingerprint_follows_run(session) -> None:  # type: ignore[no-untyped-def]
    from app.panels import TeachingPanel
    from app.panels.share import FINGERPRINT_AFTER_RUN, SharePanel
    from app.tab.store import LINK_KEY, PAGE_KEY
    from app.views.geometry import RUN_LAST_ORDER
    from tests.helpers import wait_for

    preset = PRESETS["torque-limit"]
    tab, _ = _tab(session, {PAGE_KEY: PAGE, LINK_KEY: encode(preset.scenario, preset=preset.name)})
    wait_for(lambda: tab.current is not None and tab.current.scenario == preset.scenario, 30, "the run")
    assert tab.wait_idle(20)
    panel = tab.panel(SharePanel)
    assert decode(panel.url.split("?lab=", 1)[1]).preset == preset.name  # type: ignore[union-attr]
    assert preset.title in tab.panel(TeachingPanel).comparison.content  # loaded as the preset
    run_order = tab.run_text.order
    assert panel.fingerprint.order == pytest.approx(run_order + FINGERPRINT_AFTER_RUN)
    tab.layout.switch_lecture(True)
    assert panel.fingerprint.order == pytest.approx(RUN_LAST_ORDER + FINGERPRINT_AFTER_RUN)
    tab.layout.switch_lecture(False)
    assert panel.fingerprint.order == pytest.approx(run_order + FINGERPRINT_AFTER_RUN)


def test_fingerprint_from_the_views_error_ends_is_the_same():
    """The panel hashes the error's ends its view carries (not derived again): the same digits."""
    from app.views.run import prepare_run

    slides = next(p for p in PRESETS if p.name == "wheel-slides").scenario.model_copy(update={"duration": 0.5})
    for scenario in (Scenario(duration=1.0), slides):
        view = prepare_run(simulate(scenario))[1]
        assert view.error_ends is not None
        assert fingerprint(view.result, view.error_ends) == fingerprint(view.result)
        assert fingerprint_figures(view.result, view.error_ends) == fingerprint_figures(view.result)


@pytest.mark.parametrize("name", ["wheel-slides", "noisy-encoders", "tips-over"])
def test_a_link_made_from_a_preset_run_reopens_its_view(other_viser_server, session, name: str) -> None:  # type: ignore[no-untyped-def]
    """What the student saw: a link made (by the Copy link panel) after choosing the preset opens a new
    tab on the preset's own view, as choosing it does: time window, log error axis, Plan view, the
    charts on top, and the rigid run pinned beside it (from the link's pins, not twice)."""
    from app.panels.plots import PlotsPanel
    from app.panels.share import SharePanel
    from app.panels.view_controls import ViewPanel
    from app.tab.store import LINK_KEY, PAGE_KEY
    from app.views.charts import AUTO_WINDOW, PRESET_WINDOWS
    from tests.helpers import wait_for

    preset = PRESETS[name]
    from app.tab.store import MemoryStorage

    storage = MemoryStorage()
    storage.items[PAGE_KEY] = PAGE
    student, _ = session(Scenario(duration=1.0), server=other_viser_server, storage=storage, wait=None)
    student.store.ready.wait(10)
    student.load_preset(name)
    wait_for(lambda: student.current is not None and student.current.scenario == preset.scenario, 30, "its run")
    wait_for(lambda: len(student.pinned()) == len(preset.comparison()), 30, "its comparison")
    url = wait_for(
        lambda: (lambda u: u if u and decode(u.split("?lab=", 1)[1]).pins == preset.comparison() else None)(
            student.panel(SharePanel).url
        ),
        20,
        "the link with the pins",
    )
    tab, _ = _tab(session, {PAGE_KEY: PAGE, LINK_KEY: url.split("?lab=", 1)[1]})
    wait_for(lambda: tab.current is not None and tab.current.scenario == preset.scenario, 30, "the link's run")
    assert tab.wait_idle(20)
    plots, view = tab.panel(PlotsPanel), tab.panel(ViewPanel)
    assert plots.time_window.value == PRESET_WINDOWS[preset.time_window]
    assert preset.time_window != "auto" or plots.time_window.value == AUTO_WINDOW
    assert plots.log_error.value == preset.log_error and view.plan.value == preset.plan_view
    assert plots.top == preset.top_charts
    wait_for(lambda: [p.view.result.scenario for p in tab.pinned()] == list(preset.comparison()), 30, "the pins")
    # the same view as the student's, control by control
    assert (plots.time_window.value, plots.log_error.value, view.plan.value) == (
        student.panel(PlotsPanel).time_window.value,
        student.panel(PlotsPanel).log_error.value,
        student.panel(ViewPanel).plan.value,
    )
