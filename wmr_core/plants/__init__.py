"""Plant models: one module per kind, each a pydantic model saying what the kernel simulates.

``PLANTS`` lists the kinds; :data:`PlantConfig` is the scenario field's type (the discriminated
union of the registered kinds): ``"rigid"`` (:mod:`.rigid`) and ``"friction"`` (:mod:`.friction`).
:class:`Robustness` (:mod:`.robustness`) holds the actuator limits and sensor noise of any plant.

Adding a plant model: a module here with a class deriving :class:`PlantBase` (a literal
``kind``, its parameters, :meth:`~PlantBase.vehicle` and :attr:`~PlantBase.reported_model`),
decorated ``@PLANTS.register``, imported below.
"""

from __future__ import annotations

from typing import Annotated

from .base import PLANTS, PlantBase

# Importing a kind's module registers it; the registration order is the GUI's.
# isort: split
from .friction import FrictionPlant
from .rigid import RigidPlant
from .robustness import Robustness

__all__ = ["PLANTS", "PlantBase", "PlantConfig", "RigidPlant", "FrictionPlant", "Robustness"]

#: A scenario's plant: the union of the registered kinds, tagged by ``kind``.
PlantConfig = Annotated[PlantBase, PLANTS.field()]
