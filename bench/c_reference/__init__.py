"""The C reference loop: wmr_core's compiled closed loop written plainly in C, loaded with ctypes.

``wmr_loop.c`` is the tracking-mode loop of :func:`wmr_core.kernel.run_loop` (controller
at the control rate, zero-order hold, RK4 plant on the reduced dynamics; docs/physics.md §4,
§6.2, §9) in C99 with libm only. It is compiled on demand by the machine's gcc, without
``-ffast-math`` and without FMA contraction, so that it computes the same IEEE results as numba's
default build: :func:`prepare` gives both loops the same inputs, and the test
(``tests/test_c_reference.py``) checks that their recorded states agree. That agreement is what
makes the C timing of ``bench/bench_c_reference.py`` a timing of the same loop.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from wmr_core import Scenario, TrackingController
from wmr_core.controllers.tracking import MODE_TRACKING
from wmr_core.kernel import (
    FLUSH_BELOW,
    N_STATE,
    STATUS_COMPLETED,
    STATUS_NOT_FINITE,
    STATUS_STEERING_LIMIT,
    flush_tiny,
    plant_off,
    run_loop,
)
from wmr_core.reduced import RC
from wmr_core.simulation import initial_conditions

__all__ = [
    "SOURCE",
    "CompileError",
    "LoopInputs",
    "CReferenceLoop",
    "gcc_path",
    "gcc_command",
    "compile_library",
    "prepare",
    "run_numba",
    "max_relative_difference",
]

SOURCE = Path(__file__).with_name("wmr_loop.c")
BUILD_DIR = Path(__file__).with_name("build")

#: IEEE arithmetic as numba's default: no -ffast-math, and no fused multiply-add (numba does
#: not contract a*b + c; gcc would on a CPU with FMA if asked for it with -march).
CFLAGS = ("-std=c99", "-O2", "-shared", "-fPIC", "-ffp-contract=off")


class CompileError(RuntimeError):
    """gcc failed on the C reference loop (the message holds the command and gcc's output)."""


def gcc_path() -> str | None:
    """The machine's gcc, or None when there is none on ``PATH``."""
    return shutil.which("gcc")


def gcc_command(output: Path, gcc: str = "gcc") -> list[str]:
    """The exact command that builds the shared library ``output`` from :data:`SOURCE`."""
    return [gcc, *CFLAGS, "-o", str(output), str(SOURCE), "-lm"]


def _library_name(gcc: str) -> str:
    # Keyed by source and flags: an edit rebuilds, and concurrent builders never share a half-written file.
    key = hashlib.sha256(SOURCE.read_bytes() + " ".join((gcc, *CFLAGS)).encode()).hexdigest()[:16]
    return f"wmr_loop-{key}.so"


def _writable_build_dir() -> Path:
    try:
        BUILD_DIR.mkdir(exist_ok=True)
        if os.access(BUILD_DIR, os.W_OK):
            return BUILD_DIR
    except OSError:
        pass
    return Path(tempfile.gettempdir())  # a read-only checkout still builds


def compile_library(gcc: str | None = None, force: bool = False) -> tuple[Path, list[str] | None]:
    """Build the shared library unless this source's build exists (or ``force``).

    Parameters
    ----------
    gcc : str, optional
        The compiler; default the ``gcc`` on ``PATH``.
    force : bool
        Rebuild even when a build of this source and these flags exists.

    Returns
    -------
    path : Path
        The shared library.
    command : list of str or None
        The gcc command that was run, or None when an existing build was reused.

    Raises
    ------
    FileNotFoundError
        No gcc on ``PATH``.
    CompileError
        gcc failed.
    """
    gcc = gcc or gcc_path()
    if gcc is None:
        raise FileNotFoundError("gcc")
    out_dir = _writable_build_dir()
    target = out_dir / _library_name(gcc)
    if target.exists() and not force:
        return target, None
    fd, tmp_name = tempfile.mkstemp(prefix=".wmr_loop-", suffix=".so", dir=out_dir)
    os.close(fd)
    command = gcc_command(Path(tmp_name), gcc)
    try:
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise CompileError(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr.strip()}")
        os.replace(tmp_name, target)  # atomic: a reader sees no file or a whole one
    finally:
        if os.path.exists(tmp_name):
            os.unlink(tmp_name)
    return target, command


@dataclasses.dataclass(frozen=True)
class LoopInputs:
    """What :func:`wmr_core.simulation.simulate` hands the compiled loop in tracking mode."""

    c_plant: np.ndarray  # (13,) reduced constants of the plant vehicle (payload included)
    c_ctrl: np.ndarray  # (13,) reduced constants of the controller's vehicle
    lam: float
    k_s: float
    eps: float
    ref: np.ndarray  # (4, n + 1, 2): r, r', r'', r''' at the control instants
    state0: np.ndarray  # (9,)
    dt: float
    n_sub: int
    alpha_limit: float

    @property
    def n(self) -> int:
        """Number of control periods."""
        return self.ref.shape[1] - 1

    def outputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fresh record arrays: state (n + 1, 9), torques (n + 1, 2), ν̇ (n + 1, 2)."""
        rows = self.n + 1
        return np.empty((rows, N_STATE)), np.empty((rows, 2)), np.empty((rows, 2))


def prepare(scenario: Scenario) -> LoopInputs:
    """The loop's inputs for a tracking scenario, prepared as ``simulate`` prepares them.

    Raises
    ------
    ValueError
        For an open-loop scenario: the C loop is the tracking loop only.
    """
    ctrl = scenario.controller
    if not isinstance(ctrl, TrackingController):
        raise ValueError(f"controller.kind: the C reference loop runs 'tracking' only, got {ctrl.kind!r}")
    n = scenario.n_control_steps
    t = np.arange(n + 1) * scenario.dt
    derivs = np.ascontiguousarray(scenario.trajectory.evaluate(t), dtype=np.float64)
    flush_tiny(derivs.reshape(-1))  # as simulate() hands the kernel its reference
    state0, _, _ = initial_conditions(scenario, derivs[:, 0])
    lam, k_s, eps = (float(g) for g in ctrl.gains())
    return LoopInputs(
        c_plant=np.ascontiguousarray(scenario.plant.constants(scenario.vehicle, scenario.payload)),
        c_ctrl=np.ascontiguousarray(scenario.vehicle.reduced_constants()),
        lam=lam,
        k_s=k_s,
        eps=eps,
        ref=derivs,
        state0=np.ascontiguousarray(state0, dtype=np.float64),
        dt=float(scenario.dt),
        n_sub=int(scenario.substeps),
        alpha_limit=float(scenario.steering_limit),
    )


_NO_PLAN = np.empty((1, 6))  # tracking mode ignores the open-loop plan


def run_numba(inputs: LoopInputs, out: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[int, int]:
    """The numba kernel on ``inputs``, recording into ``out``; returns ``(n_recorded, status)``."""
    n_recorded, status = run_loop(
        inputs.c_plant,
        inputs.c_ctrl,
        int(MODE_TRACKING),
        np.array([inputs.lam, inputs.k_s, inputs.eps]),
        inputs.ref,
        inputs.state0,
        _NO_PLAN,
        inputs.dt,
        inputs.n_sub,
        inputs.alpha_limit,
        *out,
        *plant_off(inputs.n),
    )
    return int(n_recorded), int(status)


_DOUBLES = ctypes.POINTER(ctypes.c_double)


def _ptr(array: np.ndarray, rows: int, cols: int | None = None) -> ctypes._Pointer:
    # The C side indexes flat C-order memory: refuse anything else rather than read garbage.
    shape = (rows,) if cols is None else (rows, cols)
    if array.dtype != np.float64 or not array.flags.c_contiguous or array.shape != shape:
        raise ValueError(f"expected a C-contiguous float64 array of shape {shape}, got {array.dtype} {array.shape}")
    return array.ctypes.data_as(_DOUBLES)


class CReferenceLoop:
    """The compiled C loop, callable like :func:`run_numba`."""

    def __init__(self, library: Path):
        self._lib = ctypes.CDLL(str(library))
        fn = self._lib.wmr_run_tracking
        fn.restype = ctypes.c_long
        fn.argtypes = [
            _DOUBLES,
            _DOUBLES,
            ctypes.c_double,
            ctypes.c_double,
            ctypes.c_double,
            _DOUBLES,
            _DOUBLES,
            ctypes.c_double,
            ctypes.c_long,
            ctypes.c_double,
            ctypes.c_double,
            ctypes.c_long,
            _DOUBLES,
            _DOUBLES,
            _DOUBLES,
            ctypes.POINTER(ctypes.c_int),
        ]
        self._fn = fn
        # The C enums must match the Python layout they mirror.
        if self._lib.wmr_n_constants() != len(RC) or self._lib.wmr_n_state() != N_STATE:
            raise RuntimeError(f"{library} was built for another constants or state layout")
        self._status = ctypes.c_int(-1)
        self._known = {STATUS_COMPLETED, STATUS_NOT_FINITE, STATUS_STEERING_LIMIT}

    def run(self, inputs: LoopInputs, out: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[int, int]:
        """The C loop on ``inputs``, recording into ``out``; returns ``(n_recorded, status)``."""
        rows = inputs.n + 1
        out_state, out_tau, out_nu_dot = out
        n_recorded = self._fn(
            _ptr(inputs.c_plant, len(RC)),
            _ptr(inputs.c_ctrl, len(RC)),
            inputs.lam,
            inputs.k_s,
            inputs.eps,
            _ptr(inputs.ref.reshape(-1), 4 * rows * 2),
            _ptr(inputs.state0, N_STATE),
            inputs.dt,
            inputs.n_sub,
            inputs.alpha_limit,
            FLUSH_BELOW,
            inputs.n,
            _ptr(out_state, rows, N_STATE),
            _ptr(out_tau, rows, 2),
            _ptr(out_nu_dot, rows, 2),
            ctypes.byref(self._status),
        )
        status = self._status.value
        if status not in self._known:
            raise RuntimeError(f"the C loop returned an unknown status {status}")
        return int(n_recorded), status


def max_relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """The largest ``|a - b|`` of each column over ``max(1, max |a|)`` of that column.

    Columns are states of different scales (wheel angles grow to hundreds of radians while the
    steering rate stays small): each is compared with its own magnitude, floored at 1.
    """
    scale = np.maximum(1.0, np.max(np.abs(a), axis=0))
    return float(np.max(np.abs(a - b) / scale))
