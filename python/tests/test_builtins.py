"""The built-in parts called directly: each precoder's F against the textbook and the
paper's closed forms computed here in NumPy, and draw_channel against the channels the slot
loop hands a precoder and against the CN(0, 1) law of the paper's Rayleigh channel."""

import numpy as np
import pytest

import eventmimo

PRECODERS = ["lyapunov_drift", "water_filling", "widely_linear", "equal_power",
             "water_filling_aligned", "neediest", "sum_trace"]
# The power budget P_max/q of the paper's link, and the noise per real dimension σ_z²/2 at
# SNR = P_max/σ_z² of -5, 0, 10 and 30 dB: from one active stream to all of them.
POWER = 1.0 / 3.0
NOISES = [0.5 / 10 ** (snr / 10) for snr in [-5.0, 0.0, 10.0, 30.0]]
SHAPES = [(8, 8), (4, 6), (6, 3), (2, 8), (10, 12)]


def channel(rng, nf, nl):
    return (rng.standard_normal((nf, nl)) + 1j * rng.standard_normal((nf, nl))) / np.sqrt(2)


def covariance(rng, blocks):
    """A random positive definite Σ: dense, or the UAV's two uncoupled 4 × 4 axes."""
    a = rng.standard_normal((8, 8))
    if blocks:
        a[:4, 4:] = a[4:, :4] = 0.0
    return 0.1 * a @ a.T + 1e-3 * np.eye(8)


def active_set(gains, floors, power):
    """p_i = [ν g_i − f_i]⁺ with Σ p_i = power: the largest set whose powers are positive."""
    order = np.argsort(floors / gains)
    for k in range(len(gains), 0, -1):
        chosen = order[:k]
        nu = (power + floors[chosen].sum()) / gains[chosen].sum()
        p = np.zeros_like(gains)
        p[chosen] = nu * gains[chosen] - floors[chosen]
        if np.all(p[chosen] > 0):
            return p
    raise AssertionError("no active set")


def posterior_trace(Sigma, H, F, noise):
    """tr((Σ⁻¹ + J)⁻¹), J = Re(FᴴHᴴHF)/σ²: what F* minimises (problems opt2-opt4)."""
    J = np.real(F.conj().T @ H.conj().T @ H @ F) / noise
    return np.trace(np.linalg.inv(np.linalg.inv(Sigma) + J))


