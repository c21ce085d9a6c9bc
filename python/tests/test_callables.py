"""A precoder or trigger written in NumPy runs inside the Rust loop: written as the paper's,
it reproduces the built-in schemes to 1e-12; a broken one is stopped with a clear error."""

import numpy as np
import pytest

import eventmimo


def water_fill(gains: np.ndarray, floors: np.ndarray, power: float) -> np.ndarray:
    """p_i = [nu*g_i - f_i]^+ with sum p_i = power, exactly, by the active set."""
    usable = np.isfinite(floors)
    order = np.argsort(np.where(usable, floors / np.where(usable, gains, 1.0), np.inf))
    powers = np.zeros_like(gains)
    for k in range(int(usable.sum()), 0, -1):
        active = order[:k]
        nu = (power + floors[active].sum()) / gains[active].sum()
        p = nu * gains[active] - floors[active]
        if np.all(p > 0):
            powers[active] = p
            return powers
    return powers


def usable(squared_gains: np.ndarray, n: int) -> np.ndarray:
    """The modes that carry signal: above the eigensolver's rounding level n*eps*pi_1^2."""
    return (squared_gains > 0) & (squared_gains > n * np.finfo(float).eps * squared_gains[0])


def numpy_water_filling(H, Sigma, noise_variance, power):
    """The baseline (Cover & Thomas ch. 9): F = sum sqrt(p_i) v_i e_i^T, p_i = [w - s2/pi_i^2]^+."""
    pi2, V = eventmimo.channel_modes(H)
    floors = np.where(usable(pi2, H.shape[1]), noise_variance / np.where(pi2 > 0, pi2, 1), np.inf)
    p = water_fill(np.ones_like(pi2), floors, power)
    F = np.zeros((H.shape[1], 8), dtype=complex)
    F[:, : len(p)] = V * np.sqrt(p)
    return F


def numpy_f_star(H, Sigma, noise_variance, power):
    """The paper's F* (SPEC 6): F = sum sqrt(p_i) v_i s_i^T, p_i = [nu/pi_i - s2/(lambda_i pi_i^2)]^+."""
    pi2, V = eventmimo.channel_modes(H)
    lam, S = eventmimo.prior_modes(Sigma)
    r = len(pi2)
    ok = usable(pi2, H.shape[1]) & (lam[:r] > 0)
    safe = np.where(ok, pi2, 1.0)
    gains = np.where(ok, 1 / np.sqrt(safe), 0.0)
    floors = np.where(ok, noise_variance / (np.where(ok, lam[:r], 1.0) * safe), np.inf)
    p = water_fill(gains, floors, power)
    return (V * np.sqrt(p)) @ S[:, :r].T


def numpy_water_filling_own_eigh(H, Sigma, noise_variance, power):
    """The baseline on NumPy's own eigenvectors (another phase per mode)."""
    pi2, V = np.linalg.eigh(H.conj().T @ H)
    pi2, V = pi2[::-1][:8], V[:, ::-1][:, :8]
    floors = np.where(usable(pi2, H.shape[1]), noise_variance / np.where(pi2 > 0, pi2, 1), np.inf)
    p = water_fill(np.ones_like(pi2), floors, power)
    F = np.zeros((H.shape[1], 8), dtype=complex)
    F[:, : len(p)] = V * np.sqrt(p)
    return F


