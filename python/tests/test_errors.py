"""Errors in the user's terms: a formation's built-in schemes run from `simulate`,
a bad value says what its field takes, a bad argument is a ValueError naming it, a file that
cannot be read names its path; and a run's bounds, warnings and loss column as the CLI's."""

import fcntl
import subprocess
import warnings

import numpy as np
import pytest

import eventmimo
from eventmimo import Experiment

from conftest import ROOT

FORMATION = ROOT / "experiments" / "formation.toml"


def quick(exp: Experiment) -> Experiment:
    """`exp` in a fraction of a second: a 5 s horizon, one SNR, one L_max."""
    return exp.with_values({"scenario.horizon": 5.0})


# Point 13: simulate runs a formation's built-in schemes, as `eventmimo simulate` does.


def test_simulate_runs_a_formations_built_in_schemes_as_the_cli_does(cli):
    exp = Experiment.from_file(FORMATION)
    printed = subprocess.run(
        [cli, "simulate", "--experiment", FORMATION, "--scheme", "all", "--seed", "3",
         "--realization", "2"],
        check=True, capture_output=True, text=True,
    ).stdout.splitlines()
    rows = {line.split()[0]: line.split() for line in printed[2:]}
    assert sorted(rows) == sorted(exp.schemes)
    for scheme in exp.schemes:
        run = eventmimo.simulate(exp, scheme=scheme, seed=3, realization=2)
        m = run.metrics
        _, slots, deviation, input_power, sent, _, energy = rows[scheme]
        assert (m["slots"], m["transmissions"]) == (int(slots), int(sent)), scheme
        assert f"{m['mean_deviation']:.6f}" == deviation, scheme
        assert f"{m['mean_input_power']:.6f}" == input_power, scheme
        assert f"{m['energy']:.4f}" == energy, scheme
        assert run.trace["leader"].shape == (500, 8)
        assert int(run.trace["transmitted"].sum()) == m["transmissions"]
    # The matched baseline takes the neediest scheme's interval in this realization.
    baseline = eventmimo.simulate(exp, scheme="baseline", seed=3, realization=2, trace=False)
    assert baseline.interval == pytest.approx(500 / 84) and baseline.trace is None


def test_a_precoder_or_trigger_of_ones_own_for_a_formation_is_refused_naming_it():
    exp = Experiment.from_file(FORMATION)
    with pytest.raises(ValueError, match=r"^precoder: .*formation of 8 followers"):
        eventmimo.simulate(exp, scheme="neediest", precoder=lambda h, s, n, p: None)
    with pytest.raises(ValueError, match=r"^trigger: .*formation\.count = 1"):
        eventmimo.simulate(exp, scheme="neediest", trigger=lambda lyapunov, drift, slot: True)
    # One follower of the paper's link is the paper's system: a precoder of one's own runs.
    single = exp.with_values({"formation.count": 1})
    own = eventmimo.simulate(single, scheme="neediest", trigger=lambda lyapunov, drift, slot: slot % 5 == 0)
    assert own.metrics["transmissions"] == 100


# Point 14: a value of the wrong type says what the field takes, in the file's words.


@pytest.mark.parametrize(
    "values, message",
    [
        ({"link.leader_antennas": 4.5}, "link.leader_antennas: must be a whole number ≥ 1, got 4.5"),
        ({"link.leader_antennas": -4}, "link.leader_antennas: must be a whole number ≥ 1, got -4"),
        ({"link.follower_antennas": "8"}, 'link.follower_antennas: must be a whole number ≥ 1, got "8"'),
        ({"runs": 2.5}, "runs: must be a whole number from 1 to 1000000, got 2.5"),
        ({"trajectory.realization": -1}, "trajectory.realization: must be a whole number ≥ 0, got -1"),
        ({"channel.csi_delay": 1.5}, "channel.csi_delay: must be a whole number of slots ≥ 0, got 1.5"),
        ({"sweep.0.snr_db": "x"}, 'sweep.0.snr_db: must be a number or a list of numbers, got "x"'),
        ({"sweep.snr_sweep.l_max": [1, "x"]}, 'sweep.snr_sweep.l_max: must be a number or a list of numbers, got [1, "x"]'),
        ({"scheme.baseline.interval": [1]}, "scheme.baseline.interval: must be a number of slots or the name of a scheme, got [1]"),
        ({"scenario.horizon": True}, "scenario.horizon: must be a number, got true"),
        ({"scenario.horizon": "long"}, 'scenario.horizon: must be a number, got "long"'),
        ({"model.leader_noise": "a"}, 'model.leader_noise: must be a number (a multiple of the identity), a list of numbers (a diagonal) or a list of rows, got "a"'),
        ({"name": 3}, "name: must be a string, got 3"),
        # With several values, the one at fault is named, not all of them.
        ({"runs": 4, "link.leader_antennas": 4.5, "scenario.horizon": 5.0}, "link.leader_antennas: must be a whole number ≥ 1, got 4.5"),
    ],
)
def test_a_wrong_value_says_what_the_field_takes(values, message):
    with pytest.raises(ValueError) as caught:
        eventmimo.paper().with_values(values)
    text = str(caught.value)
    assert text == message
    for serde in ["expected usize", "expected u64", "expected f64", "untagged enum", "invalid type"]:
        assert serde not in text


