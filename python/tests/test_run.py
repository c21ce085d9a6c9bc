"""Experiments from Python give the CLI's numbers bit for bit, and its files byte for byte."""

import csv
import json
import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import eventmimo

from conftest import ROOT


def read_csv(path: pathlib.Path) -> dict[str, list[str]]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return {name: [row[i] for row in body] for i, name in enumerate(header)}


def test_a_python_run_gives_the_cli_csv_numbers_bit_for_bit(cli, paper8, tmp_path):
    out = tmp_path / "cli"
    subprocess.run(
        [cli, "run", ROOT / "experiments" / "paper.toml", "--runs", "8", "--out", out],
        check=True,
        capture_output=True,
    )
    for name in ["snr_sweep", "lmax_sweep"]:
        expected = read_csv(out / f"{name}.csv")
        got = paper8.sweep(name)
        assert list(got) == list(expected), "the columns and their order are the CSV's"
        for column, texts in expected.items():
            array = got[column]
            assert len(array) == len(texts)
            if column == "scheme":
                assert array.tolist() == texts
            elif array.dtype == np.int64:
                assert array.tolist() == [int(t) for t in texts], column
            else:
                # Shortest round-trip text: float() recovers the exact bits; empty is NaN.
                parsed = np.array([float(t) if t else math.nan for t in texts])
                assert parsed.tobytes() == array.tobytes(), column
    trajectory = read_csv(out / "trajectory.csv")
    got = paper8.trajectory()
    assert got is not None and list(got) == list(trajectory)
    for column in ["leader_sy", "follower_sy", "time_s"]:
        assert np.array([float(t) for t in trajectory[column]]).tobytes() == got[column].tobytes()
    assert got["transmitted"].tolist() == [int(t) for t in trajectory["transmitted"]]


def test_write_writes_what_the_cli_writes(cli, paper8, tmp_path):
    out = tmp_path / "cli"
    subprocess.run(
        [cli, "run", ROOT / "experiments" / "paper.toml", "--runs", "8", "--out", out],
        check=True,
        capture_output=True,
    )
    mine = tmp_path / "python"
    written = paper8.write(mine)
    assert sorted(pathlib.Path(p).name for p in written) == sorted(
        p.name for p in out.iterdir() if p.is_file()
    )
    for path in out.iterdir():
        if not path.is_file():
            continue
        if path.name == "summary.json":
            a, b = json.loads(path.read_text()), json.loads((mine / path.name).read_text())
            for timing in ["threads", "simulated_slots", "wall_time_s", "slots_per_second", "ns_per_slot"]:
                a.pop(timing), b.pop(timing)
            assert a == b
        else:
            assert path.read_bytes() == (mine / path.name).read_bytes(), path.name
    # The run record is written too: the CLI resumes from it without computing anything.
    resumed = subprocess.run(
        [cli, "run", ROOT / "experiments" / "paper.toml", "--runs", "8", "--out", mine, "--resume"],
        check=True,
        capture_output=True,
        text=True,
    )
    assert "13 of 13 points already finished" in resumed.stderr, resumed.stderr
    # Another experiment's folder is refused, unless forced.
    other = eventmimo.paper().with_values({"link.leader_antennas": 4}).run(runs=2)
    with pytest.raises(ValueError, match="another experiment"):
        other.write(mine)
    other.write(mine, force=True)


def test_the_thread_count_changes_no_number():
    exp = eventmimo.paper().with_values({"scenario.horizon": 10.0})
    one, two = exp.run(runs=6, threads=1), exp.run(runs=6, threads=2)
    for name in one.sweeps:
        a, b = one.sweep(name), two.sweep(name)
        for column in a:
            assert a[column].tobytes() == b[column].tobytes(), column


