"""Python parts in a whole experiment (issue 26): a NumPy F* registered by name runs the
paper's sweeps, its matched baseline and the report, equal to the built-in scheme to 1e-12;
a Python trigger is calibrated as the built-in one is; a Python channel draws from its
realization's own generator; results do not depend on the thread count; a failure inside a
callable is raised as itself, with the realization's place."""

import json
import pathlib

import numpy as np
import pytest

import eventmimo
from test_callables import close, numpy_f_star

NUMBERS = [
    "deviation_mean",
    "deviation_ci95",
    "deviation_median",
    "input_power_mean",
    "input_power_ci95",
    "interval_slots",
    "energy",
]


def rows(table, scheme):
    return table["scheme"] == scheme


@pytest.fixture(scope="module")
def with_numpy_f_star():
    """The paper's experiment with a NumPy F* beside F*, and a baseline matched to it."""
    exp = (
        eventmimo.paper()
        .with_values({"runs": 6})
        .with_precoder("numpy_f_star", numpy_f_star, version="1")
        .with_scheme(name="mine", precoder="numpy_f_star", trigger="event")
        .with_scheme(name="mine_baseline", precoder="water_filling", trigger="periodic", match="mine")
    )
    return exp, exp.run(threads=2)


def test_a_numpy_f_star_gives_the_built_in_schemes_numbers_over_every_sweep(with_numpy_f_star):
    _, results = with_numpy_f_star
    for sweep in ["snr_sweep", "lmax_sweep"]:
        table = results.sweep(sweep)
        for built_in, mine in [("proposed", "mine"), ("baseline", "mine_baseline")]:
            a, b = rows(table, mine), rows(table, built_in)
            assert a.sum() == b.sum() > 0
            for column in ["transmissions", "runs", "slots"]:
                assert (table[column][a] == table[column][b]).all(), (sweep, mine, column)
            for column in NUMBERS:
                close(table[column][a], table[column][b], f"{sweep} {mine} {column}")
    assert "mine" in results.report()


def test_realizations_are_the_run_records_values_bit_for_bit(with_numpy_f_star, tmp_path):
    exp, results = with_numpy_f_star
    r = results.realizations("snr_sweep")
    n = len(exp.schemes) * 7 * exp.runs
    assert all(len(column) == n for column in r.values())
    results.write(tmp_path)
    for p in range(7):
        sealed = (tmp_path / ".eventmimo" / "points" / f"0-{p}.json").read_text()
        record = json.loads(sealed)["content"]
        for scheme in record["schemes"]:
            at = (r["point"] == p) & (r["scheme"] == scheme["scheme"])
            kept = scheme["realizations"]
            assert at.sum() == len(kept)
            assert list(r["realization"][at]) == list(range(len(kept)))
            for field in ["mean_deviation", "mean_input_power", "energy"]:
                assert [float(x) for x in r[field][at]] == [m[field] for m in kept], field
            assert list(r["transmissions"][at]) == [m["transmissions"] for m in kept]


def test_one_and_two_threads_give_the_same_numbers(with_numpy_f_star):
    exp, two = with_numpy_f_star
    one = exp.run(threads=1)
    a, b = one.realizations("snr_sweep"), two.realizations("snr_sweep")
    for column in a:
        assert np.array_equal(a[column], b[column]), column


