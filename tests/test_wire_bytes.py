"""Bytes on the wire per run, measured with a real websocket client against a real LabServer.

What viser sends one tab after a λ change, up to the frame with that run's ``Run`` marker, all
frames as sent (zstd part and raw numpy buffers): at most 40 KiB for a default run with no pinned
run. A control that changes nothing a chart shows does not resend that chart.
"""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from bench.bench_wire import LAM_LABEL, TARGET_KIB, bytes_until_marker, measure, message_kind, wait_first_run
from labharness.viser_ws import ViserClient, frame_breakdown
from tests.helpers import wait_for_async

KIB = 1024


def _ws(lab: Any) -> str:
    return lab.url.replace("http://", "ws://")


def test_a_default_runs_update_is_at_most_40_kib(make_lab) -> None:
    lab = make_lab()  # the default scenario: a 20 s circle at 1 kHz, five charts
    report = asyncio.run(measure(_ws(lab), changes=3))
    for run in report["runs"]:
        kinds = run["by_kind"]
        print(f"λ={run['lam']:g}: {run['total'] / KIB:.1f} KiB {kinds}")
        # the run really was sent: every chart's data and both paths are in these bytes
        assert len(run["by_chart"]) >= 5, run["by_chart"]
        assert kinds.get("line segments", 0) > 1 * KIB
        assert run["total"] == sum(kinds.values())
        assert run["total"] <= TARGET_KIB * KIB, f"{run['total'] / KIB:.1f} KiB > {TARGET_KIB} KiB: {kinds}"


async def _unchanged_charts(url: str) -> tuple[dict[str, int], dict[str, int]]:
    """A λ change (every chart changes), then a μ change: μ only enters the friction demand
    |F|/(μN) (docs/physics.md §10), so the torque, error, force and steering charts are unchanged."""
    async with ViserClient(url, name="wire-skip", replay_timeout=60) as c:
        await c.wait_for_gui(LAM_LABEL, timeout=60)
        await wait_first_run(c)
        lam = 3.0 if abs(float(c.value(LAM_LABEL)) - 3.0) > 1e-9 else 2.5
        first = await bytes_until_marker(c, LAM_LABEL, lam, lam)
        slider = next(  # the friction coefficient's control, whatever unit its label gains
            e
            for e in c.gui.values()
            if (e.label or "").startswith("Friction μ") and e.type in ("GuiSliderMessage", "GuiNumberMessage")
        )
        mu = float(slider.value)
        second = await bytes_until_marker(c, slider.uuid, round(mu + 0.25, 2), lam)
    return first.by_chart, second.by_chart


def test_a_change_that_leaves_a_chart_identical_does_not_resend_it(make_lab) -> None:
    from app.views.charts import PLOTS

    lab = make_lab()
    first, second = asyncio.run(_unchanged_charts(_ws(lab)))
    print("after λ:", first, "after μ:", second)
    titles = {spec.title for spec in PLOTS}  # the charts of the table (not the 4-float playhead strip)
    first = {k: v for k, v in first.items() if k in titles}
    second = {k: v for k, v in second.items() if k in titles}
    assert len(first) == len(PLOTS)  # the λ change resent every chart
    demand = [title for title in second if "demand" in title.lower()]
    assert demand, f"the friction demand chart was not resent after a μ change: {second}"
    assert set(second) == set(demand), f"charts μ does not change were resent: {sorted(set(second) - set(demand))}"


async def _playback_controls(lab: Any) -> dict[str, int]:
    """uPlot data in every frame after a change of the playback Speed and Loop controls, up to a
    probe value the server writes into the ``Run`` field once it has handled both changes (so all
    they queued was sent before the probe, in order)."""
    async with ViserClient(_ws(lab), name="wire-speed", replay_timeout=60) as c:
        await c.wait_for_gui(LAM_LABEL, timeout=60)
        await wait_first_run(c)
        session = lab.wait_for_sessions(1, 30)[0]
        uplot_data: dict[str, int] = {}
        speed = c.element("Speed")
        other = next(o for o in (speed.props.get("options") or []) if o != speed.value)
        loop = not bool(c.value("Loop"))

        def count(data: bytes, t: float) -> None:
            gui_types = {u: e.type for u, e in c.gui.items()}
            for part in frame_breakdown(data):
                if message_kind(part.message, gui_types, {}) == "uPlot data":
                    uplot_data[str(part.message.get("uuid"))] = part.nbytes

        c.add_raw_listener(count)
        await c.set_value("Speed", other)
        await c.set_value("Loop", loop)
        await wait_for_async(
            lambda: session.playback.looping == loop and session.playback.speed == float(str(other).rstrip("x")),
            30,
            "the server to handle the Speed and Loop changes",
        )
        session.run_text.value = "probe"  # written after both were handled: it arrives after what they sent
        await c.wait_for_value("Run", lambda v: v == "probe", timeout=30)
        c.remove_raw_listener(count)
    return uplot_data


def test_the_playback_speed_and_loop_controls_send_no_chart_data(make_lab) -> None:
    lab = make_lab()
    sent = asyncio.run(_playback_controls(lab))
    assert sent == {}, f"uPlot data sent after a Speed/Loop change: {sent}"


@pytest.mark.parametrize("pins", [2])
def test_each_pinned_run_costs_at_most_10_kib_more(make_lab, pins: int) -> None:
    lab = make_lab()
    base = asyncio.run(measure(_ws(lab), changes=2))
    pinned = asyncio.run(measure(_ws(lab), changes=2, pins=pins))
    if pinned["pins"] < pins:
        pytest.skip(pinned["pin_note"] or "could not pin runs")
    extra = pinned["max_total_bytes"] - base["max_total_bytes"]
    print(f"no pins {base['max_total_bytes'] / KIB:.1f} KiB, {pins} pins {pinned['max_total_bytes'] / KIB:.1f} KiB")
    assert pinned["max_total_bytes"] <= (TARGET_KIB + 10 * pins) * KIB
    assert extra <= 10 * KIB * pins, f"{pins} pins cost {extra / KIB:.1f} KiB more"
