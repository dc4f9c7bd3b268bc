"""The lab's one colour rule, used by the 3D view, the charts, the legend and every overlay.

* What is *asked for* (the desired path r_d(t), the reference pose, the ideal error curve
  e0(1+λt)e^(−λt)) is always :data:`DESIRED` and always dashed.
* Each *run* has a hue of its own, used for its actual path c(t) and all of its curves: the run on
  screen is ``RUN_HUES[0]``, pinned runs take the next free ones (:data:`RUN_HUES`).
* Within one run, curves are told apart by dash and width, never by another hue.
* None of these is pure red, green or blue: those are the transform gizmos' axes and the world
  axes, so a path never looks like a gizmo.
"""

from __future__ import annotations

__all__ = [
    "TAU_F",
    "TAU_ALPHA",
    "CONTACT",
    "RGB",
    "DESIRED",
    "DESIRED_HEX",
    "RUN_HUES",
    "RUN_HUES_HEX",
    "ERROR",
    "ERROR_HEX",
    "LIMIT_HEX",
    "hex_of",
    "run_hue",
]

RGB = tuple[int, int, int]

#: The desired path, the reference pose and the ideal error curve (dashed everywhere).
DESIRED: RGB = (40, 40, 48)
#: The run on screen first, then the pinned runs (at most four), in order.
RUN_HUES: tuple[RGB, ...] = (
    (232, 89, 12),  # orange: the run on screen
    (25, 113, 194),  # blue
    (156, 54, 181),  # purple
    (12, 133, 153),  # teal
    (140, 90, 40),  # brown
)
#: The error e = r_d − c drawn as a segment in the 3D view (the start error, the playback error).
ERROR: RGB = (214, 51, 108)
#: The force arrows ("Force arrows"): the drive torque τ_f, the steering torque τ_α, and the
#: ground's contact forces on the wheels.
TAU_F: RGB = (112, 72, 232)  # violet
TAU_ALPHA: RGB = (200, 120, 0)  # dark amber, the steered wheel's family
CONTACT: RGB = (90, 110, 130)  # slate
#: A limit drawn beside the curves it bounds (friction demand 1).
LIMIT_HEX = "#868e96"


def hex_of(rgb: RGB) -> str:
    """``(232, 89, 12)`` -> ``"#e8590c"``."""
    return "#{:02x}{:02x}{:02x}".format(*rgb)


DESIRED_HEX = hex_of(DESIRED)
RUN_HUES_HEX = tuple(hex_of(c) for c in RUN_HUES)
ERROR_HEX = hex_of(ERROR)


def run_hue(slot: int) -> RGB:
    """The hue of run slot ``slot`` (0: the run on screen, 1..4: pinned runs)."""
    return RUN_HUES[slot % len(RUN_HUES)]