def test_a_python_trigger_is_calibrated_as_the_built_in_threshold_trigger():
    text = """
name = "calibrated"
runs = 40
[scenario]
horizon = 20.0
[[scheme]]
name = "every8"
trigger = "periodic"
precoder = "water_filling"
interval = 8.0
[[scheme]]
name = "mine"
trigger = "TRIGGER"
precoder = "lyapunov_drift"
match_interval = "every8"
[[sweep]]
name = "s"
snr_db = [0.0, 10.0]
l_max = 1.0
"""
    calls = []

    def threshold(expected_lyapunov, expected_drift, slot, l_max):
        calls.append(l_max)
        return expected_lyapunov > l_max

    built_in = eventmimo.Experiment.from_toml(text.replace("TRIGGER", "threshold")).run()
    mine = (
        eventmimo.Experiment.from_toml(text.replace("TRIGGER", "my_threshold"))
        .with_trigger("my_threshold", threshold)
        .run()
    )
    a, b = mine.sweep("s"), built_in.sweep("s")
    assert (a["transmissions"] == b["transmissions"]).all()
    close(a["calibrated_l_max"][rows(a, "mine")], b["calibrated_l_max"][rows(b, "mine")], "L_max")
    # The pooled interval the calibration matches (MATCH_TOLERANCE = 0.5%).
    mine_rows = rows(a, "mine")
    interval = a["slots"][mine_rows] / a["transmissions"][mine_rows]
    assert np.all(np.abs(interval - 8.0) <= 0.005 * 8.0), interval
    assert len(set(calls)) > 3, "the calibration tried several thresholds"


def test_a_python_channel_draws_from_its_realizations_own_generator():
    def rayleigh(slot, rng):
        return (rng.standard_normal((8, 8)) + 1j * rng.standard_normal((8, 8))) / np.sqrt(2)

    text = eventmimo.paper().to_toml().replace("[scenario]", "[channel]\nmodel = \"numpy_rayleigh\"\n\n[scenario]")
    exp = eventmimo.Experiment.from_toml(text).with_values({"runs": 4}).with_channel("numpy_rayleigh", rayleigh)
    one, two = exp.run(threads=1), exp.run(threads=2)
    a, b = one.realizations("snr_sweep"), two.realizations("snr_sweep")
    for column in a:
        assert np.array_equal(a[column], b[column]), column
    # draw_channel gives what the channel drew for that realization: the generator is the
    # realization's, wherever and whenever it runs.
    h = eventmimo.draw_channel(exp, sweep="snr_sweep", point=0, realization=2, slot=0)
    again = eventmimo.draw_channel(exp, sweep="snr_sweep", point=0, realization=2, slot=0)
    other = eventmimo.draw_channel(exp, sweep="snr_sweep", point=0, realization=3, slot=0)
    assert np.array_equal(h, again) and not np.array_equal(h, other)
    # Statistically the paper's channel: CN(0, 1) entries.
    assert abs(np.mean(np.abs(h) ** 2) - 1) < 4 * np.sqrt(1 / 64)
    # The built-in paper's schemes are unchanged by the stream the channel uses.
    paper = eventmimo.paper().with_values({"runs": 4}).run()
    assert not np.array_equal(paper.realizations("snr_sweep")["mean_deviation"], a["mean_deviation"])


def test_a_parts_version_is_part_of_the_experiment(tmp_path):
    def exp(version):
        return (
            eventmimo.paper()
            .with_values({"runs": 2, "scenario.horizon": 5.0})
            .with_precoder("numpy_f_star", numpy_f_star, version=version)
            .with_scheme(name="mine", precoder="numpy_f_star", trigger="event")
        )

    assert exp("1") == exp("1") and exp("1") != exp("2")
    exp("1").run().write(tmp_path)
    with pytest.raises(ValueError, match="dir:.*another experiment"):
        exp("2").run().write(tmp_path)
    identity = (tmp_path / ".eventmimo" / "experiment.toml").read_text()
    assert 'precoder of one\'s own "numpy_f_star", version "1", source sha256:' in identity, identity[:300]


def test_an_exception_inside_a_callable_is_raised_as_itself_with_its_place():
    class Broken(Exception):
        pass

    def broken(H, Sigma, noise_variance, power):
        if power > 0:
            raise Broken("my precoder gave up")

    exp = (
        eventmimo.paper()
        .with_values({"runs": 2})
        .with_precoder("broken", broken)
        .with_scheme(name="mine", precoder="broken", trigger="event")
    )
    with pytest.raises(Broken, match="gave up") as raised:
        exp.run()
    notes = " ".join(getattr(raised.value, "__notes__", []))
    assert 'scheme "mine"' in notes and "realization" in notes and "slot" in notes, notes
    assert raised.traceback[-1].name == "broken"

    def wrong_shape(H, Sigma, noise_variance, power):
        return np.zeros((3, 3))

    bad = exp.with_precoder("broken", wrong_shape)
    with pytest.raises(ValueError, match=r'broken: scheme "mine".*slot \d+.*shape'):
        bad.run()


