"""eventmimo from Python in a few lines: the paper's Fig. 3a, and a precoder of one's own.

    pip install .                      # from the repository root
    python examples/python/quickstart.py [--runs 50] [--out results/python]

Plots with matplotlib when it is installed; prints the numbers either way.
"""

import argparse
import pathlib

import numpy as np

import eventmimo

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--runs", type=int, default=50, help="realizations per point")
parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("results/python"))
args = parser.parse_args()

# Fig. 3a: the mean deviation eᵀPe against the SNR, proposed scheme and baseline.
results = eventmimo.paper().run(runs=args.runs)
table = results.sweep("snr_sweep")
print("Fig. 3a, mean eᵀPe:")
for scheme in ["proposed", "baseline"]:
    rows = table["scheme"] == scheme
    values = "  ".join(f"{d:6.3f}" for d in table["deviation_mean"][rows])
    print(f"  {scheme:<9} {values}")
for claim in results.claims() or []:
    print(f"  claim {claim['number']}: {claim['verdict']}")

# A precoder of one's own: all power on the strongest channel mode, carrying the prior's
# most uncertain direction. It runs inside the Rust loop on every transmission.
def strongest_mode(H, Sigma, noise_variance, power):
    gains, V = eventmimo.channel_modes(H)
    variances, S = eventmimo.prior_modes(Sigma)
    return np.sqrt(power) * np.outer(V[:, 0], S[:, 0])

print("\nOne realization at 10 dB, the event trigger with each precoder:")
for name, precoder in [("F* (built in)", None), ("strongest mode", strongest_mode)]:
    run = eventmimo.simulate(scheme="proposed", snr_db=10.0, precoder=precoder)
    m = run.metrics
    print(f"  {name:<15} mean eᵀPe {m['mean_deviation']:.4f}  transmissions {m['transmissions']}")

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("\nmatplotlib is not installed: no plot")
else:
    args.out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(5, 3.2))
    for scheme in ["proposed", "baseline"]:
        rows = table["scheme"] == scheme
        ax.errorbar(table["snr_db"][rows], table["deviation_mean"][rows],
                    yerr=table["deviation_ci95"][rows], marker="o", capsize=3, label=scheme)
    ax.set_xlabel("SNR [dB]")
    ax.set_ylabel("mean $e^T P e$")
    ax.legend()
    fig.tight_layout()
    path = args.out / "fig3a.png"
    fig.savefig(path, dpi=150)
    print(f"\nFig. 3a written to {path}")
