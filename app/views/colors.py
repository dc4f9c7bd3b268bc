"""The lab's one colour rule, used by the 3D view, the charts, the legends, the comparison and every overlay.

* What is *asked for* (the desired path r_d(t), the reference pose, the ideal error curve
  e0(1+λt)e^(−λt)) is always :data:`DESIRED` (near-black) and always dashed.
* Each *run* has a hue family of its own (:data:`RUN_FAMILIES`): the run on screen is run 0, the
  pinned runs are runs 1..4 in their slots, and the controller comparison draws its four
  controllers as runs 1..4. Member 0 of a family is the run's hue (:data:`RUN_HUES`): its actual
  path c(t) in the 3D view and its first series in every chart.
* Within one run, the series of one chart get distinct members of the run's family *and* distinct
  dashes: series ``k`` of run ``r`` is :func:`series_color(r, k) <series_color>`, drawn with dash
  ``k`` of ``app.views.charts.RUN_STYLES`` (solid, dashed, dotted, dash-dot, long dash). So τ_f and
  τ_α of one run differ by hue and by dash.
* Runs stay apart: the run hues differ from each other, and series ``k`` of one run differs from
  series ``k`` (the same dash) of every other run. Two series of different runs and different
  index are told apart by their dash.
* Never by colour alone: every run also carries its label (the 3D legend's "pinned: λ = 0.5", the
  charts' series names "τ_f λ = 0.5", the comparison's legend), the run on screen's path is drawn
  wider than the pinned ones, and series of one run differ by dash.
* The overlays have colours of their own: the error segment :data:`ERROR`, the force arrows
  :data:`TAU_F`, :data:`TAU_ALPHA`, :data:`CONTACT`, the slide marks :data:`SLIP` (one per wheel)
  and a limit beside the curves it bounds :data:`LIMIT`.
* None of these is pure red, green or blue: those are the transform gizmos' axes and the world
  axes, so a path never looks like a gizmo.

How far apart is apart (students with a colour-vision deficiency read the lab too;
tests/test_colors.py measures it with :mod:`app.views.color_vision`): every two colours that must be told
apart differ by CIELAB ΔE76 ≥ 20 with normal vision and under simulated protanopia, deuteranopia and
tritanopia (Machado, Oliveira & Fernandes 2009, severity 1.0, in linear RGB). The pairs are: the
run hues (for up to four pins and the run on screen), the desired colour and
the error segment with each other; the force arrows with each other, with every run's path, the
desired path, the error segment and the tricycle they sit on (frame, front wheel, tyres:
app/scene/view.py); the slide marks with each other and with the run on
screen's and the desired path; the members of one family with each other; series 1 across runs
(the pinned runs' second series); the limit with the series of its chart; the ideal curve with
every run's hue. Every colour has a contrast of at least 3:1 (WCAG 2.x, graphics) against the white
page and the 3D view's white background; none is used as text.
"""

from __future__ import annotations

__all__ = [
    "TAU_F",
    "TAU_ALPHA",
    "CONTACT",
    "SLIP",
    "RGB",
    "DESIRED",
    "DESIRED_HEX",
    "RUN_FAMILIES",
    "RUN_HUES",
    "RUN_HUES_HEX",
    "NAMED_HUES",
    "named_hue",
    "ERROR",
    "ERROR_HEX",
    "LIMIT",
    "LIMIT_HEX",
    "hex_of",
    "run_hue",
    "series_color",
    "series_hex",
]

RGB = tuple[int, int, int]

