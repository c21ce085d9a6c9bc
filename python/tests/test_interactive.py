"""A notebook stays alive while Rust computes: the GIL is released, Ctrl-C stops the run and
nothing keeps running; bad input is a ValueError naming the field, a failed realization a
SimulationError that replays."""

import _thread
import pathlib
import subprocess
import sys
import threading
import time

import pytest

import eventmimo

from conftest import ROOT


def test_a_python_thread_runs_while_rust_computes():
    counter = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            counter[0] += 1

    worker = threading.Thread(target=count)
    worker.start()
    time.sleep(0.05)
    before = counter[0]
    eventmimo.paper().run(runs=100)
    during = counter[0] - before
    stop.set()
    worker.join()
    # With the GIL held for the whole run the thread would not advance at all.
    assert during > 1000, during


def test_ctrl_c_interrupts_a_run_and_nothing_keeps_running():
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    start = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        eventmimo.paper().run(runs=100_000)  # hours if it were not stopped
    stopped_after = time.perf_counter() - start - 0.3
    print(f"KeyboardInterrupt {stopped_after * 1000:.0f} ms after Ctrl-C")
    # The run's threads are gone: the process spends no CPU time while Python sleeps.
    cpu = time.process_time()
    time.sleep(0.5)
    assert time.process_time() - cpu < 0.2
    # And the next run works.
    assert eventmimo.paper().with_values({"scenario.horizon": 2.0}).run(runs=2).sweeps


def test_ctrl_c_stops_even_one_long_realization():
    # 10^7 slots, the most a realization may have: seconds of simulation on one thread.
    exp = eventmimo.paper().with_values({"scenario.horizon": 1e6})
    at_interrupt = []

    def interrupt():
        at_interrupt.append(time.process_time())
        _thread.interrupt_main()

    timer = threading.Timer(0.5, interrupt)
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        exp.run(runs=2, threads=1)
    spent = time.process_time() - at_interrupt[0]
    print(f"CPU time from Ctrl-C to KeyboardInterrupt: {spent * 1000:.0f} ms")
    # The realization stops within a few thousand slots, not at its end (seconds of CPU).
    assert spent < 0.5, spent


def test_progress_true_prints_the_realizations(capsys, monkeypatch):
    # Without tqdm (test_conventions.py has the bar): the count as text on stderr.
    monkeypatch.setitem(sys.modules, "tqdm", None)
    eventmimo.paper().with_values({"scenario.horizon": 2.0}).run(runs=2, progress=True)
    err = capsys.readouterr().err
    assert "52/52 realizations" in err, err
    with pytest.raises(ValueError, match="progress"):
        eventmimo.paper().run(runs=2, progress="yes")


def test_a_raising_progress_callable_stops_the_run():
    def fail(done, total):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        eventmimo.paper().run(runs=1000, progress=fail)


def test_bad_values_name_the_field():
    exp = eventmimo.paper()
    with pytest.raises(ValueError, match="link.leader_antenas"):
        exp.with_values({"link.leader_antenas": 4})
    with pytest.raises(ValueError, match="leader_antennas"):
        exp.with_values({"link.leader_antennas": 0})
    with pytest.raises(ValueError, match="horizon"):
        exp.with_values({"scenario.horizon": -1.0})
    with pytest.raises(ValueError, match="link.leader_antennas"):
        exp.with_values({"link.leader_antennas": 4.5})
    with pytest.raises(ValueError, match="runs"):
        exp.with_values({"runs": 0})
    with pytest.raises(ValueError, match="runs"):
        exp.run(runs=0)
    with pytest.raises(ValueError, match='sweep.nope.snr_db: no sweep is numbered or named "nope"'):
        exp.with_values({"sweep.nope.snr_db": [0.0]})
    # A list that contains itself, or one nested too deep, is an error, not a crash.
    cyclic: list = []
    cyclic.append(cyclic)
    deep: object = 1.0
    for _ in range(20000):
        deep = [deep]
    for bad in [cyclic, deep]:
        with pytest.raises(ValueError, match="model.state_weight: the value is nested"):
            exp.with_values({"model.state_weight": bad})
    with pytest.raises(ValueError, match="threads"):
        exp.run(runs=1, threads=0)
    with pytest.raises(ValueError, match="model.sample_time"):
        exp.with_values({"model.sample_time": object()})
    changed = exp.with_values({"link.leader_antennas": 4, "scenario.horizon": 30.0, "channel.rician_k": 2})
    assert "leader_antennas = 4" in changed.to_toml() and "rician_k = 2" in changed.to_toml()
    assert exp.to_toml() != changed.to_toml(), "with_values returns a new experiment"
    # Any field: the seed, a sweep's points by the sweep's name, a scheme's by index; None
    # resets a field to its default.
    other = exp.with_values({"seed": 3, "sweep.snr_sweep.snr_db": [0.0, 10.0], "scheme.1.precoder": "equal_power"})
    assert other.seed == 3
    table = other.with_values({"sweep.lmax_sweep.l_max": 1.0, "scenario.horizon": 5.0}).run(runs=2).sweep("snr_sweep")
    assert sorted(set(table["snr_db"].tolist())) == [0.0, 10.0]
    assert "precoder = \"equal_power\"" in other.to_toml()
    reset = changed.with_values({"scenario.horizon": None})
    assert eventmimo.simulate(reset).metrics["slots"] == 500, "the default horizon, 50 s"