def close(a, b, what):
    """Equal to 1e-12 relative to the quantity's scale (its largest magnitude): a state
    component crossing zero has no relative precision of its own."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.max(np.abs(b)) if b.size else 0.0
    worst = np.max(np.abs(a - b)) / scale if scale > 0 else np.max(np.abs(a - b), initial=0.0)
    assert worst <= 1e-12, f"{what}: relative difference {worst:.3g}"


@pytest.mark.parametrize(
    "scheme, precoder, snr_db",
    [
        ("baseline", numpy_water_filling, -4.77),
        ("baseline", numpy_water_filling, 10.0),
        ("baseline", numpy_water_filling, 30.0),
        ("proposed", numpy_f_star, -4.77),
        ("proposed", numpy_f_star, 10.0),
        ("proposed", numpy_f_star, 30.0),
    ],
)
def test_a_numpy_precoder_reproduces_the_built_in_one(scheme, precoder, snr_db):
    for realization in range(3):
        built_in = eventmimo.simulate(scheme=scheme, snr_db=snr_db, realization=realization)
        mine = eventmimo.simulate(
            scheme=scheme, snr_db=snr_db, realization=realization, precoder=precoder
        )
        assert mine.interval == built_in.interval
        a, b = mine.metrics, built_in.metrics
        assert a["transmissions"] == b["transmissions"] and a["slots"] == b["slots"]
        for m in ["mean_deviation", "mean_input_power", "energy"]:
            close(a[m], b[m], m)
        for k in ["leader", "follower", "estimate", "lyapunov", "transmit_power", "expected_lyapunov"]:
            close(mine.trace[k], built_in.trace[k], k)
        assert (mine.trace["transmitted"] == built_in.trace["transmitted"]).all()


@pytest.mark.parametrize("link", [{"channel.csi_error": 0.2}, {"channel.doppler_hz": 1.0, "channel.csi_delay": 1}, {"channel.rician_k": 3.0}])
def test_a_numpy_water_filling_follows_the_built_in_one_on_other_links(link):
    exp = eventmimo.paper().with_values(link)
    built_in = eventmimo.simulate(exp, scheme="baseline", snr_db=10.0)
    mine = eventmimo.simulate(exp, scheme="baseline", snr_db=10.0, precoder=numpy_water_filling)
    for m in ["mean_deviation", "mean_input_power", "energy"]:
        close(mine.metrics[m], built_in.metrics[m], m)
    close(mine.trace["estimate"], built_in.trace["estimate"], "estimate")


def test_other_eigenvector_phases_are_another_valid_precoder():
    # Phase-invariant quantities agree: the power radiated in each slot, Σ p_i x_i²; the
    # noise projections, and so the estimate, differ sample by sample.
    built_in = eventmimo.simulate(scheme="baseline", snr_db=10.0)
    mine = eventmimo.simulate(scheme="baseline", snr_db=10.0, precoder=numpy_water_filling_own_eigh)
    assert (mine.trace["transmitted"] == built_in.trace["transmitted"]).all()
    close(mine.trace["transmit_power"], built_in.trace["transmit_power"], "transmit power")
    assert not np.allclose(mine.trace["estimate"], built_in.trace["estimate"], rtol=1e-9)


def test_the_callable_sees_the_documented_arguments():
    seen = []

    def spy(H, Sigma, noise_variance, power):
        seen.append((H.copy(), Sigma.copy(), noise_variance, power))
        return numpy_water_filling(H, Sigma, noise_variance, power)

    exp = eventmimo.paper().with_values({"link.leader_antennas": 4, "link.follower_antennas": 3})
    run = eventmimo.simulate(exp, scheme="baseline", snr_db=10.0, precoder=spy)
    assert len(seen) == run.metrics["transmissions"] > 0, "one call per transmission"
    H, Sigma, s2, power = seen[0]
    assert H.shape == (3, 4) and H.dtype == np.complex128
    assert Sigma.shape == (8, 8) and np.allclose(Sigma, Sigma.T)
    assert np.all(np.linalg.eigvalsh(Sigma) > -1e-12)
    # sigma^2 = sigma_z^2/2 per real dimension with SNR = P_max/sigma_z^2; power = P_max/q.
    assert s2 == pytest.approx(1.0 / 10 ** (10.0 / 10) / 2, rel=1e-12)
    assert power == pytest.approx(1.0 / 3.0, rel=1e-15)


def test_a_python_trigger_reproduces_the_event_trigger():
    def event(expected_lyapunov, expected_drift, slot):
        return expected_lyapunov > 1.0 and expected_drift >= 0.0

    built_in = eventmimo.simulate(scheme="proposed", snr_db=10.0)
    mine = eventmimo.simulate(scheme="proposed", snr_db=10.0, trigger=event)
    assert mine.metrics == built_in.metrics
    # The values it saw are the trace's.
    seen = []
    eventmimo.simulate(
        scheme="proposed", snr_db=10.0, trigger=lambda l, d, k: seen.append((l, d, k)) or event(l, d, k)
    )
    l, d, k = map(np.array, zip(*seen))
    assert (k == built_in.trace["slot"]).all()
    assert l.tobytes() == built_in.trace["expected_lyapunov"].tobytes()
    assert d.tobytes() == built_in.trace["expected_drift"].tobytes()
    every_fifth = eventmimo.simulate(scheme="proposed", trigger=lambda l, d, k: np.bool_(k % 5 == 0))
    assert every_fifth.metrics["transmissions"] == 100


class Mistake(Exception):
    pass


def over_budget(H, Sigma, s2, power):
    return 1.01 * numpy_water_filling(H, Sigma, s2, power)


def over_budget_by_a_millionth(H, Sigma, s2, power):
    """tr(F^H F) = (1 + 1e-6) P_max/q: far above the check's slack of 1e-9 (the rounding of an
    exact water-fill is a few ulps), far below the 1.01x case (2% more power), which a slack
    of up to 2% would let through."""
    return np.sqrt(1 + 1e-6) * numpy_water_filling(H, Sigma, s2, power)


def wrong_shape(H, Sigma, s2, power):
    return numpy_water_filling(H, Sigma, s2, power)[:, :7]


def not_finite(H, Sigma, s2, power):
    F = numpy_water_filling(H, Sigma, s2, power)
    F[0, 0] = np.nan
    return F


def not_an_array(H, Sigma, s2, power):
    return "F"


def single_precision(H, Sigma, s2, power):
    return numpy_water_filling(H, Sigma, s2, power).astype(np.complex64)


def raises(H, Sigma, s2, power):
    raise Mistake("my bug")


@pytest.mark.parametrize(
    "precoder, error, pattern",
    [
        (over_budget, ValueError, r"precoder, slot \d+: power budget: tr\(FᴴF\) = .* exceeds P_max/q"),
        (over_budget_by_a_millionth, ValueError, r"precoder, slot \d+: power budget: tr\(FᴴF\) = .* exceeds P_max/q"),
        (wrong_shape, ValueError, r"precoder, slot \d+: shape: .*\(8, 7\).*N_L × 8 = 8 × 8"),
        (not_finite, ValueError, r"precoder, slot \d+: finite"),
        (not_an_array, ValueError, r"precoder, slot \d+: type: the precoder returned str"),
        (single_precision, ValueError, r"precoder, slot \d+: type: .* of dtype complex64; F must be complex128"),
        (raises, Mistake, "my bug"),
    ],
)
def test_a_broken_precoder_is_stopped_with_a_clear_error(precoder, error, pattern):
    calls = []

    def counted(*args):
        calls.append(1)
        return precoder(*args)

    with pytest.raises(error, match=pattern) as caught:
        eventmimo.simulate(scheme="baseline", precoder=counted)
    assert len(calls) == 1, "the realization stops at the first violation"
    if error is Mistake:
        assert any("in slot" in note for note in caught.value.__notes__)
    # Nothing is left half-done: the same call with a correct precoder runs.
    eventmimo.simulate(scheme="baseline", precoder=numpy_water_filling)


def test_a_precoder_within_the_budgets_slack_runs():
    """The other side of the budget check: tr(F^H F) = (1 + 1e-10) P_max/q is rounding, within
    the documented slack of 1e-9, and runs to the end (a check without slack would refuse
    an exact water-fill that lands an ulp above the budget)."""

    def scaled(H, Sigma, s2, power):
        return np.sqrt(1 + 1e-10) * numpy_water_filling(H, Sigma, s2, power)

    run = eventmimo.simulate(scheme="baseline", precoder=scaled)
    # Every scheduled transmission went through: the periodic schedule does not depend on F.
    built_in = eventmimo.simulate(scheme="baseline")
    assert run.metrics["transmissions"] == built_in.metrics["transmissions"] > 0


def test_a_broken_trigger_is_stopped_with_a_clear_error():
    with pytest.raises(ValueError, match=r"trigger, slot 0: type: the trigger must return a bool, got int"):
        eventmimo.simulate(trigger=lambda l, d, k: 1)

    def late(l, d, k):
        if k == 7:
            raise Mistake("slot seven")
        return False

    with pytest.raises(Mistake, match="slot seven") as caught:
        eventmimo.simulate(trigger=late)
    assert any("slot 7" in note for note in caught.value.__notes__)
    with pytest.raises(ValueError, match="precoder: must be a callable"):
        eventmimo.simulate(precoder=3)


def test_modes_are_decompositions():
    rng = np.random.default_rng(1)
    H = (rng.standard_normal((5, 6)) + 1j * rng.standard_normal((5, 6))) / np.sqrt(2)
    pi2, V = eventmimo.channel_modes(H)
    assert V.shape == (6, 5) and list(pi2) == sorted(pi2, reverse=True)
    assert np.allclose(H.conj().T @ H @ V, V * pi2, atol=1e-12)
    assert np.allclose(V.conj().T @ V, np.eye(5), atol=1e-12)
    A = rng.standard_normal((8, 8))
    Sigma = A @ A.T
    lam, S = eventmimo.prior_modes(Sigma)
    assert np.allclose(Sigma @ S, S * lam, atol=1e-10) and np.allclose(S.T @ S, np.eye(8), atol=1e-12)
    with pytest.raises(ValueError, match="Sigma: must be 8 × 8"):
        eventmimo.prior_modes(np.eye(3))


def test_spectral_sampling_runs_built_in_precoders_and_refuses_a_python_one():
    """Spectral sampling stands for the channel only for a precoder of the form
    F = V·M: the built-in ones run on it, a NumPy precoder (which may use H in any way) is
    refused with a ValueError naming link.sampling, and so is a link model it cannot stand for."""
    exp = eventmimo.paper().with_values({"link.sampling": "spectral"})
    run = eventmimo.simulate(exp, scheme="proposed", snr_db=10.0)
    dense = eventmimo.simulate(scheme="proposed", snr_db=10.0)
    assert run.metrics["transmissions"] > 0 and run.metrics["slots"] == dense.metrics["slots"]
    with pytest.raises(ValueError, match=r"link\.sampling: .*dense"):
        eventmimo.simulate(exp, scheme="proposed", snr_db=10.0, precoder=numpy_f_star)
    with pytest.raises(ValueError, match=r"link\.sampling: .*rician_k"):
        exp.with_values({"channel.rician_k": 3.0})
    with pytest.raises(ValueError, match="sampling"):
        eventmimo.paper().with_values({"link.sampling": "fast"})