#: The desired path, the reference pose and the ideal error curve (dashed everywhere).
DESIRED: RGB = (40, 40, 48)
#: Each run's hue family, member 0 (its hue) first: the run on screen, then the pinned runs (at
#: most four) in their slots. Member ``k`` colours the run's series ``k`` of a chart.
RUN_FAMILIES: tuple[tuple[RGB, ...], ...] = (
    # the run on screen: warm (orange, red, tan, dark brown, raspberry)
    ((246, 96, 18), (186, 24, 0), (192, 132, 78), (108, 54, 36), (192, 60, 120)),
    # pin 1: blue (blue, indigo, steel, ultramarine, dark teal)
    ((48, 132, 222), (96, 72, 150), (132, 144, 186), (84, 66, 222), (24, 96, 108)),
    # pin 2: purple (purple, plum, orchid, violet, magenta)
    ((150, 36, 162), (78, 0, 84), (210, 102, 210), (114, 66, 216), (180, 36, 120)),
    # pin 3: green (green, cyan, lime, forest, olive)
    ((0, 114, 72), (0, 156, 180), (108, 156, 42), (0, 66, 12), (78, 102, 18)),
    # pin 4: brown (brown, dark brown, sand, khaki, rose brown)
    ((132, 84, 24), (90, 24, 0), (180, 138, 90), (144, 150, 30), (168, 72, 84)),
)
#: The run on screen first, then the pinned runs (at most four), in order: member 0 of each family.
RUN_HUES: tuple[RGB, ...] = tuple(family[0] for family in RUN_FAMILIES)
#: The hues a controller class names (its ``hue``, wmr_core/controllers/base.py; the core knows the
#: names, not the colours): the pinned runs' hues, so the comparison draws its controllers as runs
#: 1..4, and a member of the last family for a kind that names none of these.
NAMED_HUES: dict[str, RGB] = {
    "blue": RUN_FAMILIES[1][0],
    "purple": RUN_FAMILIES[2][0],
    "green": RUN_FAMILIES[3][0],
    "brown": RUN_FAMILIES[4][0],
    "dark brown": RUN_FAMILIES[4][1],
}
#: The error e = r_d − c drawn as a segment in the 3D view (the start error, the playback error).
ERROR: RGB = (222, 108, 126)  # salmon pink
#: The force arrows ("Force arrows"): the drive torque τ_f, the steering torque τ_α, and the
#: ground's contact forces on the wheels.
TAU_F: RGB = (108, 78, 240)  # violet
TAU_ALPHA: RGB = (180, 138, 78)  # ochre, near the steered wheel's amber yet apart from it
CONTACT: RGB = (84, 36, 96)  # plum
#: Where a wheel slides (the friction plant), per wheel: front, right rear, left rear.
SLIP: tuple[RGB, RGB, RGB] = ((210, 18, 30), (198, 12, 186), (132, 66, 234))
#: A limit drawn beside the curves it bounds (friction demand 1), dashed.
LIMIT: RGB = (134, 142, 150)


def hex_of(rgb: RGB) -> str:
    """``(232, 89, 12)`` -> ``"#e8590c"``."""
    return "#{:02x}{:02x}{:02x}".format(*rgb)


DESIRED_HEX = hex_of(DESIRED)
RUN_HUES_HEX = tuple(hex_of(c) for c in RUN_HUES)
ERROR_HEX = hex_of(ERROR)
LIMIT_HEX = hex_of(LIMIT)


def named_hue(name: str) -> RGB:
    """The colour of a palette name of :data:`NAMED_HUES`; an unknown name is a ``KeyError`` listing them."""
    try:
        return NAMED_HUES[name]
    except KeyError:
        raise KeyError(f"no hue named {name!r}; the palette's names: {', '.join(NAMED_HUES)}") from None


def run_hue(slot: int) -> RGB:
    """The hue of run slot ``slot`` (0: the run on screen, 1..4: pinned runs)."""
    return RUN_HUES[slot % len(RUN_HUES)]


def series_color(run_index: int, series_index: int) -> RGB:
    """The colour of series ``series_index`` of a chart for run ``run_index`` (0: the run on
    screen, 1..4: the pinned runs or the compared controllers): member ``series_index`` of the
    run's family (both indices wrap)."""
    family = RUN_FAMILIES[run_index % len(RUN_FAMILIES)]
    return family[series_index % len(family)]


def series_hex(run_index: int, series_index: int) -> str:
    """:func:`series_color` as ``"#rrggbb"``."""
    return hex_of(series_color(run_index, series_index))
