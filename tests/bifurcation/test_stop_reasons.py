"""Why a gear branch stopped, said in physical units with the option (or CLI flag) to change.

The generic engine only knows the scaled parameter p; the gear layer must turn
``reached max_steps=3 at p=1.0012`` into ``stopped after 3 steps at 1501.8 Hz
(raise options.max_steps)``, and ``gearbif continue`` into ``... (raise --max-steps)``.
"""

from __future__ import annotations

import json
import re

import pytest

from gearbif.bifurcation import FoldCurveOptions, OrbitContinuationOptions, continue_orbits, \
    fold_curve
from gearbif.bifurcation.stops import describe_stop, physical_stop
from gearbif.cli import main as cli_main


def test_max_steps_stop_names_the_frequency_of_the_last_point_and_the_option(rot_model):
    branch = continue_orbits(rot_model, 1500.0, 1950.0,
                             options=OrbitContinuationOptions(max_steps=3))
    assert branch.status == "max_steps" and len(branch) == 4
    f_last = branch.mesh_frequency_hz[-1]
    assert branch.stop["kind"] == "max_steps" and branch.stop["steps"] == 3
    assert branch.stop["mesh_frequency_hz"] == pytest.approx(f_last, rel=1e-12)
    assert branch.stop["torque"] == rot_model.case.sun_torque
    assert branch.stop_reason == (f"stopped after 3 steps at {f_last:.6g} Hz "
                                  f"(raise options.max_steps)")
    assert "p=" not in branch.stop_reason and "max_steps=" not in branch.stop_reason
    assert branch.stop_message({"max_steps": "--max-steps"}).endswith("(raise --max-steps)")
    # the engine keeps its own, machine-oriented record
    assert "max_steps=3" in branch.engine_branch.stop_reason


def test_bound_stop_names_the_end_of_the_range(rot_model):
    branch = continue_orbits(rot_model, 1500.0, 1520.0)
    assert branch.status == "bound"
    assert branch.stop_reason == (f"reached the end of the range at 1520 Hz after "
                                  f"{branch.stop['steps']} steps")


def test_fold_curve_stop_is_in_torque_and_frequency(rot_model, rot_branch):
    fold = rot_branch.specials("fold")[1]
    curve = fold_curve(rot_model, fold, 1300.0, options=FoldCurveOptions(max_steps=2))
    assert curve.status == "max_steps"
    assert curve.stop_reason == (f"stopped after 2 steps at {curve.torque[-1]:.6g} N m "
                                 f"({curve.mesh_frequency_hz[-1]:.6g} Hz) "
                                 f"(raise options.max_steps)")


def test_physical_stop_converts_every_engine_kind():
    to_hz = lambda p: (1800.0 * p, 1130.0)      # noqa: E731 - scaled p -> (Hz, N m)
    engine = {"kind": "corrector_failed", "steps": 12, "p": 1.5, "detail": "Newton diverged",
              "option": "ds_min", "value": 1e-6, "state": "near grazing"}
    stop = physical_stop(engine, to_hz, "mesh_frequency")
    assert stop["mesh_frequency_hz"] == 2700.0 and stop["torque"] == 1130.0
    text = describe_stop(stop)
    assert text.startswith("the corrector failed after 12 steps at 2700 Hz") and \
        "Newton diverged" in text and "near grazing" in text
    bound = physical_stop({"kind": "bound", "steps": 5, "p": 2.0, "bound": "p_max",
                           "value": 2.0}, to_hz, "mesh_frequency")
    assert bound["bound_mesh_frequency_hz"] == 3600.0
    assert describe_stop(bound) == "reached the end of the range at 3600 Hz after 5 steps"
    start = physical_stop({"kind": "initial_not_converged", "steps": 0, "p": 1.0,
                           "detail": "singular Jacobian"}, to_hz, "mesh_frequency")
    assert describe_stop(start) == "the start point at 1800 Hz did not converge: singular Jacobian"


def test_cli_continue_says_which_flag_to_raise(capsys, tmp_path):
    out = tmp_path / "b.json"
    status = cli_main.main(["continue", "masoumi2015-rotational", "--from", "1500", "--to", "1950",
                            "--max-steps", "3", "--no-progress", "--out", str(out)])
    text, err = capsys.readouterr()
    assert status == 0, err
    data = json.loads(out.read_text())
    f_last = data["branch"][-1]["mesh_frequency_hz"]
    expected = f"stopped after 3 steps at {f_last:.6g} Hz (raise --max-steps)"
    assert data["stop_reason"] == expected and data["stop"]["kind"] == "max_steps"
    assert f"status: max_steps ({expected})" in text
    assert not re.search(r"\bp=\d", text)
