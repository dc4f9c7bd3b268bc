"""Compiling ahead: :func:`warm_up` runs every compiled path once, so no user's first run compiles.

A module of its own because it reaches every part of the library (the simulation, the contact
figures, the noise draw, the comparison's trace): :mod:`wmr_core.simulation` and
:mod:`wmr_core.compare` then import each other nowhere. The controllers it compiles for are the
registered ones (:data:`wmr_core.controllers.CONTROLLERS`), so a new kind is warmed up too.
"""

from __future__ import annotations

import time

from .compare import COMPARED, trace
from .contact import contact_report, contact_samples
from .controllers import CONTROLLERS
from .plants import Robustness
from .scenario import Scenario
from .simulation import simulate
from .trajectories import LineTrajectory

__all__ = ["warm_up"]

#: The derived series whose compiled formulas a result reaches through their uncompiled sources.
DERIVED = ("q_dot", "q_ddot", "multipliers", "kinetic_energy", "power", "ref_theta", "contact")


def warm_up() -> float:
    """Compile every signature a run reaches, so that no first run compiles; returns the seconds it took.

    Compiles (or loads from numba's on-disk cache) every signature a run of the lab reaches, so
    that no first run compiles (or writes to the cache): the kernel's path of every registered
    controller kind, the open-loop route from a consistent start on a line, and the array
    signatures of the compiled formulas that the derived series call through their uncompiled
    sources (``q_dot`` reaches ``rates_from_trig`` on arrays). ``tests/test_warm_up.py`` checks
    that nothing is left. It changes nothing else in the process: keeping freed memory for reuse
    is the caller's explicit choice (:func:`wmr_core.keep_freed_memory`).
    """
    started = time.perf_counter()
    runs = [simulate(Scenario(duration=0.01, controller={"kind": kind})) for kind in CONTROLLERS.kinds()]
    runs.append(
        simulate(
            Scenario(
                duration=0.01,
                trajectory=LineTrajectory(),
                controller={"kind": "open_loop"},
                initial={"steering_rate": "consistent"},
            )
        )
    )
    for result in runs:
        for series in DERIVED:
            getattr(result, series)
        if result.scenario.controller.kind in COMPARED:  # the comparison's trace (docs/physics.md §12)
            trace(result)
    # the contact figures' subsampled path (runs above EXACT_BELOW samples) and the per-sample export
    long_run = simulate(Scenario(duration=2.5))
    contact_report(long_run)
    contact_samples(long_run)
    Robustness(noise_position=1e-3).noise(2)  # the compiled noise draw (docs/physics.md §11)
    return time.perf_counter() - started
