"""Adding a controller with its own compiled step is its module (wmr_core/controllers/__init__.py).

The test's controller, :mod:`tests.proportional_steering`, is one module outside the package: its
class, its compiled step and the loop with that step's one dispatch line
(:func:`wmr_core.kernel.loop_with`). Registered, it is a scenario's controller, it runs (its own
law: from a lateral offset on a straight line it steers back onto the line; with zero gains it
drives parallel to it), and it is listed where the lab lists controllers: the GUI's controller
dropdown (its label, its controls from its fields), the comparison (its row, legend label and
hue) and the command line (``--controller proportional``, ``wmr-lab compare``). Unregistered, it is
gone from all of them. The kernel's modes are one enum whose clash fails at import.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
from pydantic import ValidationError

from app.panels import ControllerPanel
from app.views import colors
from app.views.compare import HUES, LABELS, table_markdown
from tests.app_fakes import open_session
from tests.proportional_steering import MODE, ProportionalSteering, proportional_step
from wmr_core import CONTROLLERS, LineTrajectory, Scenario, ScenarioError, simulate
from wmr_core.cli import build_parser, main
from wmr_core.compare import COMPARED, REGULATED, compare, format_table, trace
from wmr_core.controllers import ControllerBase, KernelInputs, Mode
from wmr_core.fields import field_specs
from wmr_core.io import scenario_json_schema
from wmr_core.kernel import N_STATE, STATUS_UNKNOWN_MODE, loop_with, plant_off, run_loop

LINE = LineTrajectory(v0=1.0, accel=0.0)
MODES_SOURCE = Path(__file__).resolve().parents[1] / "wmr_core" / "controllers" / "modes.py"


def _schema_kinds() -> dict:
    """The controller kinds the scenario's JSON schema lists (its discriminator's mapping)."""
    return scenario_json_schema()["properties"]["controller"]["discriminator"]["mapping"]


def _line(controller: dict, lateral: float, duration: float = 8.0):
    return simulate(Scenario(trajectory=LINE, duration=duration, controller=controller, initial={"lateral": lateral}))


def _shipped_loop(scenario: Scenario, mode: int, gains: np.ndarray):
    """run_loop itself on ``scenario``'s reference with ``mode``: what the shipped kernel does with it."""
    n = scenario.n_control_steps
    ref = np.ascontiguousarray(scenario.trajectory.evaluate(np.arange(n + 1) * scenario.dt))
    c = scenario.vehicle.reduced_constants()
    out = (np.zeros((n + 1, N_STATE)), np.zeros((n + 1, 2)), np.zeros((n + 1, 2)))
    state0 = np.zeros(N_STATE)
    state0[4] = 2.0
    status = run_loop(
        c, c, mode, gains, ref, state0, np.zeros((1, 6)), scenario.dt, scenario.substeps, 1.55, *out, *plant_off(n)
    )
    return status, out


def test_a_controller_with_its_own_step_runs_its_law_and_is_gone_afterwards():
    assert "proportional" not in CONTROLLERS
    with CONTROLLERS.registered(ProportionalSteering):
        scenario = Scenario(controller={"kind": "proportional"})
        assert isinstance(scenario.controller, ProportionalSteering)
        assert "proportional" in _schema_kinds() and "ProportionalSteering" in scenario_json_schema()["$defs"]
        assert field_specs(ProportionalSteering)["k_n"].title == "Lateral gain k_n [rad/m]"
        # its law: c starts 0.3 m left of a straight line and steers right, back onto it ...
        steered = _line({"kind": "proportional"}, 0.3)
        assert steered.status == "completed", steered.reason
        xte = trace(steered).xte_c  # c's signed distance from the path (> 0 left)
        assert xte[0] == pytest.approx(0.3, rel=1e-9) and abs(xte[-1]) < 1e-3 * xte[0]
        assert steered.tau[0, 1] < 0.0 and steered.state[:100, 3].min() < -0.1
        # ... and the speed loop follows the reference's speed, not its position: the lag that the
        # longer way round cost stays (the law has no along-track term)
        assert steered.error_norm[-1] == pytest.approx(abs(trace(steered).timing[-1]), rel=1e-2)
        # with zero gains it steers not at all: the robot drives parallel, the offset stays
        parallel = _line({"kind": "proportional", "k_n": 0.0, "k_psi": 0.0}, 0.3)
        assert np.abs(parallel.error_norm - 0.3).max() < 1e-9
        assert np.abs(parallel.state[:, 3]).max() == 0.0
        # it is its own law, not a shipped controller in disguise
        tracked = _line({"kind": "tracking"}, 0.3)
        assert np.abs(tracked.state[:, 3] - steered.state[:, 3]).max() > 1e-3
    assert "proportional" not in CONTROLLERS
    assert "proportional" not in _schema_kinds() and "ProportionalSteering" not in scenario_json_schema()["$defs"]
    with pytest.raises(ValidationError, match="proportional"):
        Scenario(controller={"kind": "proportional"})


