"""The tables as pandas DataFrames and an xarray Dataset: the NumPy columns' values bit for
bit, indexed by what each row is; both libraries optional, each missing one an ImportError
naming it."""

import sys
import tomllib

import numpy as np
import pytest

import eventmimo

from conftest import ROOT

PAPER = tomllib.loads((ROOT / "experiments" / "paper.toml").read_text())
SNR_DB = PAPER["sweep"][0]["snr_db"]
STATES = ["sx", "vx", "theta", "theta_rate", "sy", "vy", "phi", "phi_rate"]


@pytest.fixture(scope="module")
def pd():
    """pandas, where installed: the tests of the frames themselves need it."""
    return pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def small():
    return eventmimo.paper().with_values({"runs": 3, "scenario.horizon": 5.0}).run()


@pytest.fixture(scope="module")
def formation():
    """The formation experiment over 1 and 3 followers: rows per follower too."""
    source = (ROOT / "experiments" / "formation.toml").read_text()
    small = source.replace("values = [1, 2, 4, 8]", "values = [1, 3]")
    exp = eventmimo.Experiment.from_toml(small).with_values({"runs": 2, "scenario.horizon": 3.0})
    return exp.run()


def same_bits(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype, what
    assert a.tobytes() == b.tobytes(), what


def test_a_sweep_frame_is_its_columns_indexed_by_scheme_and_point(small, pd):
    table = small.sweep("snr_sweep")
    frame = small.to_pandas("snr_sweep")
    assert list(frame.index.names) == ["scheme", "point"]
    assert list(frame.columns) == [c for c in table if c != "scheme"]
    for column in frame.columns:
        same_bits(frame[column].to_numpy(), table[column], column)
    assert "point" not in table, "the CSV's columns stay the CSV's"
    same_bits(frame.index.get_level_values("scheme").to_numpy().astype(str), table["scheme"], "scheme")
    # The paper's table lists per point its two schemes: point p is the file's p-th SNR.
    points = frame.index.get_level_values("point").to_numpy()
    assert points.tolist() == np.repeat(np.arange(len(SNR_DB)), 2).tolist()
    assert table["snr_db"].tolist() == [SNR_DB[p] for p in points]
    assert frame.index.is_unique
    assert frame.loc[("baseline", 3), "snr_db"] == 10.0


def test_the_index_is_what_one_names(small, pd):
    table = small.sweep("lmax_sweep")
    plain = small.to_pandas("lmax_sweep", index=None)
    assert isinstance(plain.index, pd.RangeIndex) and len(plain) == len(table["scheme"])
    assert list(plain.columns)[:2] == ["scheme", "point"]
    same_bits(plain["deviation_mean"].to_numpy(), table["deviation_mean"], "deviation_mean")
    by_lmax = small.to_pandas("lmax_sweep", index="l_max")
    assert list(by_lmax.index.names) == ["l_max"]
    same_bits(by_lmax.index.to_numpy(), table["l_max"], "l_max")
    nested = small.to_pandas("lmax_sweep", index=["l_max", "scheme"])
    assert list(nested.index.names) == ["l_max", "scheme"]
    for bad in [("scheme", "nope"), "nope", ("scheme", "scheme"), 3]:
        with pytest.raises(ValueError, match="index"):
            small.to_pandas("lmax_sweep", index=bad)
    with pytest.raises(ValueError, match="sweep"):
        small.to_pandas("no_such_sweep")


def test_a_formations_frame_has_a_row_per_follower(formation, pd):
    table = formation.sweep("followers")
    frame = formation.to_pandas("followers")
    assert list(frame.index.names) == ["scheme", "point", "follower"]
    assert frame.index.is_unique
    same_bits(frame["deviation_mean"].to_numpy(), table["deviation_mean"], "deviation_mean")
    # Point 1 flies three followers: per scheme its rows mean, worst, 1, 2, 3.
    rows = frame.xs(1, level="point").xs("neediest", level="scheme")
    assert rows.index.tolist() == ["mean", "worst", "1", "2", "3"]
    assert (rows["followers"] == 3.0).all()


def test_pandas_is_optional_and_its_absence_is_named(small, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    for call in [
        lambda: small.to_pandas("snr_sweep"),
        small.trajectory_to_pandas,
        lambda: eventmimo.simulate(scheme="baseline").to_pandas(),
    ]:
        with pytest.raises(ImportError, match="needs pandas.*pip install pandas"):
            call()
    assert small.sweep("snr_sweep")["runs"].tolist()[0] == 3, "sweep needs no pandas"


def test_a_sweep_dataset_has_dims_scheme_and_point(small, pd):
    xr = pytest.importorskip("xarray")
    table = small.sweep("snr_sweep")
    ds = small.to_xarray("snr_sweep")
    assert isinstance(ds, xr.Dataset)
    assert dict(ds.sizes) == {"scheme": 2, "point": len(SNR_DB)}
    assert ds.scheme.values.tolist() == ["proposed", "baseline"], "the experiment's order"
    same_bits(ds.snr_db.values, np.array(SNR_DB), "snr_db along point")
    assert ds.snr_db.dims == ("point",)
    for r, (scheme, snr) in enumerate(zip(table["scheme"], table["snr_db"])):
        p = SNR_DB.index(snr)
        for column in ["deviation_mean", "deviation_ci95", "interval_slots", "transmissions"]:
            got = ds[column].sel(scheme=scheme, point=p).values
            same_bits(got, table[column][r], (column, r))


def test_a_formations_dataset_has_a_follower_dim(formation, pd):
    pytest.importorskip("xarray")
    table = formation.sweep("followers")
    ds = formation.to_xarray("followers")
    assert ds.deviation_mean.dims == ("scheme", "point", "follower")
    assert ds.follower.values.tolist() == ["mean", "worst", "1", "2", "3"]
    # One follower at point 0: the table has no rows for followers 2 and 3 there.
    assert np.isnan(ds.deviation_mean.sel(scheme="neediest", point=0, follower="3").item())
    rows = np.flatnonzero(table["followers"] == 3.0)
    for r in rows:
        got = ds.deviation_mean.sel(scheme=table["scheme"][r], point=1, follower=table["follower"][r])
        same_bits(got.values, table["deviation_mean"][r], r)


def test_xarray_is_optional_and_its_absence_is_named(small, monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ImportError, match="needs xarray.*pip install xarray"):
        small.to_xarray("snr_sweep")


def test_the_trajectory_frame_is_indexed_by_scheme_and_slot(small, pd):
    columns = small.trajectory()
    frame = small.trajectory_to_pandas()
    assert list(frame.index.names) == ["scheme", "slot"]
    for column in frame.columns:
        same_bits(frame[column].to_numpy(), columns[column], column)
    same_bits(frame.index.get_level_values("slot").to_numpy(), columns["slot"], "slot")
    assert frame.loc[("proposed", 10), "time_s"] == pytest.approx(1.0)
    assert isinstance(small.trajectory_to_pandas(index=None).index, pd.RangeIndex)
    untraced = eventmimo.Experiment.from_toml(
        'name = "x"\nruns = 2\n[[scheme]]\nname = "a"\ntrigger = "event"\n'
        'precoder = "lyapunov_drift"\n[[sweep]]\nname = "s"\nsnr_db = 10.0\nl_max = 1.0\n'
    ).run()
    assert untraced.trajectory_to_pandas() is None


def test_a_realizations_frame_is_its_trace_by_slot(pd):
    run = eventmimo.simulate(scheme="proposed", snr_db=10.0)
    frame = run.to_pandas()
    assert frame.index.name == "slot"
    same_bits(frame.index.to_numpy(), run.trace["slot"], "slot")
    for key, values in run.trace.items():
        if key == "slot":
            continue
        if values.ndim == 2:
            # The paper's state order: s_x, v_x, θ, θ̇, s_y, v_y, φ, φ̇.
            for i, state in enumerate(STATES):
                same_bits(frame[f"{key}_{state}"].to_numpy(), values[:, i], (key, state))
        else:
            same_bits(frame[key].to_numpy(), values, key)
    assert len(frame.columns) == 3 * 8 + 8
    with pytest.raises(ValueError, match="trace"):
        eventmimo.simulate(scheme="proposed", trace=False).to_pandas()


def test_a_formations_realization_frame_has_every_followers_states(pd):
    exp = eventmimo.Experiment.from_file(ROOT / "experiments" / "formation.toml").with_values(
        {"formation.count": 3, "scenario.horizon": 3.0}
    )
    run = eventmimo.simulate(exp, scheme="neediest")
    frame = run.to_pandas()
    followers = run.trace["followers"]
    assert followers.shape[0] == 3
    for f in range(3):
        for i, state in enumerate(STATES):
            same_bits(frame[f"follower_{f + 1}_{state}"].to_numpy(), followers[f, :, i], (f, state))