def near(a, b, scale, what, tol=1e-10):
    worst = np.max(np.abs(np.asarray(a) - np.asarray(b)))
    assert worst <= tol * scale, f"{what}: {worst:.3g} > {tol:g} × {scale:.3g}"


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("noise", NOISES)
def test_water_filling_is_the_textbook_water_filling(shape, noise):
    rng = np.random.default_rng([SHAPES.index(shape), NOISES.index(noise)])
    H, Sigma = channel(rng, *shape), covariance(rng, blocks=True)
    F, allocation = eventmimo.precode("water_filling", H, Sigma, noise, POWER)
    assert F.shape == (shape[1], 8) and F.dtype == np.complex128
    # Cover & Thomas ch. 9 over the r = min(N_F, N_L, 8) strongest modes λ_i = π_i²:
    # p_i = max(0, μ − σ²/λ_i), Σ p_i = P; stream i (state component i) is column i of F.
    r = min(*shape, 8)
    squared = np.linalg.svd(H, compute_uv=False)[:r] ** 2
    p = active_set(np.ones(r), noise / squared, POWER)
    near(np.sum(np.abs(F) ** 2, axis=0)[:r], p, POWER, "column powers", 1e-12)
    near(allocation["powers"][:r], p, POWER, "allocation powers", 1e-12)
    assert np.all(F[:, r:] == 0) and np.all(allocation["powers"][r:] == 0)
    assert allocation["active_streams"] == np.count_nonzero(p)
    near(np.trace(F.conj().T @ F).real, POWER, POWER, "tr(FᴴF) = P", 1e-12)


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("noise", NOISES)
def test_lyapunov_drift_is_the_papers_closed_form(shape, noise):
    rng = np.random.default_rng([SHAPES.index(shape), NOISES.index(noise), 1])
    H, Sigma = channel(rng, *shape), covariance(rng, blocks=False)
    F, allocation = eventmimo.precode("lyapunov_drift", H, Sigma, noise, POWER)
    # F* = Σ_{i≤r} √p_i v_i s_iᵀ with p_i = [ν/π_i − σ²/(λ_i π_i²)]⁺ (eq. F_opt), pairing the
    # i-th strongest channel mode with the prior's i-th largest eigenvalue.
    r = min(*shape, 8)
    _, singular, vh = np.linalg.svd(H)
    pi, V = singular[:r], vh.conj().T[:, :r]
    lam, S = np.linalg.eigh(Sigma)
    lam, S = lam[::-1][:r], S[:, ::-1][:, :r]
    p = active_set(1 / pi, noise / (lam * pi**2), POWER)
    near(allocation["powers"][:r], p, POWER, "powers", 1e-12)
    # Invariant to each mode's phase and each eigenvector's sign, which NumPy picks its own
    # way: FFᴴ = V diag(p) Vᴴ, FᴴF = S diag(p) Sᵀ and J = S diag(p π²/σ²) Sᵀ.
    near(F @ F.conj().T, (V * p) @ V.conj().T, POWER, "F Fᴴ")
    near(F.conj().T @ F, (S * p) @ S.T, POWER, "Fᴴ F")
    J = (S * (p * pi**2 / noise)) @ S.T
    near(allocation["information"], J, np.max(np.abs(J)), "information")
    direct = np.real(F.conj().T @ H.conj().T @ H @ F) / noise
    near(direct, J, np.max(np.abs(J)), "Re(FᴴHᴴHF)/σ²")


def test_every_precoder_keeps_the_budget_and_f_star_beats_the_others_it_should():
    rng = np.random.default_rng(2020)
    for draw in range(20):
        shape = SHAPES[draw % len(SHAPES)]
        H, Sigma = channel(rng, *shape), covariance(rng, blocks=draw % 2 == 0)
        noise = NOISES[draw % len(NOISES)]
        trace = {}
        for name in PRECODERS:
            F, allocation = eventmimo.precode(name, H, Sigma, noise, POWER)
            spent = np.trace(F.conj().T @ F).real
            assert spent <= POWER * (1 + 1e-12), (name, spent)
            # The information the filter receives is that of F through H.
            direct = np.real(F.conj().T @ H.conj().T @ H @ F) / noise
            near(allocation["information"], direct, max(np.max(np.abs(direct)), 1.0), name)
            trace[name] = posterior_trace(Sigma, H, F, noise)
        # F* minimises the posterior trace over the aligned and the capacity precoders; the
        # widely linear one, optimal over every complex F, is never worse than F*.
        best = trace["lyapunov_drift"]
        for other in ["water_filling", "equal_power", "water_filling_aligned"]:
            assert best <= trace[other] * (1 + 1e-12), (draw, other, trace)
        assert trace["widely_linear"] <= best * (1 + 1e-12), (draw, trace)
        assert trace["neediest"] == best, "one follower's neediest is F*"


def test_precode_gives_the_slot_loop_its_own_precoder():
    """A Python precoder that calls precode() runs the scheme the built-in one runs."""
    for scheme, name in [("proposed", "lyapunov_drift"), ("baseline", "water_filling")]:
        built_in = eventmimo.simulate(scheme=scheme, snr_db=10.0)
        mine = eventmimo.simulate(
            scheme=scheme, snr_db=10.0,
            precoder=lambda H, Sigma, s2, P: eventmimo.precode(name, H, Sigma, s2, P)[0],
        )
        assert mine.metrics["transmissions"] == built_in.metrics["transmissions"]
        for m in ["mean_deviation", "mean_input_power", "energy"]:
            near(mine.metrics[m], built_in.metrics[m], abs(built_in.metrics[m]), m, 1e-12)


