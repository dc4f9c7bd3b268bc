"""The lab's palette under colour-vision deficiencies, and its contrast against the page and the 3D view.

The method (app/views/color_vision.py): Machado, Oliveira & Fernandes, "A Physiologically-based Model for
Simulation of Color Vision Deficiency", IEEE TVCG 15(6):1291-1298, 2009, severity 1.0 matrices
applied in linear RGB (sRGB decode, matrix, clip, encode), then CIELAB (D65) and ΔE76. It is checked
first against the figures measured for the old palette (kept here), then applied to app/views/colors.py:
every pair that must be told apart (the pairs its docstring lists) differs by ΔE ≥ 20 with normal
vision and under protanopia, deuteranopia and tritanopia. Pure numpy, no browser.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from app.scene.view import BODY_RGB, FRONT_WHEEL_RGB, TYRE_RGB
from app.views import colors
from app.views.charts import PIN_SERIES, PLOTS, RUN_STYLES
from app.views.color_vision import (
    MACHADO_2009,
    VISIONS,
    contrast,
    delta_e,
    lab,
    linear_to_srgb,
    simulate,
    srgb_to_linear,
)
from app.views.compare import HUES
from app.views.sweep import COLORMAP

#: Least ΔE76 between two colours that must be told apart (app/views/colors.py).
MIN_DELTA_E = 20.0
WHITE = (255, 255, 255)
#: The 3D view's background as Chromium paints it (measured in a screenshot of the lab: the canvas
#: around the grid is pure white) and the charts' page.
VIEW_BACKGROUND = WHITE
PAGE = WHITE
#: Pinned runs at most (app/scene/overlay.py MAX_PINS) plus the run on screen.
RUNS = 5

#: The palette before this one (app/views/colors.py and app/views/compare.py at 4239118), kept to check
#: the method against the figures measured on it.
OLD_RUN_HUES = ((232, 89, 12), (25, 113, 194), (156, 54, 181), (12, 133, 153), (140, 90, 40))
OLD_TAU_ALPHA = (200, 120, 0)
OLD_COMPARE = {"pure_pursuit": (44, 160, 44), "stanley": (214, 39, 40)}


def min_delta_e(a, b) -> tuple[float, str]:
    """The least ΔE of ``a`` and ``b`` over normal vision and the three deficiencies, and where."""
    return min((delta_e(a, b, v), v) for v in VISIONS)


def far_apart(pairs: list[tuple[str, tuple[int, int, int], str, tuple[int, int, int]]]) -> list[str]:
    """The pairs closer than MIN_DELTA_E under some vision, described."""
    out = []
    for na, a, nb, b in pairs:
        d, vision = min_delta_e(a, b)
        if d < MIN_DELTA_E:
            out.append(f"{na} {colors.hex_of(a)} vs {nb} {colors.hex_of(b)}: ΔE {d:.1f} ({vision})")
    return out


# -- the method ------------------------------------------------------------------------------------
def test_the_method_reproduces_the_figures_measured_on_the_old_palette():
    blue, purple, teal = OLD_RUN_HUES[1], OLD_RUN_HUES[2], OLD_RUN_HUES[3]
    # as measured on the lab: pin 1 vs pin 2 under deuteranopia, pin 1 vs pin 3 under tritanopia, the steering
    # torque's arrow vs the actual path under deuteranopia
    assert delta_e(blue, purple, "deuteranopia") == pytest.approx(8.7, abs=0.05)
    assert delta_e(blue, teal, "tritanopia") == pytest.approx(8.9, abs=0.05)
    assert delta_e(OLD_TAU_ALPHA, OLD_RUN_HUES[0], "deuteranopia") == pytest.approx(1.1, abs=0.05)
    # and the comparison's pure pursuit (tab10 green) vs Stanley (tab10 red) under deuteranopia
    assert delta_e(OLD_COMPARE["pure_pursuit"], OLD_COMPARE["stanley"], "deuteranopia") == pytest.approx(7.3, abs=0.05)


def test_the_simulation_keeps_greys_and_round_trips():
    for m in MACHADO_2009.values():
        np.testing.assert_allclose(m.sum(axis=1), 1.0, atol=2e-6)  # white stays white, greys grey
    for vision in VISIONS:
        np.testing.assert_allclose(simulate((128, 128, 128), vision), 128, atol=0.01)
    rgb = np.array([[0, 0, 0], [12, 200, 255], [255, 255, 255]], float)
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(rgb)), rgb, atol=1e-9)
    np.testing.assert_allclose(lab(WHITE), (100, 0, 0), atol=1e-4)
    np.testing.assert_allclose(lab((255, 0, 0)), (53.24, 80.09, 67.20), atol=0.02)  # a textbook value
    assert contrast(WHITE, (0, 0, 0)) == pytest.approx(21.0)
    assert contrast(WHITE, (0x86, 0x8E, 0x96)) == pytest.approx(3.32, abs=0.01)  # the controls' labels, as measured


def test_the_old_palette_fails_the_test():
    old = [(f"run {i}", c, f"run {j}", d) for (i, c), (j, d) in itertools.combinations(enumerate(OLD_RUN_HUES), 2)]
    old.append(("τ_α", OLD_TAU_ALPHA, "run 0", OLD_RUN_HUES[0]))
    assert len(far_apart(old)) >= 3


# -- the palette -------------------------------------------------------------------------------------
def scene_pairs():
    """The 3D view's colours that must be told apart (app/views/colors.py's docstring)."""
    runs = [(f"run {r}", colors.RUN_HUES[r]) for r in range(RUNS)]
    paths = [("desired", colors.DESIRED), *runs, ("error", colors.ERROR)]
    arrows = [("τ_f", colors.TAU_F), ("τ_α", colors.TAU_ALPHA), ("contact", colors.CONTACT)]
    slips = [(f"slide {w}", c) for w, c in zip(("front", "right rear", "left rear"), colors.SLIP, strict=True)]
    tricycle = [("frame", BODY_RGB), ("front wheel", FRONT_WHEEL_RGB), ("tyres", TYRE_RGB)]
    groups = [paths, arrows + paths, slips + [("desired", colors.DESIRED), runs[0]]]
    out = {}
    for group in groups:
        for (na, a), (nb, b) in itertools.combinations(group, 2):
            out[frozenset((na, nb))] = (na, a, nb, b)
    for (na, a), (nb, b) in itertools.product(arrows, tricycle):  # the arrows sit on the tricycle
        out[frozenset((na, nb))] = (na, a, nb, b)
    return list(out.values())


def test_the_3d_views_colours_stay_apart_under_every_vision():
    assert not far_apart(scene_pairs())


def test_a_runs_family_has_distinct_members_and_runs_stay_apart_per_series():
    fam = colors.RUN_FAMILIES
    assert len(fam) == RUNS and all(len(f) >= len(RUN_STYLES) for f in fam)
    assert tuple(f[0] for f in fam) == colors.RUN_HUES
    assert colors.series_color(2, 0) == colors.run_hue(2) and colors.series_color(0, 1) == fam[0][1]
    assert colors.series_hex(RUNS + 1, len(fam[1]) + 1) == colors.hex_of(fam[1][1])  # both wrap
    within = [
        (f"run {r} #{a}", fam[r][a], f"run {r} #{b}", fam[r][b])
        for r in range(RUNS)
        for a, b in itertools.combinations(range(len(fam[r])), 2)
    ]
    assert not far_apart(within)
    # the pinned runs draw these series (app/panels/plots.py PIN_SERIES): the same dash across runs
    pinned = sorted({i for wanted in PIN_SERIES.values() for i in wanted})
    across = [
        (f"run {r} #{k}", fam[r][k], f"run {q} #{k}", fam[q][k])
        for k in pinned
        for r, q in itertools.combinations(range(RUNS), 2)
    ]
    assert not far_apart(across)


def chart_series(spec, pins: int = RUNS - 1):
    """What a chart draws with ``pins`` pinned runs: (run or None for a fixed colour, series index,
    colour, dash pattern or None), as app/panels/plots.py PlotsPanel.show_pins builds it."""
    out = []
    for s in spec.series:
        out.append((None if s.style is None else 0, s.style, s.color, tuple(s.pattern) if s.dash else None))
    for slot in range(1, pins + 1):
        for i in PIN_SERIES.get(spec.key, ()):
            s = spec.series[i].styled(slot)
            out.append((slot, s.style, s.color, tuple(s.pattern) if s.dash else None))
    return out


def _rgb(hex_color: str) -> tuple[int, int, int]:
    return tuple(int(hex_color[i : i + 2], 16) for i in (1, 3, 5))  # type: ignore[return-value]


@pytest.mark.parametrize("spec", PLOTS, ids=lambda s: s.key)
def test_every_chart_with_four_pins_tells_its_series_apart(spec):
    """Series of one run: distinct hue and dash. Series of two runs with the same dash: distinct
    hue. A fixed colour (the ideal curve, the limit): apart from every series it is drawn beside."""
    drawn = chart_series(spec)
    assert len({(c, d) for _, _, c, d in drawn}) == len(drawn), "two series look identical"
    pairs = []
    for (ra, ka, ca, da), (rb, kb, cb, db) in itertools.combinations(drawn, 2):
        same_run = ra is not None and ra == rb
        if same_run:
            assert da != db, f"{spec.key}: run {ra}'s series {ka} and {kb} share a dash"
        if same_run or ra is None or rb is None or da == db:
            pairs.append((f"{spec.key} run {ra} #{ka}", _rgb(ca), f"run {rb} #{kb}", _rgb(cb)))
    assert not far_apart(pairs)


def test_the_compared_controllers_are_runs_of_the_lab_not_tab10():
    assert list(HUES.values()) == list(colors.RUN_HUES[1:5])
    assert not {(44, 160, 44), (214, 39, 40)} & set(HUES.values())
    hues = [("run on screen", colors.RUN_HUES[0])] + [(k, c) for k, c in HUES.items()]
    assert not far_apart([(na, a, nb, b) for (na, a), (nb, b) in itertools.combinations(hues, 2)])


def test_no_colour_is_a_gizmos_pure_axis_colour():
    palette = [*itertools.chain.from_iterable(colors.RUN_FAMILIES), colors.ERROR, colors.TAU_F, colors.TAU_ALPHA]
    palette += [colors.CONTACT, *colors.SLIP, colors.DESIRED, colors.LIMIT]
    for axis in ((255, 0, 0), (0, 255, 0), (0, 0, 255)):
        assert all(delta_e(c, axis) >= MIN_DELTA_E for c in palette)


# -- contrast ----------------------------------------------------------------------------------------
def palette():
    out = [("desired", colors.DESIRED), ("error", colors.ERROR), ("limit", colors.LIMIT)]
    out += [("τ_f", colors.TAU_F), ("τ_α", colors.TAU_ALPHA), ("contact", colors.CONTACT)]
    out += [(f"slide {w}", c) for w, c in enumerate(colors.SLIP)]
    out += [(f"run {r} #{k}", c) for r, f in enumerate(colors.RUN_FAMILIES) for k, c in enumerate(f)]
    return out


@pytest.mark.parametrize(("name", "rgb"), palette(), ids=[n for n, _ in palette()])
def test_every_line_colour_has_3_to_1_against_the_page_and_the_3d_view(name, rgb):
    """WCAG 2.x 1.4.11 (graphics): 3:1. None of these colours is used as text (the legends' labels
    are the page's own text colour beside a swatch), so 4.5:1 is not asked of them."""
    assert contrast(rgb, PAGE) >= 3.0, name
    assert contrast(rgb, VIEW_BACKGROUND) >= 3.0, name


def test_the_sweep_fans_colour_map_has_3_to_1_against_the_3d_view_and_rises_in_lightness():
    ramp = [tuple(int(v) for v in c) for c in COLORMAP]
    assert all(contrast(c, VIEW_BACKGROUND) >= 3.0 for c in ramp)
    for vision in VISIONS:
        lightness = [float(lab(simulate(c, vision))[0]) for c in ramp]
        assert lightness == sorted(lightness), vision
