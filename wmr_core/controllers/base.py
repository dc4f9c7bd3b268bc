"""What every controller kind is: a frozen pydantic model that prepares the compiled loop's inputs.

A kind (one module of :mod:`wmr_core.controllers`) declares its parameters with
:func:`wmr_core.fields.quantity`, a literal ``kind`` and the kernel mode of its compiled step
(:data:`~wmr_core.controllers.tracking.MODE_TRACKING`, ...) in :meth:`ControllerBase.kernel_inputs`:
what :func:`wmr_core.simulate` hands :func:`wmr_core.kernel.run_loop` for it. So the simulation
dispatches once, through the config object, and never asks which kind it holds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from ..fields import quantity
from ..registry import Registry

if TYPE_CHECKING:  # the scenario embeds the controllers: only the annotations name it
    from ..scenario import Scenario

__all__ = ["CONTROLLERS", "ControllerBase", "KernelInputs", "ModelName", "NO_PLAN"]

#: The dynamic model inside a controller or behind a plant's reported multipliers (docs/physics.md §3, §4).
ModelName = Literal["paper", "exact"]

#: The plan array of a controller that has none (the kernel reads it only in the open-loop mode).
NO_PLAN = np.zeros((1, 6))  # zeros: flushing it (simulate() flushes every input) writes nothing


@dataclass(frozen=True)
class KernelInputs:
    """The controller's part of :func:`wmr_core.kernel.run_loop`'s arguments.

    Attributes
    ----------
    mode : int
        The kernel's ``MODE_*`` of the compiled step.
    lam, k_s, eps : float
        The step's gains (those a step does not read are passed as 0).
    ref : ndarray, shape (4, M, 2)
        What the step tracks at its instants (the reference, or a plan).
    planned : ndarray, shape (P, 6)
        A planned state, or :data:`NO_PLAN`.
    """

    mode: int
    lam: float
    k_s: float
    eps: float
    ref: np.ndarray
    planned: np.ndarray = field(default_factory=lambda: NO_PLAN)


class ControllerBase(BaseModel):
    """The parameters every controller has: its rate and the dynamic model inside it.

    Subclasses add ``kind: Literal["..."] = "..."`` and their own parameters, and implement :meth:`kernel_inputs` and :meth:`steering_rate_target`.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: str  # each kind narrows it to its literal (first, so that a dump starts with it)
    rate_hz: float = quantity(
        1000.0,
        label="Control rate",
        unit="Hz",
        hint="torques are held constant between control steps (ZOH)",
        ge=10.0,
        le=10000.0,
        gui_min=50.0,
        gui_max=2000.0,
        step=50.0,
    )
    model: ModelName = "paper"

    def ideal_lambda(self) -> float | None:
        """λ of the error dynamics ``e'' + 2λe' + λ²e = 0`` the controller designs (the ideal curve (19)),
        or None for a controller without such a design."""
        return None

    def steering_rate_target(self, c_ctrl: np.ndarray, state0: np.ndarray, ref0: np.ndarray) -> float:
        """α̇* at t0 (the ``"consistent"`` initial steering rate, docs/physics.md §9)."""
        raise NotImplementedError(f"controller kind {self.kind!r} has no steering-rate target")

    def kernel_inputs(
        self,
        scenario: Scenario,
        t: np.ndarray,
        derivs: np.ndarray,
        state0: np.ndarray,
        e0: np.ndarray,
        e0_dot: np.ndarray,
    ) -> KernelInputs:
        """What the compiled loop needs for this controller.

        Parameters
        ----------
        scenario : Scenario
            The run (this config is its ``controller``).
        t : ndarray, shape (n + 1,)
            The control instants [s].
        derivs : ndarray, shape (4, n + 1, 2)
            The reference and its first three derivatives at ``t``.
        state0 : ndarray, shape (9,)
            The start state.
        e0, e0_dot : ndarray, shape (2,)
            The initial error and its rate.
        """
        raise NotImplementedError(f"controller kind {self.kind!r} does not prepare kernel inputs")


#: The registered controller kinds (each kind's module decorates its class with ``@CONTROLLERS.register``).
CONTROLLERS: Registry[ControllerBase] = Registry("controller")
