"""Errors in the user's terms (issue 24): a formation's built-in schemes run from `simulate`,
a bad value says what its field takes, a bad argument is a ValueError naming it, a file that
cannot be read names its path; and a run's bounds, warnings and loss column as the CLI's."""

import subprocess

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
