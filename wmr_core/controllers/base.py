"""What every controller kind is: a frozen pydantic model that declares itself and prepares the compiled loop's inputs.

A kind (one module of :mod:`wmr_core.controllers`) declares its parameters with
:func:`wmr_core.fields.quantity` and a literal ``kind``; on the class, as class attributes, what the
rest of the lab shows of it (:attr:`ControllerBase.label`, :attr:`~ControllerBase.hue`,
:attr:`~ControllerBase.regulated`, :attr:`~ControllerBase.compared`); and in
:meth:`ControllerBase.kernel_inputs` the :class:`~wmr_core.controllers.modes.Mode` of its compiled
step and its gains vector (:meth:`ControllerBase.gains`): what :func:`wmr_core.simulate` hands
:func:`wmr_core.kernel.run_loop` for it. So the simulation dispatches once, through the config
object, and never asks which kind it holds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from ..fields import quantity
from ..registry import Registry

if TYPE_CHECKING:  # the scenario embeds the controllers: only the annotations name it
    from ..params import VehicleParams
    from ..scenario import Scenario

__all__ = ["CONTROLLERS", "ControllerBase", "KernelInputs", "ModelName", "NO_PLAN"]

#: The dynamic model inside a controller or behind a plant's reported multipliers (docs/physics.md §3, §4).
ModelName = Literal["paper", "exact"]

#: The plan array of a controller that has none (the kernel reads it only in the modes that plan).
NO_PLAN = np.zeros((1, 6))  # zeros: flushing it (simulate() flushes every input) writes nothing


@dataclass(frozen=True)
class KernelInputs:
    """The controller's part of :func:`wmr_core.kernel.run_loop`'s arguments.

    Attributes
    ----------
    mode : int
        The :class:`~wmr_core.controllers.modes.Mode` of the compiled step.
    gains : ndarray, shape (G,)
        The step's gains, in the order the step reads them (:meth:`ControllerBase.gains`); stored
        as a contiguous float64 vector, one compiled signature for every kind.
    ref : ndarray, shape (4, M, 2)
        What the step tracks at its instants (the reference, or a plan).
    planned : ndarray, shape (P, 6)
        A planned state, a path table, or :data:`NO_PLAN`.
    loop : callable or None
        The compiled loop to run: ``None`` for :func:`wmr_core.kernel.run_loop`; a controller whose
        step the shipped kernel has no line for brings its variant
        (:func:`wmr_core.kernel.loop_with`).
    """

    mode: int
    gains: np.ndarray
    ref: np.ndarray
    planned: np.ndarray = field(default_factory=lambda: NO_PLAN)
    loop: Callable[..., tuple[int, int]] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "gains", np.ascontiguousarray(self.gains, dtype=np.float64).reshape(-1))


class ControllerBase(BaseModel):
    """The parameters every controller has: its rate and the dynamic model inside it.

    Subclasses add ``kind: Literal["..."] = "..."`` and their own parameters, set the class
    attributes below that differ, and implement :meth:`gains`, :meth:`kernel_inputs` and
    :meth:`steering_rate_target`.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    #: The kind's name in the GUI's controller list, the comparison's legend and table (the
    #: ``kind`` string stays what files and the command line say); empty: the kind itself.
    label: ClassVar[str] = ""
    #: The comparison's hue: a palette name that app/views/colors.py resolves (``"blue"``, ...); the
    #: default, a member of the last run's family, is for a kind that picks none.
    hue: ClassVar[str] = "dark brown"
    #: The point the law regulates, in words (the comparison's table and its markers).
    regulated: ClassVar[str] = "mass centre c"
    #: Whether :func:`wmr_core.compare.compare` runs this kind (in registration order).
    compared: ClassVar[bool] = True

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

    @classmethod
    def display_label(cls) -> str:
        """:attr:`label`, or the kind itself when the class sets none."""
        return cls.label or Registry.kind_of(cls)

    def ideal_lambda(self) -> float | None:
        """λ of the error dynamics ``e'' + 2λe' + λ²e = 0`` the controller designs (the ideal curve (19)),
        or None for a controller without such a design. The one way the lab reads a controller's λ."""
        return None

    def gains(self) -> np.ndarray:
        """The compiled step's gains vector (:attr:`KernelInputs.gains`), in the order the step reads them."""
        raise NotImplementedError(f"controller kind {self.kind!r} has no gains vector")

    def regulated_offset(self, vehicle: VehicleParams) -> float:
        """Where :attr:`regulated` is: ``c + offset e_t`` (the body axis, forward > 0) [m]; c itself here."""
        return 0.0

    def look_ahead(self) -> tuple[float, float] | None:
        """``(L0, k_v)`` of a look-ahead point at arc length ``s + L0 + k_v u`` past the regulated
        point's projection (the comparison draws it), or None for a law without one."""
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
