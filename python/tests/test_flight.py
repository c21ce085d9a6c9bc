"""The rigid-body plant from Python (issue 27): a scheme flown on it through with_scheme's
`plant`, paired with the paper's linear schemes; its flight columns in the sweep tables;
the plant's fields through with_values; a bad plant refused as ValueError naming the field."""

import numpy as np
import pytest

import eventmimo


def test_a_rigid_body_scheme_flies_beside_the_papers():
    exp = eventmimo.paper().with_scheme(
        name="proposed_rigid", precoder="lyapunov_drift", trigger="event", plant="rigid_body"
    )
    table = exp.run(runs=2).sweep("snr_sweep")
    rigid = table["scheme"] == "proposed_rigid"
    assert set(table["plant"][rigid]) == {"rigid_body"}
    assert set(table["plant"][~rigid]) == {"linear"}
    # Propulsion energy exists on the rigid body alone: about 36 W of hover for 50 s.
    energy = table["propulsion_energy_mean"]
    assert np.all(np.isnan(energy[~rigid]))
    assert np.all((energy[rigid] > 1500) & (energy[rigid] < 2100)), energy[rigid]
    # The linear schemes keep the paper's numbers: the same realizations as without it.
    alone = eventmimo.paper().run(runs=2).sweep("snr_sweep")
    same = table["scheme"] == "proposed"
    np.testing.assert_array_equal(table["deviation_mean"][same], alone["deviation_mean"][alone["scheme"] == "proposed"])


def test_the_plant_is_set_and_checked_like_the_file():
    exp = eventmimo.paper().with_values({"plant.model": "rigid_body", "plant.turbulence": 7.7})
    table = exp.run(runs=1).sweep("lmax_sweep")
    assert set(table["plant"]) == {"rigid_body"}
    with pytest.raises(ValueError, match="plant.mass"):
        eventmimo.paper().with_values({"plant.mass": -1.0})
    with pytest.raises(ValueError, match="rigid_body"):
        eventmimo.paper().with_scheme(name="x", precoder="lyapunov_drift", trigger="event", plant="quadcopter")
