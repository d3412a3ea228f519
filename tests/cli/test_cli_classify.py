"""``gearbif classify`` and ``gearbif lyapunov``: JSON keys, values and bad input."""

import json
import subprocess
import sys

import pytest

from gearbif.cli.main import main


def run_json(argv, capsys):
    code = main(argv)
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_classify_json_is_the_verdict_with_its_evidence_and_plots(capsys, tmp_path):
    code, rec = run_json(["classify", "masoumi2015-rotational", "--mesh-frequency", "3000",
                          "--json", "--no-progress", "--plot", str(tmp_path / "plots")], capsys)
    assert code == 0
    assert (rec["regime"], rec["period"], rec["rule"]) == ("periodic", 1, "P")   # by proof
    assert rec["orbit"]["stable"] and rec["orbit"]["max_multiplier"] < 1
    # translations are locked in the rotational model: no symmetry to break, no bearing force
    assert rec["symmetry"] == "not applicable" and rec["measures"]["imbalance_rms"] == 0.0
    assert rec["budget"]["periods"] > 0 and rec["budget"]["shooting_attempts"] >= 1
    assert rec["reasons"] and rec["case"] == "masoumi2015-rotational"
    for name in ("time_history", "spectrum", "phase_portrait", "poincare", "imbalance_orbit"):
        assert (tmp_path / "plots" / f"{name}.png").stat().st_size > 1000


def test_classify_with_a_budget_too_small_says_undetermined_and_why(capsys):
    code = main(["classify", "masoumi2015-translational", "--mesh-frequency", "4975",
                 "--transient", "50", "--max-periods", "30", "--no-shooting", "--no-progress"])
    out = capsys.readouterr().out
    assert code == 0
    assert "verdict: undetermined" in out and "because: " in out


def test_lyapunov_json_exponents_descending(capsys):
    code, rec = run_json(["lyapunov", "masoumi2015-rotational", "--mesh-frequency", "3000",
                          "--transient", "100", "--periods", "100", "--json"], capsys)
    assert code == 0 and rec["unit"] == "1/s"
    ex = rec["exponents"]
    assert len(ex) == 8 and ex == sorted(ex, reverse=True)
    assert max(ex) < 0                                # a damped, stable periodic response


@pytest.mark.parametrize("argv, key", [
    (["classify", "masoumi2015-rotational", "--mesh-frequency", "-5"], "--mesh-frequency"),
    (["lyapunov", "masoumi2015-rotational", "--mesh-frequency", "3000", "--exponents", "99"],
     "--exponents"),
    (["classify", "no-such-case", "--mesh-frequency", "3000"], "no-such-case"),
    (["classify", "masoumi2015-rotational", "--mesh-frequency", "3000", "--max-periods", "-1"],
     "--max-periods"),
    (["classify", "masoumi2015-rotational", "--mesh-frequency", "3000", "--rtol", "1e-20"],
     "--rtol"),
    (["classify", "masoumi2015-rotational", "--mesh-frequency", "3000", "--early-orbit", "-1"],
     "--early-orbit"),
])
def test_bad_input_exits_2_with_one_line(argv, key):
    proc = subprocess.run([sys.executable, "-m", "gearbif.cli", *argv], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and "Traceback" not in proc.stderr


def test_early_orbit_zero_integrates_the_whole_transient_and_decides_the_same(capsys):
    argv = ["classify", "masoumi2015-rotational", "--mesh-frequency", "3000", "--json",
            "--no-progress"]
    code, early = run_json(argv, capsys)
    assert code == 0
    code, whole = run_json(argv + ["--early-orbit", "0"], capsys)
    assert code == 0
    assert whole["budget"]["transient_periods"] == 200
    assert early["budget"]["transient_periods"] < 200          # settled after a block or two
    assert (early["regime"], early["period"], early["rule"]) == \
        (whole["regime"], whole["period"], whole["rule"]) == ("periodic", 1, "P")
    assert early["orbit"]["max_multiplier"] == pytest.approx(whole["orbit"]["max_multiplier"],
                                                             rel=1e-8)