def test_the_cli_and_python_give_the_same_message(cli, tmp_path):
    bad = tmp_path / "bad.toml"
    paper = (ROOT / "experiments" / "paper.toml").read_text()
    bad.write_text(paper.replace("leader_antennas = 8", "leader_antennas = 0"))
    cli_message = subprocess.run([cli, "check", bad], capture_output=True, text=True)
    assert cli_message.returncode == 2
    with pytest.raises(ValueError) as python_message:
        eventmimo.Experiment.from_file(bad)
    assert str(python_message.value) in cli_message.stderr
    with pytest.raises(ValueError, match="leader_antennas"):
        eventmimo.Experiment.from_toml(bad.read_text())
    with pytest.raises(FileNotFoundError):
        eventmimo.Experiment.from_file(tmp_path / "missing.toml")
    assert eventmimo.Experiment.from_file(ROOT / "experiments" / "ablations.toml").name == "ablations"


def test_a_failed_realization_raises_a_simulation_error_that_replays(cli, tmp_path):
    paper_text = (ROOT / "experiments" / "paper.toml").read_text()
    broken = paper_text.replace("leader_noise = 1e-5", "leader_noise = 1e200")
    path = tmp_path / "broken.toml"
    path.write_text(broken)
    for exp, where in [
        (eventmimo.Experiment.from_file(path), "file"),
        (eventmimo.paper().with_values({"model.leader_noise": 1e200}), "changed"),
    ]:
        with pytest.raises(eventmimo.SimulationError) as caught:
            exp.run(runs=2)
        e = caught.value
        assert (e.sweep, e.point, e.realization, e.seed) == ("snr_sweep", 0, 0, 20200315)
        assert "slot" in str(e) and e.replay in str(e)
        # The replay command, run, fails the same way: the file it names is the experiment.
        if where == "file":
            assert f"--experiment {path}" in e.replay
        else:
            assert "--experiment EXPERIMENT.toml" in e.replay
            (tmp_path / "EXPERIMENT.toml").write_text(e.experiment_toml)
        args = e.replay.split()[1:]
        replayed = subprocess.run([cli, *args], cwd=tmp_path, capture_output=True, text=True)
        assert replayed.returncode == 1, (where, replayed.stdout, replayed.stderr)
        cause = str(e).split("): ", 1)[1].split("\n")[0]
        assert cause in replayed.stderr, (cause, replayed.stderr)
        # And from Python, with the same key.
        with pytest.raises(eventmimo.SimulationError, match="slot"):
            eventmimo.simulate(
                exp, scheme=e.scheme, snr_db=e.snr_db, l_max=e.l_max, seed=e.seed,
                point_key=e.point_key, realization=e.realization, sweep=e.sweep,
                interval=e.interval, threshold=e.threshold,
            )
    # It pickles, for process pools.
    import pickle
    again = pickle.loads(pickle.dumps(e))
    assert type(again) is eventmimo.SimulationError and again.replay == e.replay


def test_simulate_checks_its_arguments():
    with pytest.raises(ValueError, match='scheme: no scheme is named "nope"'):
        eventmimo.simulate(scheme="nope")
    with pytest.raises(ValueError, match="snr_db"):
        eventmimo.simulate(snr_db=float("nan"))
    with pytest.raises(ValueError, match="l_max"):
        eventmimo.simulate(l_max=-1.0)
    with pytest.raises(ValueError, match="interval"):
        eventmimo.simulate(scheme="proposed", interval=3.0)
    with pytest.raises(ValueError, match="sweep"):
        eventmimo.simulate(sweep="nope")


def test_the_trace_agrees_with_the_metrics():
    run = eventmimo.simulate(scheme="proposed", snr_db=10.0)
    t, m = run.trace, run.metrics
    assert t["leader"].shape == (500, 8) == t["estimate"].shape
    assert int(t["transmitted"].sum()) == m["transmissions"]
    assert t["lyapunov"].mean() == pytest.approx(m["mean_deviation"], rel=1e-12)
    assert t["input_power"].mean() == pytest.approx(m["mean_input_power"], rel=1e-12)
    assert t["transmit_power"].sum() == pytest.approx(m["energy"], rel=1e-12)
    assert (t["transmit_power"][~t["transmitted"]] == 0).all()
    assert (t["time"] == t["slot"] * 0.1).all()
    # The event trigger's rule, read off the trace.
    fired = (t["expected_lyapunov"] > 1.0) & (t["expected_drift"] >= 0)
    assert (fired == t["transmitted"]).all()
    assert eventmimo.simulate(trace=False).trace is None


def test_the_stubs_match_the_module():
    result = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "eventmimo"], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_the_quickstart_runs(tmp_path):
    script = ROOT / "examples" / "python" / "quickstart.py"
    result = subprocess.run(
        [sys.executable, script, "--runs", "4", "--out", tmp_path], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert "proposed" in result.stdout
