"""One verdict per operating point, whichever entry point asks (issue 11, first acceptance item).

With default options the five entry points -- the Python API
(:func:`gearbif.analysis.verdict.classify_operating_point`), ``gearbif classify
--json``, a one-point ``gearbif map``, a one-point ``gearbif sweep --verdict``
and ``gearbif report`` of the stored map and sweep -- must give the identical
verdict: the same regime, period and symmetry, and beyond that the same record
(evidence, reasons, budget) up to the wall-clock times, because every entry
point runs the same pipeline from the same start (the static equilibrium) with
the same options.

The points: the reference points of docs/REGIMES.md (the paper's full model)
and two points of the rotational case.

- Periodic and rotational points (a few seconds each, shooting proves them):
  every entry point computes its own verdict (one map in worker processes,
  ``--workers 2``, that rebuild the model from the stored case), and the records
  must be identical.
- Chaotic points and the unresolved 7200 Hz point (tens of seconds each, up to
  the whole evidence budget; slow): the verdict is computed once, by the API.
  Every other entry point runs for real in this process, with the pipeline
  replaced by a check that it is called with the API's inputs -- the same case
  (every parameter), frequency, torque, options and start state -- answered by
  the API's verdict; what each entry point stores and reports from it must
  then be the identical record. Same inputs give the identical verdict (the
  first group recomputes it across processes), so this is the same claim
  without paying for the chaotic verdicts five times.
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

import gearbif.analysis.verdict as verdict_mod
import gearbif.sweeps.sweep as sweep_mod
from gearbif.analysis.verdict import VerdictOptions
from gearbif.cli.main import main
from gearbif.integrate.simulate import as_model
from gearbif.model import load_case
from gearbif.sweeps.verdicts import TIMING_KEYS, verdict_key

FULL = "masoumi2015-translational"
ROT = "masoumi2015-rotational"

COMPUTED = [(FULL, 3000.0), (FULL, 5300.0), (ROT, 3000.0), (ROT, 1800.0)]
SHARED = [(FULL, 5000.0), (FULL, 4975.0), (FULL, 8200.0), (FULL, 7200.0)]
POINTS = ([pytest.param(("computed", c, f), id=f"{c.split('-')[1][:3]}-{f:g}") for c, f in COMPUTED]
          + [pytest.param(("shared", c, f), id=f"{c.split('-')[1][:3]}-{f:g}",
                          marks=pytest.mark.slow) for c, f in SHARED])


def _strip(verdict: dict) -> dict:
    """The verdict in plain JSON without wall-clock times (the only fields allowed to differ)."""
    v = json.loads(json.dumps(verdict, default=float))
    for k in TIMING_KEYS:
        v.get("budget", {}).pop(k, None)
    return v


def _cli(argv) -> dict:
    """Run a gearbif command in this process; its JSON output (stdout)."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(argv) == 0
    return json.loads(buf.getvalue()) if buf.getvalue().lstrip().startswith("{") else {}


class SamePipelineInputs:
    """Stands in for classify_operating_point: checks the inputs against the API's, answers its verdict."""

    def __init__(self, case_name: str, f: float, reference):
        self.model = as_model(case_name)
        self.f, self.reference, self.calls = f, reference, 0
        self.start = verdict_mod._gear_start(self.model, f, self.model.case.sun_torque, None)

    def __call__(self, case, mesh_frequency_hz, *, torque=None, options=None, initial_state=None,
                 progress=None):
        model = as_model(case)
        assert model.case == self.model.case                      # every parameter of the case
        assert float(mesh_frequency_hz) == self.f
        assert (model.case.sun_torque if torque is None else float(torque)) == \
            self.model.case.sun_torque
        assert (options or VerdictOptions()) == VerdictOptions()   # budgets, tolerances, rules
        start = verdict_mod._gear_start(model, self.f, self.model.case.sun_torque, initial_state)
        assert np.array_equal(start, self.start)                  # the static equilibrium
        self.calls += 1
        return self.reference


