"""What a NumPy/pandas user expects: experiments, results and realizations pickle and
deep-copy bit for bit (and so cross a multiprocessing pool), experiments compare by their
files, the reprs say what an object holds, and the progress bar is tqdm's where it can be."""

import _thread
import copy
import multiprocessing
import pickle
import struct
import sys
import threading

import numpy as np
import pytest

import eventmimo

from conftest import ROOT


def small_experiment(seed=None):
    values = {"runs": 2, "scenario.horizon": 5.0}
    if seed is not None:
        values["seed"] = seed
    return eventmimo.paper().with_values(values)


@pytest.fixture(scope="module")
def small():
    return small_experiment().run()


def assert_columns_identical(a, b):
    """Two dicts of NumPy columns: the same names in order, dtypes and bytes."""
    assert list(a) == list(b)
    for name in a:
        assert a[name].dtype == b[name].dtype, name
        assert a[name].shape == b[name].shape, name
        assert a[name].tobytes() == b[name].tobytes(), name


def bits(x):
    return struct.pack("<d", x) if isinstance(x, float) else x


TIMING = {"wall_time_s", "slots_per_second", "ns_per_slot"}


def assert_results_identical(a, b, same_run=True):
    """Every number of two results bit for bit (of one run: its timing too)."""
    assert a.sweeps == b.sweeps
    for name in a.sweeps:
        assert_columns_identical(a.sweep(name), b.sweep(name))
    assert_columns_identical(a.trajectory(), b.trajectory())
    summary = {k: bits(v) for k, v in a.summary.items() if same_run or k not in TIMING}
    assert summary == {k: bits(v) for k, v in b.summary.items() if same_run or k not in TIMING}
    assert a.claims() == b.claims()
    assert a.report() == b.report()


def run_in_child(exp):
    """What a pool worker does: run the experiment it was sent, send its results back."""
    return exp.run(threads=1)


# --- pickling --------------------------------------------------------------------------


@pytest.mark.parametrize("duplicate", [lambda x: pickle.loads(pickle.dumps(x)), copy.deepcopy])
def test_an_experiment_survives_pickling_and_deepcopy_equal(duplicate):
    from_file = eventmimo.Experiment.from_file(ROOT / "experiments" / "paper.toml")
    for exp in [eventmimo.paper(), small_experiment(seed=7), from_file]:
        again = duplicate(exp)
        assert type(again) is eventmimo.Experiment
        assert again == exp and hash(again) == hash(exp)
        assert again.to_toml() == exp.to_toml() and again.describe() == exp.describe()
    # Where it came from travels too: a failure's replay names the same file.
    assert duplicate(from_file).__reduce__()[1][1:] == ("file", ROOT / "experiments" / "paper.toml")


@pytest.mark.parametrize("duplicate", [lambda x: pickle.loads(pickle.dumps(x)), copy.deepcopy])
def test_results_survive_pickling_and_deepcopy_bit_for_bit(small, duplicate):
    again = duplicate(small)
    assert type(again) is eventmimo.Results
    assert_results_identical(small, again)
    assert repr(again) == repr(small)


@pytest.mark.parametrize("duplicate", [lambda x: pickle.loads(pickle.dumps(x)), copy.deepcopy])
def test_a_realization_survives_pickling_and_deepcopy_bit_for_bit(duplicate):
    for traced in [True, False]:
        run = eventmimo.simulate(small_experiment(), scheme="baseline", trace=traced)
        again = duplicate(run)
        assert (again.scheme, again.key, again.interval, again.threshold) == (
            run.scheme, run.key, run.interval, run.threshold
        )
        assert {k: bits(v) for k, v in again.metrics.items()} == {
            k: bits(v) for k, v in run.metrics.items()
        }
        if traced:
            assert_columns_identical(run.trace, again.trace)
            # A copy, not a view: changing it leaves the original alone.
            again.trace["lyapunov"][0] = -1.0
            assert run.trace["lyapunov"][0] != -1.0
        else:
            assert again.trace is None


def test_a_spawned_pool_runs_two_experiments_and_returns_their_results():
    experiments = [small_experiment(), small_experiment(seed=3)]
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        returned = pool.map(run_in_child, experiments)
    for exp, results in zip(experiments, returned):
        assert_results_identical(results, exp.run(threads=1), same_run=False)
    assert returned[0].sweep("snr_sweep")["deviation_mean"].tobytes() != (
        returned[1].sweep("snr_sweep")["deviation_mean"].tobytes()
    ), "the two seeds are two experiments"


# --- equality and repr -----------------------------------------------------------------


def test_experiments_are_equal_when_their_files_are():
    paper = eventmimo.paper()
    assert eventmimo.paper() == paper and not eventmimo.paper() != paper
    assert paper.with_values({"seed": 2}) != paper
    assert not paper.with_values({"seed": 2}) == paper
    # A value set and set back is the same file; the same file from another source too.
    assert paper.with_values({"seed": 2}).with_values({"seed": paper.seed}) == paper
    assert eventmimo.Experiment.from_toml(paper.to_toml()) == paper
    assert eventmimo.Experiment.from_file(ROOT / "experiments" / "paper.toml") == paper
    assert len({paper, eventmimo.paper(), paper.with_values({"seed": 2})}) == 2
    assert paper != "paper" and paper != None  # noqa: E711 - the operator is under test


def test_the_reprs_say_what_an_object_holds(small):
    text = repr(eventmimo.paper())
    for part in [
        '"paper"', "runs=50", "seed=20200315", "proposed: event + lyapunov_drift",
        "baseline: periodic at proposed's interval + water_filling",
        "snr_sweep: 7 points", "lmax_sweep: 6 points", "trajectory=(snr_db=0, l_max=1",
    ]:
        assert part in text, (part, text)
    text = repr(small)
    for part in ['"paper"', "runs=2", '"snr_sweep": 7 points', "trajectory=True", "wall_time_s="]:
        assert part in text, (part, text)
    run = eventmimo.simulate(small_experiment(), scheme="baseline", trace=False)
    text = repr(run)
    for part in ['"baseline"', "slots=50", f"transmissions={run.metrics['transmissions']}",
                 "interval=", "trace=None"]:
        assert part in text, (part, text)


# --- progress --------------------------------------------------------------------------


def test_progress_true_is_a_tqdm_bar_that_reaches_the_total_and_closes(monkeypatch, capsys):
    tqdm_auto = pytest.importorskip("tqdm.auto")
    import tqdm.std

    bars = []

    class Recording(tqdm.std.tqdm):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.closed_at = None
            bars.append(self)

        def close(self):
            if self.closed_at is None:
                self.closed_at = self.n
            super().close()

    monkeypatch.setattr(tqdm_auto, "tqdm", Recording)
    eventmimo.paper().with_values({"scenario.horizon": 2.0}).run(runs=2, progress=True)
    assert len(bars) == 1
    assert bars[0].total == 52 and bars[0].closed_at == 52
    err = capsys.readouterr().err
    assert "52/52" in err and "realization" in err, err
    assert "52/52 realizations" not in err, "the bar, not the plain text"

    # Stopped by Ctrl-C, the bar is closed where the run stopped.
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        eventmimo.paper().run(runs=100_000, progress=True)
    assert len(bars) == 2 and bars[1].closed_at is not None
    assert bars[1].closed_at < bars[1].total


def test_progress_true_without_tqdm_prints_plain_text(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "tqdm", None)
    eventmimo.paper().with_values({"scenario.horizon": 2.0}).run(runs=2, progress=True)
    assert "52/52 realizations" in capsys.readouterr().err