def test_the_shipped_kernel_has_no_line_for_it_its_loop_variant_has():
    scenario = Scenario(duration=0.1)
    gains = ProportionalSteering().gains()
    (n_rec, status), out = _shipped_loop(scenario, MODE, gains)
    assert (n_rec, status) == (0, STATUS_UNKNOWN_MODE)
    assert not out[1].any()  # no torque computed: nothing ran as another controller
    assert MODE not in {int(m) for m in Mode}
    with pytest.raises(ValueError, match="Mode.STANLEY"):
        loop_with(int(Mode.STANLEY), proportional_step)

    class Unstepped(ControllerBase):
        """A kind whose mode no loop has a step for."""

        kind: Literal["unstepped"] = "unstepped"

        def kernel_inputs(self, scenario, t, derivs, state0, e0, e0_dot) -> KernelInputs:
            return KernelInputs(99, np.zeros(0), derivs)

    with CONTROLLERS.registered(Unstepped), pytest.raises(ScenarioError) as err:
        simulate(Scenario(duration=0.1, controller={"kind": "unstepped"}))
    assert err.value.field == "controller.kind" and "'unstepped'" in err.value.reason


def test_a_clash_of_modes_fails_at_import():
    source = MODES_SOURCE.read_text(encoding="utf-8")
    assert "    OPEN_LOOP = 1\n" in source
    exec(compile(source, str(MODES_SOURCE), "exec"), {"__name__": "modes_as_shipped"})  # imports cleanly
    clashing = source.replace("    OPEN_LOOP = 1\n", "    OPEN_LOOP = 0\n")
    with pytest.raises(ValueError, match="duplicate values found .*OPEN_LOOP -> TRACKING"):
        exec(compile(clashing, str(MODES_SOURCE), "exec"), {"__name__": "modes_with_a_clash"})
    assert sorted(int(m) for m in Mode) == list(range(len(Mode)))


def test_it_is_listed_in_the_gui_the_comparison_and_the_cli(viser_server, capsys, tmp_path):
    with CONTROLLERS.registered(ProportionalSteering):
        # the GUI's controller list: its label, its controls from its fields; choosing it runs it
        session, _ = open_session(viser_server, Scenario(duration=2.0))
        try:
            panel = session.panel(ControllerPanel)
            assert "proportional steering (test)" in panel.kind.options
            assert panel.kinds.kind_of("proportional steering (test)") == "proportional"
            panel.kind.value = "proportional steering (test)"
            assert session.wait_idle(60)
            assert session.current is not None and session.current.scenario.controller.kind == "proportional"
            assert session.current.result.status == "completed"
            assert {"k_n", "k_psi"} <= set(panel.kinds.controls)
        finally:
            session.close()

        # the comparison: its row after the shipped four, its class's label, hue and regulated point
        assert list(COMPARED)[-1] == "proportional" and REGULATED["proportional"] == "mass centre c"
        rows = compare(Scenario(duration=4.0))
        assert [c.kind for c in rows] == list(COMPARED)
        ours = rows[-1]
        assert ours.result.status == "completed" and ours.metrics["regulated point"] == "mass centre c"
        assert "proportional" in format_table([c.metrics for c in rows]).splitlines()[0]
        assert LABELS["proportional"] == "proportional steering (test)"
        assert HUES["proportional"] == colors.named_hue("dark brown") and len(set(HUES.values())) == len(HUES)
        assert "proportional steering (test)" in table_markdown([c.metrics for c in rows], {})

        # the command line: a choice of --controller, and a row of `compare`
        assert build_parser().parse_args(["simulate", "--controller", "proportional"]).controller == "proportional"
        assert main(["simulate", "--controller", "proportional", "--duration", "2", "--json"]) == 0
        summary = json.loads(capsys.readouterr().out)
        assert summary["status"] == "completed" and summary["final_error"] < summary["peak_error"]
        short = tmp_path / "short.json"
        short.write_text(json.dumps({"duration": 2.0}))
        assert main(["compare", str(short)]) == 0
        header = capsys.readouterr().out.splitlines()[0]
        assert header.split()[-5:] == list(COMPARED)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["simulate", "--controller", "proportional"])
    assert "invalid choice: 'proportional'" in capsys.readouterr().err
    assert "proportional" not in COMPARED and "proportional" not in LABELS
