"""Presets: named scenarios that show one thing each (the paper's examples, lecture demos).

Each preset is one :class:`Preset` declaration registered in :data:`PRESETS`, the one list the
GUI's presets menu and the command lines (``wmr-lab simulate --preset NAME``, ``wmr-lab --preset
NAME``) read. Adding a preset is one ``PRESETS.register(Preset(...))`` below plus a test that
simulates it and checks what it is meant to show (tests/test_presets.py).

Scenarios are given as plain data validated by :class:`~wmr_core.scenario.Scenario`, so a preset
reads like a scenario file and is checked like one.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Literal

from .errors import ScenarioError
from .scenario import Scenario

__all__ = ["Preset", "PresetRegistry", "PRESETS", "paper_example", "PAPER_EXAMPLES"]


@dataclass(frozen=True)
class Preset:
    """One named scenario and what it shows.

    Parameters
    ----------
    name : str
        Identifier for the command line (``"paper-example-1"``): lower case, words joined by ``-``.
    title : str
        Label in the GUI's presets menu.
    shows : str
        One line: what the run demonstrates, citing docs/physics.md.
    scenario : Scenario
        The run.
    paper_torques : tuple of float, optional
        The paper's predicted ``(τ_f, τ_α)`` [N m], for presets that reproduce a worked example.
    time_window : {"auto", "whole", "transient"}
        The charts' time window the preset opens with: a fast transient is framed, not left as a
        sliver of a long axis; ``"auto"`` (a preset that names none): the charts' own choice, the
        transient when it is short beside the run.
    plan_view : bool
        Open in Plan view (looking straight down: the paths' departure at true scale).
    log_error : bool
        Draw the error chart on a log axis: an error floor of millimetres shows beside the metres of
        the start.
    pin_rigid : bool
        Pin the same scenario on the rigid plant beside the run (:meth:`comparison`): a friction
        preset brings the run it departs from.
    top_charts : tuple of str
        The charts (by key: ``"demand"``, the wheels' friction demand and lifts) the preset opens at
        the top of the chart column, above the error chart: the chart that carries its point is on
        screen without scrolling.

    The GUI applies the view fields in one place when the preset is loaded (app/tab/session.py);
    the command lines ignore them.
    """

    name: str
    title: str
    shows: str
    scenario: Scenario
    paper_torques: tuple[float, float] | None = None
    time_window: Literal["auto", "whole", "transient"] = "auto"
    plan_view: bool = False
    log_error: bool = False
    pin_rigid: bool = False
    top_charts: tuple[str, ...] = ()

    def comparison(self) -> tuple[Scenario, ...]:
        """The scenarios the preset pins beside its run: the rigid plant's run when ``pin_rigid``."""
        if not self.pin_rigid:
            return ()
        return (Scenario.model_validate({**self.scenario.model_dump(), "plant": {"kind": "rigid"}}),)


class PresetRegistry:
    """The registered presets, keyed by name, in registration order."""

    def __init__(self) -> None:
        self._presets: dict[str, Preset] = {}

    def register(self, preset: Preset) -> Preset:
        """Add ``preset``; a name that is taken by another preset is an error."""
        other = self._presets.get(preset.name)
        if other is not None and other is not preset:
            raise ValueError(f"preset name {preset.name!r} is already registered ({other.title})")
        self._presets[preset.name] = preset
        return preset

    def unregister(self, preset: Preset) -> None:
        """Remove ``preset`` (the undo of :meth:`register`)."""
        if self._presets.get(preset.name) is preset:
            del self._presets[preset.name]

    @contextmanager
    def registered(self, preset: Preset) -> Iterator[Preset]:
        """Register ``preset`` for the duration of a ``with`` block (for tests and experiments)."""
        self.register(preset)
        try:
            yield preset
        finally:
            self.unregister(preset)

    def names(self) -> tuple[str, ...]:
        """The preset names, in registration order (the CLI's ``--preset`` choices)."""
        return tuple(self._presets)

    def presets(self) -> tuple[Preset, ...]:
        """The presets, in registration order (the GUI's menu)."""
        return tuple(self._presets.values())

    def get(self, name: str, field: str = "--preset") -> Preset:
        """The preset ``name``; an unknown name is a :class:`ScenarioError` listing the known ones."""
        try:
            return self._presets[name]
        except KeyError:
            raise ScenarioError(field, f"unknown preset {name!r}; choose one of {', '.join(self._presets)}") from None

    def help_text(self) -> str:
        """``--preset``'s help in both command lines: every preset's name and title."""
        return "start from this preset instead of a scenario file: " + "; ".join(
            f"{preset.name} ({preset.title})" for preset in self
        )

    def __getitem__(self, name: str) -> Preset:
        return self.get(name)

    def __contains__(self, name: object) -> bool:
        return name in self._presets

    def __iter__(self) -> Iterator[Preset]:
        return iter(self.presets())

    def __len__(self) -> int:
        return len(self._presets)


#: Every preset of the lab.
PRESETS = PresetRegistry()


def _scenario(**data: Any) -> Scenario:
    """A validated scenario from plain data (like a scenario file), defaults for the rest."""
    return Scenario.model_validate(data)


#: The robot starts exactly on the reference (the paper's worked examples have no initial error).
_ON_PATH = {"lateral": 0.0, "longitudinal": 0.0, "heading": 0.0}

PRESETS.register(
    Preset(
        name="paper-example-1",
        title="Paper example 1: line from rest",
        shows="the paper's example (a): from rest at a = 0.5 m/s², τ_f = r_f M_uu(0) a = 2.95 N m and τ_α = 0 "
        "(docs/physics.md §5a)",
        # From rest the tracking law needs ε >= 0.05 m/s (docs/physics.md §6.2, §9 "Trajectories").
        scenario=_scenario(
            trajectory={"kind": "line", "v0": 0.0, "accel": 0.5},
            initial=_ON_PATH,
            controller={"kind": "tracking", "eps": 0.05},
            duration=10.0,
        ),
        paper_torques=(2.95, 0.0),
    )
)
PRESETS.register(
    Preset(
        name="paper-example-2",
        title="Paper example 2: circle R = 2 m",
        shows="the paper's example (b): steady turning on R = 2 m at ω = 1 rad/s needs zero torques "
        "(docs/physics.md §5b)",
        scenario=_scenario(trajectory={"kind": "circle", "radius": 2.0, "omega": 1.0}, initial=_ON_PATH, duration=20.0),
        paper_torques=(0.0, 0.0),
    )
)
PRESETS.register(
    Preset(
        name="lambda-slow",
        title="λ slow (λ = 0.5)",
        shows="a small λ: the error e0(1+λt)e^(−λt) decays slowly, |e| < 1 mm only after 15.8 s (ideal law: "
        "2 % of e0 at 5.83/λ = 11.7 s), with gentle torques: τ_f peaks at 0.28 N m (docs/physics.md §6.2)",
        scenario=_scenario(controller={"kind": "tracking", "lam": 0.5}, duration=30.0),
    )
)
PRESETS.register(
    Preset(
        name="lambda-fast",
        title="λ fast (λ = 8)",
        shows="a large λ from 50 mm off the default circle: |e| < 1 mm after 0.8 s (ideal law: 2 % of e0 at "
        "5.83/λ = 0.73 s), paid for with torques: τ_f peaks at 2.8 N m. The start asks for about λ² e0 = 3.2 m/s², "
        "within what the ground gives (μ g = 6.9 m/s²); from the default 0.3 m offset λ² e0 = 19 m/s², and the "
        "ground cannot carry that: a rear wheel lifts (docs/physics.md §6.2, §10)",
        # 50 mm, not the default 0.3 m: λ = 8 from 0.3 m needs 25 N m and tips the robot at the start
        scenario=_scenario(
            controller={"kind": "tracking", "lam": 8.0},
            initial={"lateral": 0.05, "longitudinal": 0.0, "heading": 0.0},
            duration=5.0,
        ),
        time_window="transient",
    )
)
PRESETS.register(
    Preset(
        name="unknown-payload",
        title="Unknown payload (20 kg on the spline)",
        shows="a 20 kg payload the controller does not know: the error no longer decays to zero but hovers "
        "at a floor of 0.97 mm (median of the last 5 s, peaks 3.4 mm; the log error axis shows it) "
        "(docs/physics.md §6.3 robustness)",
        scenario=_scenario(trajectory={"kind": "spline"}, payload=20.0, duration=20.0),
        log_error=True,
    )
)
PRESETS.register(
    Preset(
        name="open-loop-drift",
        title="Open-loop drift (the paper's route)",
        shows="the paper's open-loop route from α̇(0) = 0 on the circle: the steering error is never corrected "
        "and |e| grows to 8.2 m at 20 s (docs/physics.md §6.3)",
        scenario=_scenario(controller={"kind": "open_loop"}, initial={"steering_rate": "reference"}, duration=20.0),
    )
)

# ---- robustness: each breaks one of the paper's assumptions (docs/physics.md §10, §11; static/teaching.md)
PRESETS.register(
    Preset(
        name="wheel-slides",
        title="λ too aggressive: the wheel slides",
        shows="the front wheel slides for about 0.34 s from the start and the robot leaves the rigid run's path "
        "(pinned beside it) by about 135 mm: λ = 10 on the default circle asks the front wheel for up to 3.3 "
        "times its grip (the rigid run's |F|/(μN) with the load transfer at h = 0.3 m) (docs/physics.md §11)",
        scenario=_scenario(plant={"kind": "friction"}, controller={"kind": "tracking", "lam": 10.0}, duration=20.0),
        # the rigid run pinned beside it, from above, over the first 6/λ s: the departure at true scale
        time_window="transient",
        plan_view=True,
        pin_rigid=True,
    )
)
PRESETS.register(
    Preset(
        name="torque-limit",
        title="Torque limit: |τ_f| ≤ 0.3 N m, tracking degrades",
        shows="the drive saturates at 0.3 N m where the unlimited run needs up to 1.8 N m (the saturated "
        "controller, falling behind, asks for up to 3.7 N m): the mean error over "
        "the first 5 s is about 1.5x the unlimited run's, and the plots show the commanded against the applied torque (docs/physics.md §11)",
        scenario=_scenario(robustness={"tau_f_max": 0.3}, duration=20.0),
    )
)
PRESETS.register(
    Preset(
        name="noisy-encoders",
        title="Noisy encoders: the error floor rises to millimetres",
        shows="encoder and odometry noise (5 mm, 5 mrad, 0.02 m/s) on the measured state: the error no longer "
        "decays to zero but hovers at a floor of 0.65 mm (median of the last 5 s, peaks 1.4 mm; the log error "
        "axis shows it) set by the noise and λ (docs/physics.md §11)",
        scenario=_scenario(
            robustness={
                "noise_position": 0.005,
                "noise_heading": 0.005,
                "noise_steering": 0.005,
                "noise_speed": 0.02,
                "noise_steering_rate": 0.02,
                "seed": 1,
            },
            duration=20.0,
        ),
        log_error=True,
    )
)
PRESETS.register(
    Preset(
        name="tips-over",
        title="Tips over: high mass centre on a tight fast circle",
        shows="the mass centre 0.8 m high on R = 1 m at ω = 2 rad/s (4 m/s², 0.41 g sideways): a rear "
        "wheel's load goes negative: the right rear wheel lifts from t = 0.00 s and stays off the ground for "
        "10.00 s: the tricycle tips (docs/physics.md §10)",
        scenario=_scenario(
            vehicle={"h": 0.8, "mu": 2.0},
            trajectory={"kind": "circle", "radius": 1.0, "omega": 2.0},
            initial=_ON_PATH,
            duration=10.0,
        ),
        top_charts=("demand",),  # where the lift is drawn, on screen beside the lifted wheel
    )
)

#: The Teaching panel's names of the paper's worked examples and their presets.
PAPER_EXAMPLES = {"Example 1": "paper-example-1", "Example 2": "paper-example-2"}


def paper_example(name: str) -> Scenario:
    """The scenario of the paper's example ``"Example 1"`` or ``"Example 2"`` (or a preset name).

    Raises
    ------
    ScenarioError
        For any other name.
    """
    return PRESETS.get(PAPER_EXAMPLES.get(name, name), field="example").scenario
