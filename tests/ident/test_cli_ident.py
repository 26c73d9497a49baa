"""``quadsim identify`` and ``quadsim validate`` from the command line: outputs and bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from quadsim.cli import main
from tests.ident.conftest import SHARED


def _run(args):
    return main(args)


@pytest.mark.parametrize("args, key", [
    (["identify", "nofile.bin", "--mass", "0.03", "-o", "OUT"], "nofile.bin"),
    (["identify", "LOG", "--mass", "-1", "-o", "OUT"], "--mass"),
    (["validate", "LOG", "--vehicle", "v.toml", "--horizons", "a,b"], "--horizons"),
    (["validate", "LOG", "--vehicle", "v.toml", "--stride", "0"], "--stride"),
    # non-finite numbers: inf once ran the fit (LAPACK lines, 'SVD did not converge')
    (["identify", "LOG", "--mass", "inf", "-o", "OUT"], "--mass"),
    (["validate", "LOG", "--vehicle", "v.toml", "--stride", "inf"], "--stride"),
    (["validate", "LOG", "--vehicle", "v.toml", "--trim", "inf"], "--trim"),
    (["validate", "LOG", "--vehicle", "v.toml", "--horizons", "0.1,nan"], "--horizons"),
])
def test_bad_input_is_one_line_and_exit_2(args, key, capsys, tmp_path):
    args = [str(tmp_path / a) if a in ("OUT", "nofile.bin") else a for a in args]
    code = _run(args)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("quadsim: error:") and key in err


def test_identify_and_validate_synthetic_csv_logs(synthetic_flights, tmp_path, capsys):
    """The CSV layout of quadsim.flightlog, in ENU axes: the same values as the Python API."""
    from quadsim.flightlog import write_csv
    from quadsim.ident import identify

    logs = [str(write_csv(f, tmp_path / f"{f.name}.csv", frame="ENU")) for f in synthetic_flights[:2]]
    out = tmp_path / "syn"
    assert _run(["identify", *logs, "--mass", "0.0347", "-o", str(out), "--no-figures"]) == 0
    d = json.loads((out / "identified.json").read_text())
    api = identify(synthetic_flights[:2], 0.0347, "crazyflie2")
    for k in ("thrust_coefficient", "inertia_x", "rotor_inertia"):
        assert d["values"][k]["value"] == pytest.approx(api.value(k), rel=1e-6), k
    capsys.readouterr()
    assert _run(["validate", logs[1], "--vehicle", str(out / "vehicle.toml"), "-o", str(tmp_path / "v"),
                 "--stride", "2", "--no-figures"]) == 0
    assert "| model_trimmed |" in capsys.readouterr().out


def test_identify_with_holdout_then_validate(tmp_path, capsys):
    if not SHARED.is_dir():
        pytest.skip(f"real flight data not found at {SHARED}")
    logs = [str(SHARED / n) for n in ("jana02", "jana05", "jana06")]
    out = tmp_path / "cf"
    code = _run(["identify", *logs, "--mass", "0.0347", "-o", str(out), "--holdout", "jana05", "--no-figures",
                 "--thrust-stand", str(SHARED / "thrust-stand-cf21-stock-prop.csv")])
    text = capsys.readouterr().out
    assert code == 0, text
    for f in ("vehicle.toml", "identified.json", "report.md", "validation.json", "validation.md"):
        assert (out / f).is_file(), f
    d = json.loads((out / "identified.json").read_text())
    assert d["flights"] == ["jana02", "jana06"]
    assert d["values"]["thrust_coefficient"]["sigma"] > 0
    assert d["thrust_stand"]["rotors_on_stand"] == 4
    assert "| model_trimmed |" in text
    # an unknown held-out name: one line, exit 2
    assert _run(["identify", *logs, "--mass", "0.0347", "-o", str(out), "--holdout", "jana99"]) == 2
    assert "--holdout" in capsys.readouterr().err
    # the written vehicle file validates another flight from the console script
    res = subprocess.run([sys.executable, "-m", "quadsim.cli", "validate", str(SHARED / "jana03"), "--vehicle",
                          str(out / "vehicle.toml"), "-o", str(tmp_path / "val"), "--stride", "1", "--no-figures"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    v = json.loads((tmp_path / "val" / "validation.json").read_text())
    assert v["flights"] == ["jana03"] and v["windows"] > 0
    assert set(v["summary"]) == {"model", "model_trimmed", "constant_velocity", "dead_reckoning"}


def test_identify_output_is_one_transaction(synthetic_flights, tmp_path, capsys):
    """A reused -o keeps no file of the previous run; a folder holding other files is refused, unchanged."""
    from quadsim.flightlog import write_csv

    logs = [str(write_csv(f, tmp_path / f"{f.name}.csv")) for f in synthetic_flights[:2]]
    out = tmp_path / "id"
    out.mkdir()
    (out / "validation.md").write_text("from an earlier run with --holdout")  # a file identify writes
    assert _run(["identify", *logs, "--mass", "0.0347", "-o", str(out), "--no-figures"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["identified.json", "report.md", "vehicle.toml"]
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    capsys.readouterr()
    assert _run(["identify", *logs, "--mass", "0.0347", "-o", str(mine), "--no-figures"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "notes.txt" in err
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no staging left


def test_an_unphysical_fit_keeps_its_diagnostics_and_writes_no_vehicle(tmp_path, capsys):
    # GIVEN PX4's sample log with events: hover and gentle moves, too little roll excitation (its
    # least-squares J_x comes out negative: once written as a vehicle.toml that quadsim refuses)
    log = SHARED.parent / "px4-ulog" / "sample_px4_events.ulg"
    if not log.exists():
        pytest.skip(f"real flight data not found at {log.parent.resolve()} (shared/data beside the repository)")
    out = tmp_path / "id"
    # WHEN it is identified
    code = main(["identify", str(log), "--mass", "1.5", "--preset", "f450", "-o", str(out), "--no-figures"])
    err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("quadsim: warning:")]
    # THEN one error line names the refused key and the files kept; no vehicle.toml is left
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith("quadsim: error: the identified vehicle is not physical: vehicle.inertia: ")
    assert "vehicle.toml not written" in err[0]
    assert sorted(p.name for p in out.iterdir()) == ["identified.json", "report.md"]
    fit = json.loads((out / "identified.json").read_text())
    assert not fit["diagnostics"]["physical_checks"]["all_ok"]