def test_unknown_parts_and_bad_schemes_are_refused_naming_the_field():
    exp = eventmimo.paper().with_scheme(name="mine", precoder="nobody", trigger="event")
    with pytest.raises(ValueError, match=r"scheme\[2\]\.precoder.*nobody.*with_precoder"):
        exp.run(runs=1)
    with pytest.raises(ValueError, match=r"scheme\[2\]\.name"):
        eventmimo.paper().with_scheme(name="proposed", precoder="lyapunov_drift", trigger="event")
    with pytest.raises(ValueError, match=r"precoder.*built-in"):
        eventmimo.paper().with_precoder("water_filling", numpy_f_star)
    with pytest.raises(ValueError, match="precoder: must be a callable"):
        eventmimo.paper().with_precoder("mine", 3)
    with pytest.raises(ValueError, match=r"scheme\[2\]\.match_interval"):
        eventmimo.paper().with_scheme(name="x", precoder="lyapunov_drift", trigger="event", match="nobody")


def listing(folder: pathlib.Path):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() and ".eventmimo" not in p.parts)


def test_three_shards_of_a_python_part_merge_to_the_plain_runs_bytes(tmp_path):
    def exp(version="1"):
        return (
            eventmimo.paper()
            .with_values({"runs": 4, "scenario.horizon": 10.0})
            .with_precoder("numpy_f_star", numpy_f_star, version=version)
            .with_scheme(name="mine", precoder="numpy_f_star", trigger="event")
            .with_scheme(name="mine_baseline", precoder="water_filling", trigger="periodic", match="mine")
        )

    plain, sharded = tmp_path / "plain", tmp_path / "sharded"
    exp().run(out=plain)
    done = [exp().run(out=sharded, shard=(i, 3)) for i in (1, 2, 3)]
    assert sum(d["computed"] for d in done) > 3 and all(d["shard"][1] == 3 for d in done)
    # Stage 2 of a point waits for every shard's stage 1: a second pass finishes it.
    for i in (1, 2, 3):
        exp().run(out=sharded, shard=(i, 3))
    with pytest.raises(ValueError, match="parts of one's own"):
        eventmimo.merge(sharded)
    with pytest.raises(ValueError, match="another experiment"):
        eventmimo.merge(sharded, exp("2"))
    with pytest.raises(ValueError, match="another experiment"):
        exp("2").run(out=sharded, shard=(1, 3))
    merged = eventmimo.merge(sharded, exp())
    for name in ["snr_sweep.csv", "lmax_sweep.csv", "trajectory.csv", "report.md"]:
        assert (plain / name).read_bytes() == (sharded / name).read_bytes(), name
    assert set(listing(plain)) == set(listing(sharded))
    assert np.array_equal(merged.realizations("snr_sweep")["mean_deviation"], exp().run().realizations("snr_sweep")["mean_deviation"])


def test_a_slurm_array_tasks_shard_is_read_from_its_environment(tmp_path, monkeypatch):
    exp = eventmimo.paper().with_values({"runs": 2, "scenario.horizon": 5.0})
    for name, value in [("SLURM_ARRAY_TASK_ID", "7"), ("SLURM_ARRAY_TASK_MIN", "5"), ("SLURM_ARRAY_TASK_COUNT", "4")]:
        monkeypatch.setenv(name, value)
    assert exp.run(out=tmp_path / "r", shard="slurm")["shard"] == (3, 4)
    monkeypatch.delenv("SLURM_ARRAY_TASK_ID")
    with pytest.raises(ValueError, match="SLURM_ARRAY_TASK_ID"):
        exp.run(out=tmp_path / "r", shard="slurm")
    for bad in [(0, 3), (4, 3), "all", (1,)]:
        with pytest.raises(ValueError, match="shard"):
            exp.run(out=tmp_path / "r", shard=bad)
    with pytest.raises(ValueError, match="out"):
        exp.run(shard=(1, 2))