@pytest.mark.parametrize(
    "args, pattern",
    [
        (("strongest", None, None, 0.1, 1.0), r"name: .*lyapunov_drift, water_filling"),
        (("water_filling", np.ones(8), None, 0.1, 1.0), r"H: must be a 2-D array"),
        (("water_filling", [["a", "b"]], None, 0.1, 1.0), r"H: must hold numbers"),
        (("water_filling", np.full((2, 2), np.nan), None, 0.1, 1.0), r"H: every entry must be finite"),
        (("water_filling", np.zeros((0, 8)), None, 0.1, 1.0), r"H: must be N_F × N_L"),
        (("water_filling", None, np.eye(7), 0.1, 1.0), r"Sigma: must be 8 × 8"),
        (("water_filling", None, np.eye(8) * 1j, 0.1, 1.0), r"Sigma: must hold real numbers"),
        (("water_filling", None, np.eye(8) + np.triu(np.ones((8, 8)), 1), 0.1, 1.0), r"Sigma: must be symmetric"),
        (("water_filling", None, np.diag([1.0] * 7 + [-1.0]), 0.1, 1.0), r"Sigma: must be positive semidefinite"),
        (("water_filling", None, np.full((8, 8), np.inf), 0.1, 1.0), r"Sigma: every entry must be finite"),
        (("water_filling", None, None, 0.0, 1.0), r"noise_variance: must be a finite number > 0"),
        (("water_filling", None, None, np.nan, 1.0), r"noise_variance"),
        (("water_filling", None, None, 0.1, -1.0), r"power: must be a finite number > 0"),
        (("water_filling", None, None, 0.1, np.inf), r"power"),
    ],
)
def test_precode_names_the_argument_that_is_wrong(args, pattern):
    rng = np.random.default_rng(1)
    name, H, Sigma, noise, power = args
    H = channel(rng, 8, 8) if H is None else H
    Sigma = covariance(rng, blocks=True) if Sigma is None else Sigma
    with pytest.raises(ValueError, match=pattern):
        eventmimo.precode(name, H, Sigma, noise, power)


def recording(seen):
    """A precoder that records the H the loop gives it and sends F*."""
    def precoder(H, Sigma, noise, power):
        seen.append(H.copy())
        return eventmimo.precode("lyapunov_drift", H, Sigma, noise, power)[0]
    return precoder


@pytest.mark.parametrize("sweep, point", [("snr_sweep", 3), ("lmax_sweep", 2), (1, 1)])
def test_draw_channel_is_the_channel_the_loop_hands_the_precoder(sweep, point):
    exp = eventmimo.paper().with_values({"scenario.horizon": 10.0})
    index = sweep if isinstance(sweep, int) else exp.sweeps.index(sweep)
    spec = [("snr_sweep", [-4.771212547196624, 0.0, 3.010299956639812, 10.0, 18.239087409443187,
                           22.218487496163564, 30.0], [1.0]),
            ("lmax_sweep", [15.0], [0.32, 0.78, 1.45, 2.7, 4.2, 6.7])][index]
    snr_db, l_max = [(s, l) for s in spec[1] for l in spec[2]][point]
    # The guide: point p of sweep s runs on the streams keyed by (seed, s·2³² + p, r).
    seen = []
    run = eventmimo.simulate(exp, scheme="proposed", snr_db=snr_db, l_max=l_max, realization=5,
                             point_key=(index << 32) + point, precoder=recording(seen))
    sent = np.flatnonzero(run.trace["transmitted"])
    assert len(sent) == len(seen) >= 3
    for slot, H in zip(sent, seen):
        drawn = eventmimo.draw_channel(exp, sweep, point=point, realization=5, slot=int(slot))
        assert drawn.dtype == np.complex128 and drawn.tobytes() == H.tobytes(), slot