@pytest.fixture(scope="module", params=POINTS)
def verdicts(request, tmp_path_factory, default_verdict):
    """(case, f, {entry point: [verdict records]}) of one operating point."""
    how, case, f = request.param
    tmp = tmp_path_factory.mktemp(f"agree_{case}_{f:g}")
    torque = repr(load_case(case).sun_torque)
    api = default_verdict(case, f)
    out = {"api": [api.to_dict()]}
    with pytest.MonkeyPatch.context() as mp:
        # one map in worker processes (they rebuild the model from the stored case), the
        # others in this process (the workers' start-up would cost more than the verdicts)
        workers = "2" if (case, f) == COMPUTED[0] else "1"
        if how == "shared":
            stand_in = SamePipelineInputs(case, f, api)
            mp.setattr(verdict_mod, "classify_operating_point", stand_in)
            mp.setattr(sweep_mod, "classify_operating_point", stand_in)
        out["classify"] = [_cli(["classify", case, "--mesh-frequency", repr(f), "--json",
                                 "--no-progress"])]
        mp_ = _cli(["map", case, "--mesh-frequency", repr(f), "--torque", torque, "--out",
                    str(tmp / "map"), "--workers", workers, "--json", "--no-progress"])
        out["map"] = [p["verdict"] for p in mp_["points"]]
        sw = _cli(["sweep", case, "--from", repr(f), "--to", repr(f), "--points", "1",
                   "--verdict", "--out", str(tmp / "sweep.npz"), "--json", "--no-progress"])
        out["sweep"] = [p["verdict"] for p in sw["points"]]
        if how == "shared":
            assert stand_in.calls == 4           # classify, the map's up and down chain, sweep
    _cli(["report", str(tmp / "map"), str(tmp / "sweep.npz"), "--out", str(tmp / "report.md")])
    doc = json.loads((tmp / "report.json").read_text(encoding="utf-8"))
    out["report"] = ([p["verdict"] for m in doc["maps"] for p in m["points"]]
                     + [p["verdict"] for s in doc["sweeps"] for p in s["points"]])
    return case, f, out


def test_every_entry_point_gives_one_verdict_per_chain(verdicts):
    _, _, out = verdicts
    # a one-point map runs an up and a down chain; a one-point sweep one branch
    assert {k: len(v) for k, v in out.items()} == {"api": 1, "classify": 1, "map": 2,
                                                   "sweep": 1, "report": 3}


def test_the_five_entry_points_agree_on_regime_period_and_symmetry(verdicts):
    case, f, out = verdicts
    api = out["api"][0]
    keys = {(name, i): verdict_key(v) for name, vs in out.items() for i, v in enumerate(vs)}
    assert set(keys.values()) == {verdict_key(api)}, keys
    assert (api["case"], api["mesh_frequency_hz"], api["torque"]) == \
        (case, f, load_case(case).sun_torque)


def test_the_five_entry_points_give_the_identical_verdict(verdicts):
    """Same inputs, same verdict: the whole record, evidence and budget, not only the label."""
    _, _, out = verdicts
    ref = _strip(out["api"][0])
    for name, vs in out.items():
        for v in vs:
            assert _strip(v) == ref, name


def test_the_verdict_says_why(verdicts):
    """Decided by a rule of the table, with its reasons; an undecided point says why."""
    _, _, out = verdicts
    v = out["api"][0]
    assert v["status"] == "ok" and v["reasons"]
    if v["regime"] == "periodic":
        assert v["rule"] in ("P", "N") and v["period"] >= 1
    elif v["regime"] in ("chaotic", "quasiperiodic"):
        assert v["rule"] in ("C", "Q") and v["lyapunov"] is not None
    else:
        assert v["confidence"] == 0.0 and v["rule"] in ("U", "D", "S")
