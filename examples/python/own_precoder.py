"""A precoder of one's own in the paper's whole experiment: F* written in NumPy and a
one-mode precoder, each with a baseline matched to its rate, over the SNR and L_max sweeps,
with the paired verdicts of the report and the paper's figures drawn for every scheme.

    pip install .                      # from the repository root
    python examples/python/own_precoder.py [--runs 50] [--threads 2] [--out results/own_precoder]

The NumPy F* equals the built-in one to 1e-12 (it is the same closed form on the same
decompositions); the one-mode precoder shows what a different design does.
"""

import argparse
import pathlib
import time

import numpy as np

import eventmimo

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--runs", type=int, default=50, help="realizations per point")
parser.add_argument("--threads", type=int, default=None, help="worker threads (default: all cores)")
parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("results/own_precoder"))
args = parser.parse_args()


def water_fill(gains, floors, power):
    """p_i = [nu g_i - f_i]^+ with sum p_i = power, by the active set (SPEC 6)."""
    order = np.argsort(floors / gains)
    for k in range(len(gains), 0, -1):
        active = order[:k]
        nu = (power + floors[active].sum()) / gains[active].sum()
        p = nu * gains[active] - floors[active]
        if np.all(p > 0):
            powers = np.zeros_like(gains)
            powers[active] = p
            return powers
    return np.zeros_like(gains)


def numpy_f_star(H, Sigma, noise_variance, power):
    """The paper's F* (eq. F_opt): F = sum sqrt(p_i) v_i s_i^T, p_i = [nu/pi_i - s2/(lambda_i pi_i^2)]^+."""
    pi2, V = eventmimo.channel_modes(H)  # the channel's modes, as the built-in precoders take them
    lam, S = eventmimo.prior_modes(Sigma)
    r = int(np.sum((pi2 > 64 * np.finfo(float).eps * pi2[0]) & (lam[: len(pi2)] > 0)))
    pi2, V, lam, S = pi2[:r], V[:, :r], lam[:r], S[:, :r]
    p = water_fill(1 / np.sqrt(pi2), noise_variance / (lam * pi2), power)
    return (V * np.sqrt(p)) @ S.T


def strongest_mode(H, Sigma, noise_variance, power):
    """All power on the strongest channel mode, carrying the prior's most uncertain direction."""
    gains, V = eventmimo.channel_modes(H)
    variances, S = eventmimo.prior_modes(Sigma)
    return np.sqrt(power) * np.outer(V[:, 0], S[:, 0])


experiment = (
    eventmimo.paper()
    .with_precoder("numpy_f_star", numpy_f_star, version="1")
    .with_precoder("strongest", strongest_mode, version="1")
    .with_scheme(name="numpy_f_star", precoder="numpy_f_star", trigger="event")
    .with_scheme(name="numpy_baseline", precoder="water_filling", trigger="periodic", match="numpy_f_star")
    .with_scheme(name="strongest", precoder="strongest", trigger="event")
)
start = time.perf_counter()
results = experiment.run(runs=args.runs, threads=args.threads)
wall = time.perf_counter() - start
table = results.sweep("snr_sweep")
summary = results.summary
print(f"{summary['total_slots']} slots in {wall:.2f} s on {summary['threads']} threads")


def column(scheme, name):
    return table[name][table["scheme"] == scheme]


worst = max(
    np.max(np.abs(column("numpy_f_star", c) - column("proposed", c)) / np.max(np.abs(column("proposed", c))))
    for c in ["deviation_mean", "input_power_mean", "interval_slots"]
)
print(f"NumPy F* against the built-in F*: largest relative difference {worst:.2e}")
print("mean deviation e'Pe over the SNR (dB):", "  ".join(f"{s:6.2f}" for s in column("proposed", "snr_db")))
for scheme in ["proposed", "baseline", "numpy_f_star", "numpy_baseline", "strongest"]:
    print(f"  {scheme:<15}", "  ".join(f"{d:6.3f}" for d in column(scheme, "deviation_mean")))
written = results.write(args.out, force=True)
print(f"{len(written)} files in {args.out}, e.g. {args.out / 'fig3a_snr_deviation.png'} and {args.out / 'report.md'}")
assert worst <= 1e-12, "the NumPy F* should equal the built-in one"
