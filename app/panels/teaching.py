"""Teaching folder: notes from static/teaching.md and the paper's two worked examples, with the
paper's predicted torques beside the simulated ones."""

from __future__ import annotations

import numpy as np
import viser

from ..static_files import read_static_text

# Paper's predictions (docs/physics.md §5a, §5b): example 1 tau_f = r_f M_uu(0) a, tau_alpha = 0; example 2 zero torques.
PAPER_TORQUES = {"Example 1": (2.95, 0.0), "Example 2": (0.0, 0.0)}
EXAMPLES = {
    "Example 1": "line from rest, a = 0.5 m/s² (ε = 0.05)",
    "Example 2": "circle R = 2 m, ω = 1 rad/s",
}


def paper_example(name: str):
    """The Scenario of the paper's example 1 or 2 (on the path from t0: no initial error)."""
    from wmr_core import ControllerConfig, InitialError, Scenario
    from wmr_core.trajectories import CircleTrajectory, LineTrajectory

    initial = InitialError(lateral=0.0, longitudinal=0.0, heading=0.0)
    if name == "Example 1":
        # From rest the tracking law needs eps >= 0.05 (docs/physics.md §6.2, §9 "Trajectories").
        return Scenario(
            trajectory=LineTrajectory(v0=0.0, accel=0.5),
            initial=initial,
            controller=ControllerConfig(eps=0.05),
            duration=10.0,
        )
    if name == "Example 2":
        return Scenario(trajectory=CircleTrajectory(radius=2.0, omega=1.0), initial=initial, duration=20.0)
    raise ValueError(f"unknown paper example {name!r}")


def comparison_markdown(name: str, result) -> str:
    tau = np.asarray(result.tau, dtype=float)
    n = len(tau)
    core = tau[n // 10 :] if n > 10 else tau  # skip the first 10 % (start-up transient)
    sim_f = float(np.median(core[:, 0])) if n else float("nan")
    sim_a = float(np.max(np.abs(core[:, 1]))) if n else float("nan")
    pf, pa = PAPER_TORQUES[name]
    return (
        f"**{name}**: {EXAMPLES[name]}\n\n"
        "| | paper | simulated |\n|---|---|---|\n"
        f"| τ_f [N m] | {pf:.3g} | {sim_f:.4g} (median) |\n"
        f"| τ_α [N m] | {pa:.3g} | {sim_a:.3g} (max abs) |\n\n"
        f"Run status: {result.status}" + (f" ({result.reason})" if result.reason else "")
    )


class TeachingPanel:
    def __init__(self, gui: viser.GuiApi, guard, on_example) -> None:
        with gui.add_folder("Teaching", expand_by_default=False):
            try:
                notes = read_static_text("teaching.md")
            except (OSError, ValueError) as exc:
                notes = f"_teaching notes not found: {exc}_"
            self.notes = gui.add_markdown(notes)
            self.example = gui.add_dropdown("Paper example", options=tuple(EXAMPLES), initial_value="Example 1")
            self.button = gui.add_button(
                "Paper examples",
                icon=viser.Icon.BOOK,
                hint="load the chosen example and compare the paper's torques with the simulation",
            )
            self.comparison = gui.add_markdown("")

        @self.button.on_click
        @guard
        def _(_event) -> None:
            on_example(str(self.example.value))

    def show_comparison(self, text: str) -> None:
        self.comparison.content = text