def test_a_count_given_as_an_integral_float_is_that_whole_number():
    exp = eventmimo.paper().with_values(
        {"link.leader_antennas": 4.0, "runs": np.float64(3.0), "trajectory.realization": 2.0, "seed": 7.0}
    )
    assert (exp.runs, exp.seed) == (3, 7)
    assert "leader_antennas = 4\n" in exp.to_toml() and "realization = 2\n" in exp.to_toml()
    # A float field given a float keeps it as written.
    assert "horizon = 5.0\n" in exp.with_values({"scenario.horizon": 5.0, "runs": 4.0}).to_toml()
    # Read as a whole number, a value may still be out of range: that is the error then.
    with pytest.raises(ValueError, match=r"^trajectory\.realization: must be smaller than runs$"):
        exp.with_values({"runs": 2.0})
    # A count varied by a sweep, from NumPy's floats.
    formation = Experiment.from_file(FORMATION).with_values(
        {
            "sweep.followers.vary": [
                {"field": "formation.count", "values": np.array([1.0, 2.0]), "name": "followers"}
            ],
            "formation.count": 2.0,
        }
    )
    assert "values = [1, 2]" in formation.to_toml() and "count = 2\n" in formation.to_toml()
    with pytest.raises(ValueError, match=r"^link\.leader_antennas: must be a whole number ≥ 1, got 4\.5$"):
        eventmimo.paper().with_values({"link.leader_antennas": 4.5, "runs": 3.0})
    with pytest.raises(ValueError, match=r"^link\.leader_antennas: must be between 1 and"):
        eventmimo.paper().with_values({"link.leader_antennas": 0.0})


def test_a_files_wrong_value_says_what_the_field_takes_in_the_cli_and_python(cli, tmp_path):
    paper = (ROOT / "experiments" / "paper.toml").read_text()
    for old, new, said in [
        ("leader_antennas = 8", "leader_antennas = 4.5", "must be a whole number ≥ 1, got 4.5"),
        ("runs = 50", "runs = -3", "must be a whole number from 1 to 1000000, got -3"),
        ("snr_db = 15.0", 'snr_db = "high"', 'must be a number or a list of numbers'),
    ]:
        assert old in paper
        bad = tmp_path / "bad.toml"
        bad.write_text(paper.replace(old, new, 1))
        checked = subprocess.run([cli, "check", bad], capture_output=True, text=True)
        assert checked.returncode == 2 and said in checked.stderr, checked.stderr
        with pytest.raises(ValueError) as caught:
            Experiment.from_file(bad)
        assert said in str(caught.value) and str(caught.value) in checked.stderr
        assert "expected usize" not in checked.stderr and "untagged" not in checked.stderr


def test_simulate_names_snr_db_once():
    with pytest.raises(ValueError) as caught:
        eventmimo.simulate(snr_db=float("nan"))
    assert str(caught.value) == "snr_db: must be a finite number, got NaN"


# Point 15: a negative or too large count is a ValueError naming the argument; seeds take
# 0 … 2⁶⁴ − 1 everywhere.


@pytest.mark.parametrize("name", ["seed", "realization", "point_key"])
@pytest.mark.parametrize("value", [-1, 2**64])
def test_simulate_names_an_argument_out_of_range(name, value):
    with pytest.raises(ValueError, match=rf"^{name}: must be a whole number from 0 to 2⁶⁴ − 1, got {value}$"):
        eventmimo.simulate(**{name: value}, trace=False)


def test_simulate_names_an_argument_of_the_wrong_type():
    with pytest.raises(TypeError, match=r"^realization: "):
        eventmimo.simulate(realization=1.5, trace=False)