def test_claims_are_the_reports(paper8):
    claims = paper8.claims()
    assert [c["number"] for c in claims] == [1, 2, 3, 4, 5]
    report = paper8.report()
    for c in claims:
        assert c["verdict"] in {"holds", "holds where resolved", "does not hold"}
        assert c["checks"], "every claim is tested somewhere"
        for check in c["checks"]:
            assert check["outcome"] in {"supported", "unresolved", "contradicted"}
            # A supported margin's interval lies above zero; a contradicted one's below.
            if check["ci95"] is not None and check["outcome"] == "supported":
                assert check["margin"] - check["ci95"] > 0
            if check["ci95"] is not None and check["outcome"] == "contradicted":
                assert check["margin"] + check["ci95"] < 0
        assert c["statement"] in report
    no_paper_sweeps = eventmimo.Experiment.from_toml(
        'name = "x"\nruns = 2\n[[scheme]]\nname = "a"\ntrigger = "event"\n'
        'precoder = "lyapunov_drift"\n[[sweep]]\nname = "s"\nsnr_db = 10.0\nl_max = 1.0\n'
    ).run()
    assert no_paper_sweeps.claims() is None


def test_to_pandas_is_the_sweep_and_pandas_stays_optional(paper8, monkeypatch):
    pandas = pytest.importorskip("pandas")
    frame = paper8.to_pandas("snr_sweep", index=None)
    assert isinstance(frame, pandas.DataFrame)
    table = paper8.sweep("snr_sweep")
    assert list(frame.columns) == ["scheme", "point"] + list(table)[1:]
    assert frame["deviation_mean"].to_numpy().tobytes() == table["deviation_mean"].tobytes()
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="pip install pandas"):
        paper8.to_pandas("snr_sweep")
    assert paper8.sweep("snr_sweep")["runs"].tolist()[0] == 8, "sweep needs no pandas"


def test_summary_and_progress(paper8):
    summary = paper8.summary
    assert summary["runs"] == 8 and summary["experiment"] == "paper"
    # 13 points × 8 realizations × 500 slots of the proposed scheme, the baseline and the
    # baseline's two runs beside its matched interval, and the traced realization's 2 × 500.
    assert summary["total_slots"] == 13 * 8 * 4 * 500 + 2 * 500
    calls = []
    eventmimo.paper().with_values({"scenario.horizon": 5.0}).run(
        runs=3, progress=lambda done, total: calls.append((done, total))
    )
    assert calls, "the progress callable is called"
    total = 13 * 3 * 2
    assert all(t == total for _, t in calls) and calls[-1] == (total, total)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)


def test_a_formation_from_python_gives_the_cli_csv_with_its_follower_rows(cli, tmp_path):
    """The formation's sweep (SPEC 12) from Python: the CLI's CSV bit for bit, with the
    `follower` column's mean, worst and per-follower rows."""
    source = (ROOT / "experiments" / "formation.toml").read_text()
    small = source.replace("values = [1, 2, 4, 8]", "values = [1, 3]")
    assert small != source
    exp = eventmimo.Experiment.from_toml(small)
    out = tmp_path / "cli"
    text = tmp_path / "small.toml"
    text.write_text(small)
    subprocess.run([cli, "run", text, "--runs", "4", "--out", out], check=True, capture_output=True)
    expected = read_csv(out / "followers.csv")
    got = exp.run(runs=4).sweep("followers")
    assert list(got) == list(expected)
    assert got["follower"].tolist() == expected["follower"]
    for column in ["deviation_mean", "input_power_mean", "interval_slots"]:
        parsed = np.array([float(t) for t in expected[column]])
        assert parsed.tobytes() == got[column].tobytes(), column
    rows = [f for f, n in zip(got["follower"], got["followers"]) if n == 3.0]
    assert rows == ["mean", "worst", "1", "2", "3"] * 3
    # The worst follower's deviation is the largest of the per-realization followers, so its
    # mean is at least every follower's mean.
    for k in range(3):
        block = got["deviation_mean"][9 + 5 * k : 9 + 5 * (k + 1)]
        assert block[1] >= block[2:].max() and block[2:].min() <= block[0] <= block[2:].max()


def test_bad_formations_are_value_errors_naming_the_field():
    exp = eventmimo.Experiment.from_file(ROOT / "experiments" / "formation.toml")
    with pytest.raises(ValueError, match=r"formation\.count"):
        exp.with_values({"formation.count": 0})
    with pytest.raises(ValueError, match=r"scheme\[0\]\.precoder"):
        exp.with_values({"scheme.0.precoder": "widely_linear"})
