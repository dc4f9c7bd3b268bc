"""How far apart two colours look, with normal vision and with a colour-vision deficiency: pure numpy.

The measure of the lab's palette (:mod:`app.views.colors`), for readers with and without a colour-vision
deficiency:

* A deficiency is simulated with the matrices of Machado, Oliveira & Fernandes, "A Physiologically-
  based Model for Simulation of Color Vision Deficiency", IEEE Transactions on Visualization and
  Computer Graphics 15(6), 1291-1298 (2009), doi:10.1109/TVCG.2009.113, at severity 1.0
  (protanopia, deuteranopia, tritanopia), applied in *linear* RGB: the sRGB value is decoded
  (IEC 61966-2-1), multiplied by the matrix, clipped to [0, 1] (what a display can show) and
  encoded again.
* Two colours' difference is CIE 1976 ΔE*ab (ΔE76), the Euclidean distance in CIELAB with the
  D65 white of sRGB.
* Contrast is the WCAG 2.x contrast ratio (relative luminance, (L1 + 0.05) / (L2 + 0.05)).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "MACHADO_2009",
    "VISIONS",
    "srgb_to_linear",
    "linear_to_srgb",
    "simulate",
    "lab",
    "delta_e",
    "luminance",
    "contrast",
]

#: Machado et al. (2009), Table 1, severity 1.0: linear RGB -> linear RGB as the dichromat sees it.
MACHADO_2009: dict[str, np.ndarray] = {
    "protanopia": np.array(
        [
            [0.152286, 1.052583, -0.204868],
            [0.114503, 0.786281, 0.099216],
            [-0.003882, -0.048116, 1.051998],
        ]
    ),
    "deuteranopia": np.array(
        [
            [0.367322, 0.860646, -0.227968],
            [0.280085, 0.672501, 0.047413],
            [-0.011820, 0.042940, 0.968881],
        ]
    ),
    "tritanopia": np.array(
        [
            [1.255528, -0.076749, -0.178779],
            [-0.078411, 0.930809, 0.147602],
            [0.004733, 0.691367, 0.303900],
        ]
    ),
}
#: Normal vision first, then the three simulated deficiencies.
VISIONS: tuple[str, ...] = ("normal", *MACHADO_2009)

#: Linear sRGB -> CIE XYZ (IEC 61966-2-1, D65) and the D65 white.
_SRGB_TO_XYZ = np.array(
    [
        [0.4124564, 0.3575761, 0.1804375],
        [0.2126729, 0.7151522, 0.0721750],
        [0.0193339, 0.1191920, 0.9503041],
    ]
)
_WHITE = _SRGB_TO_XYZ @ np.ones(3)

Color = Sequence[float] | np.ndarray


def srgb_to_linear(rgb: Color) -> np.ndarray:
    """8-bit sRGB ``(r, g, b)`` (0..255, any leading shape) -> linear RGB in [0, 1]."""
    c = np.asarray(rgb, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(lin: Color) -> np.ndarray:
    """Linear RGB -> sRGB on 0..255 (floats; clipped to the gamut first)."""
    c = np.clip(np.asarray(lin, dtype=np.float64), 0.0, 1.0)
    return 255.0 * np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def simulate(rgb: Color, vision: str) -> np.ndarray:
    """``rgb`` (0..255) as seen with ``vision`` (one of :data:`VISIONS`), sRGB on 0..255."""
    if vision == "normal":
        return np.asarray(rgb, dtype=np.float64)
    m = MACHADO_2009[vision]
    return linear_to_srgb(srgb_to_linear(rgb) @ m.T)


def lab(rgb: Color) -> np.ndarray:
    """sRGB (0..255) -> CIELAB (L*, a*, b*), D65."""
    xyz = (srgb_to_linear(rgb) @ _SRGB_TO_XYZ.T) / _WHITE
    e, k = 216 / 24389, 24389 / 27
    f = np.where(xyz > e, np.cbrt(xyz), (k * xyz + 16) / 116)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], axis=-1)


def delta_e(a: Color, b: Color, vision: str = "normal") -> float:
    """CIE76 ΔE*ab between sRGB colours ``a`` and ``b`` (0..255) as seen with ``vision``."""
    return float(np.linalg.norm(lab(simulate(a, vision)) - lab(simulate(b, vision))))


def luminance(rgb: Color) -> float:
    """WCAG 2.x relative luminance of an sRGB colour (0..255)."""
    return float(srgb_to_linear(rgb) @ np.array([0.2126, 0.7152, 0.0722]))


def contrast(a: Color, b: Color) -> float:
    """WCAG 2.x contrast ratio of two sRGB colours (1..21)."""
    la, lb = sorted((luminance(a), luminance(b)), reverse=True)
    return (la + 0.05) / (lb + 0.05)