def test_seeds_take_all_of_0_to_2_to_the_64_minus_1():
    top = 2**64 - 1
    assert eventmimo.simulate(seed=top, point_key=top, realization=top, trace=False).key == (top, top, top)
    for seed in [0, 2**63 - 1, 2**63, top]:
        exp = eventmimo.paper().with_values({"seed": seed})
        assert exp.seed == seed
        assert Experiment.from_toml(exp.to_toml()).seed == seed
    big = eventmimo.paper().with_values({"seed": top})
    assert eventmimo.simulate(big, trace=False).key == (top, 0, 0)
    for bad in [-1, 2**64]:
        with pytest.raises(ValueError, match=rf"^seed: must be a whole number from 0 to 2⁶⁴ − 1, got {bad}$"):
            eventmimo.paper().with_values({"seed": bad})


def test_run_names_runs_and_threads_out_of_range():
    exp = quick(eventmimo.paper())
    with pytest.raises(ValueError, match=r"^runs: must be between 1 and 1000000, got -1$"):
        exp.run(runs=-1)
    with pytest.raises(ValueError, match=r"^threads: must be between 1 and \d+ .*, got -1$"):
        exp.run(runs=1, threads=-1)


# Point 16: a file that cannot be read names its path.


def test_a_missing_file_is_file_not_found_naming_the_path(tmp_path):
    missing = tmp_path / "nowhere" / "missing.toml"
    with pytest.raises(FileNotFoundError) as caught:
        Experiment.from_file(missing)
    assert caught.value.filename == str(missing)
    assert str(missing) in str(caught.value)
    with pytest.raises(IsADirectoryError) as caught:
        Experiment.from_file(tmp_path)
    assert caught.value.filename == str(tmp_path)


def test_a_file_too_large_or_not_text_is_a_value_error_naming_it(tmp_path):
    large = tmp_path / "large.toml"
    large.write_bytes(b"#" * (4 * 2**20 + 1))
    with pytest.raises(ValueError, match=rf"^{large}: an experiment file has at most 4 MB"):
        Experiment.from_file(large)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b'name = "\xff"\n')
    with pytest.raises(ValueError, match=rf"^{binary}: not a text file"):
        Experiment.from_file(binary)
    with pytest.raises(ValueError, match=r"at most 4 MB"):
        Experiment.from_toml("#" * (4 * 2**20 + 1))


@pytest.fixture(scope="module")
def small_results() -> "eventmimo.Results":
    return quick(eventmimo.paper()).run(runs=2)


def test_write_refuses_in_pythons_words_naming_dir(small_results, tmp_path):
    out = tmp_path / "out"
    small_results.write(out)
    other = quick(eventmimo.paper()).run(runs=3)
    with pytest.raises(ValueError) as caught:
        other.write(out)
    text = str(caught.value)
    assert text.startswith("dir: ") and "another experiment" in text and "force=True" in text
    assert "--force" not in text and "--out" not in text
    # A folder another process writes into (it holds the lock).
    (out / ".eventmimo").mkdir(exist_ok=True)
    with open(out / ".eventmimo" / "lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        with pytest.raises(ValueError, match=r"^dir: .*in use by another eventmimo process"):
            small_results.write(out, force=True)
    # A path that is a file, or lies below one.
    file = tmp_path / "a_file"
    file.write_text("")
    for path in [file, file / "below"]:
        with pytest.raises(ValueError, match=r"^dir: .*is not a folder"):
            small_results.write(path)


# The core's run bounds, warnings and loss column, from Python.


def test_threads_are_bounded_before_any_thread_starts():
    exp = quick(eventmimo.paper())
    for threads in [1025, 100_000]:
        with pytest.raises(ValueError, match=rf"^threads: must be between 1 and \d+ .*, got {threads}$"):
            exp.run(runs=1, threads=threads)


def test_a_run_warns_of_a_doppler_past_the_sampling_limit():
    exp = quick(eventmimo.paper()).with_values({"channel.doppler_hz": 8.0})
    with pytest.warns(eventmimo.EventmimoWarning, match=r"doppler_hz = 8 Hz is past the sampling limit"):
        exp.run(runs=1)
    assert issubclass(eventmimo.EventmimoWarning, RuntimeWarning)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quick(eventmimo.paper()).run(runs=1)


def test_a_lossy_sweep_has_lost_mean_and_warns_of_a_scheme_that_lost_everything(paper8):
    exp = quick(eventmimo.paper()).with_values({"channel.erasure_probability": 1.0})
    with pytest.warns(RuntimeWarning) as warned:
        results = exp.run(runs=3)
    said = [str(w.message) for w in warned]
    for scheme in ["proposed", "baseline"]:
        assert any(f'scheme "{scheme}" lost at least 99% of its transmissions' in s for s in said)
    for name in results.sweeps:
        table = results.sweep(name)
        assert table["lost_mean"].tolist() == (table["transmissions"] / table["runs"]).tolist()
        assert (table["transmissions"] > 0).all()
    for name in paper8.sweeps:
        assert "lost_mean" not in paper8.sweep(name)