def test_with_outdated_csi_it_is_the_channel_d_slots_after_the_estimate():
    """The leader precodes for its estimate of slot k, the process's slot k; the transmission
    goes through slot k + d, which draw_channel(slot=k) returns."""
    delay = 2
    exp = eventmimo.paper().with_values(
        {"scenario.horizon": 10.0, "channel.doppler_hz": 0.5, "channel.csi_delay": delay}
    )
    seen = []
    run = eventmimo.simulate(
        exp, scheme="proposed", snr_db=0.0, realization=1, point_key=1, precoder=recording(seen)
    )
    sent = np.flatnonzero(run.trace["transmitted"])
    checked = 0
    for slot, H in zip(sent, seen):
        if slot >= delay:
            drawn = eventmimo.draw_channel(exp, "snr_sweep", 1, realization=1, slot=int(slot) - delay)
            assert drawn.tobytes() == H.tobytes(), slot
            checked += 1
    assert checked >= 3


def test_draw_channel_is_deterministic_and_cn01_over_realizations():
    exp = eventmimo.paper()
    first = eventmimo.draw_channel(exp, "snr_sweep", point=0, realization=0, slot=7)
    assert first.shape == (8, 8)
    assert eventmimo.draw_channel(exp, "snr_sweep", point=0, realization=0, slot=7).tobytes() == first.tobytes()
    n = 2000
    h = np.array([eventmimo.draw_channel(exp, "snr_sweep", 0, realization=r, slot=7) for r in range(n)])
    assert len({x.tobytes() for x in h}) == n, "every realization its own channel"
    # CN(0, 1): each entry's real and imaginary parts N(0, 1/2), independent. Over the n
    # realizations of all 64 entries, each statistic within 4 standard errors.
    z = h.reshape(-1)
    m = z.size
    assert abs(z.real.mean()) <= 4 * np.sqrt(0.5 / m)
    assert abs(z.imag.mean()) <= 4 * np.sqrt(0.5 / m)
    # E|h|² = 1 (Var |h|² = 1), E[h²] = 0 (circular: Var Re h² = Var Im h² = 1/2 · 2 = 1).
    assert abs(np.mean(np.abs(z) ** 2) - 1) <= 4 / np.sqrt(m)
    assert abs(np.mean(z**2).real) <= 4 / np.sqrt(m) and abs(np.mean(z**2).imag) <= 4 / np.sqrt(m)
    # Each entry's own variance over the realizations: 1 within 4 standard errors.
    per_entry = np.mean(np.abs(h) ** 2, axis=0)
    assert np.all(np.abs(per_entry - 1) <= 4 / np.sqrt(n))


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        ({"sweep": "nope"}, r"sweep: no sweep is named \"nope\" \(known: snr_sweep, lmax_sweep\)"),
        ({"sweep": 2}, r"sweep: the experiment has 2 sweep"),
        ({"sweep": 1.5}, r"sweep: must be a sweep's name, its index or None"),
        ({"sweep": -1}, r"sweep: must be a whole number"),
        ({"sweep": "snr_sweep", "point": 7}, r"point: sweep \"snr_sweep\" has 7 point"),
        ({"point": 1}, r"point: sweep \"trajectory\" has 1 point"),
        ({"slot": 500}, r"slot: a realization at this point has 500 slot"),
        ({"slot": -1}, r"slot: must be a whole number"),
        ({"realization": -1}, r"realization: must be a whole number"),
    ],
)
def test_draw_channel_names_the_argument_out_of_range(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        eventmimo.draw_channel(eventmimo.paper(), **kwargs)


def test_draw_channel_refuses_what_draws_no_single_matrix():
    spectral = eventmimo.paper().with_values({"link.sampling": "spectral"})
    with pytest.raises(ValueError, match="link.sampling"):
        eventmimo.draw_channel(spectral)
    from conftest import ROOT

    formation = eventmimo.Experiment.from_file(ROOT / "experiments" / "formation.toml")
    with pytest.raises(ValueError, match="formation: the experiment flies 2 followers"):
        eventmimo.draw_channel(formation, "followers", point=1)
