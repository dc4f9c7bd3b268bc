"""Test doubles for the app's unit tests: a fake client (server-wide gui/scene of a real
ViserServer with no browser) and a controllable fake simulate()."""

from __future__ import annotations

import copy
import threading
import time
from dataclasses import dataclass, field

import numpy as np


class FakeResult:
    """Just the SimulationResult attributes the app reads, from a scenario, in closed form."""

    def __init__(self, scenario, n: int = 2001) -> None:
        self.scenario = scenario
        T = float(scenario.duration)
        lam = float(scenario.controller.lam)
        t = np.linspace(0.0, T, n)
        self.t = t
        q = np.zeros((n, 7))
        q[:, 0] = t
        q[:, 1] = 0.3 * (1 + lam * t) * np.exp(-lam * t)
        q[:, 3] = 0.1 * np.sin(t)
        q[:, 4:] = t[:, None] * 10
        self.q = q
        self.nu = np.column_stack([np.ones(n), 0.1 * np.cos(t)])
        self.nu_dot = np.column_stack([np.zeros(n), -0.1 * np.sin(t)])
        self.tau = np.column_stack([lam * np.exp(-t), 0.1 * lam * np.sin(3 * t)])
        self.r_d = np.column_stack([t, np.zeros(n)])
        self.ref_theta = np.zeros(n)
        self.ref_alpha = np.zeros(n)
        self.error = q[:, :2] - self.r_d
        self.error_norm = np.abs(q[:, 1])
        self.ideal_error_norm = self.error_norm.copy()
        self.multipliers = np.column_stack([np.sin(t + k) for k in range(5)])
        self.kinetic_energy = np.ones(n)
        self.power = np.zeros(n)
        self.status = "completed"
        self.reason = None
        self.ended_early = False

    def subsample(self, indices) -> FakeResult:
        """The same run at the given samples only, as SimulationResult.subsample."""
        idx = np.asarray(indices, dtype=np.intp)
        n = len(self.t)
        out = copy.copy(self)
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray) and len(value) == n:
                setattr(out, name, value[idx])
        return out

    def summary(self) -> dict:
        return {
            "final_error": float(self.error_norm[-1]),
            "peak_error": float(self.error_norm.max()),
            "peak_tau_f": float(np.abs(self.tau[:, 0]).max()),
            "peak_tau_alpha": float(np.abs(self.tau[:, 1]).max()),
            "ended_early": False,
            "reason": None,
        }


@dataclass
class FakeSimulate:
    """simulate() stand-in: optional delay, optional failure for some scenarios, records calls."""

    delay: float = 0.0
    fail_if: object = None  # callable(scenario) -> exception or None
    calls: list = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    gate: threading.Event | None = None  # when set: each run waits for it

    def __call__(self, scenario):
        with self.lock:
            self.calls.append(scenario)
        if self.gate is not None:
            self.gate.wait(10)
        if self.delay:
            time.sleep(self.delay)
        if self.fail_if is not None:
            exc = self.fail_if(scenario)
            if exc is not None:
                raise exc
        return FakeResult(scenario)


class FakeClient:
    """Quacks like viser.ClientHandle for a Session, on a real ViserServer's shared API."""

    _next_id = 1000

    def __init__(self, server) -> None:
        FakeClient._next_id += 1
        self.client_id = FakeClient._next_id
        self.gui = server.gui
        self.scene = server.scene
        self._server = server
        self.notifications: list[tuple[str, str]] = []
        self.downloads: list[tuple[str, bytes]] = []

    def add_notification(self, title, body, **_kw):
        self.notifications.append((title, body))

    def send_file_download(self, filename, content, **_kw):
        self.downloads.append((filename, content))

    def atomic(self):
        return self._server.atomic()

    def flush(self):
        self._server.flush()

    @property
    def camera(self):
        raise AttributeError("no camera in tests")
