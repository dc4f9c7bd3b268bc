"""Plant models: one module per kind, each a pydantic model saying what the kernel simulates.

``PLANTS`` lists the kinds; :data:`PlantConfig` is the scenario field's type (the discriminated
union of the registered kinds). Today: ``"rigid"`` (:mod:`.rigid`).

Adding a plant model: a module here with a class deriving :class:`PlantBase` (a literal
``kind``, its parameters, :meth:`~PlantBase.vehicle` and :attr:`~PlantBase.reported_model`),
decorated ``@PLANTS.register``, imported below.
"""

from __future__ import annotations

from typing import Annotated

from .base import PLANTS, PlantBase

# Importing a kind's module registers it; the registration order is the GUI's.
# isort: split
from .rigid import RigidPlant

__all__ = ["PLANTS", "PlantBase", "PlantConfig", "RigidPlant"]

#: A scenario's plant: the union of the registered kinds, tagged by ``kind``.
PlantConfig = Annotated[PlantBase, PLANTS.field()]
