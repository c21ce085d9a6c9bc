"""The cost of a Python part inside the Rust engine (issue 26): the paper's experiment with
its F* replaced by a Python precoder, against the built-in F*, on 1 and 2 threads, runs
interleaved. Prints a Markdown table: wall time, calls, the extra cost per call and per
slot, and the 2-thread speed-up.

    pip install .    # from the repository root
    python scripts/python-part-cost.py [--runs 20] [--repeat 3]

The Python precoders: a no-op (F = 0, the floor of a call: argument conversion, the GIL and
the checks of F) and F* in NumPy (examples/python/own_precoder.py).
"""

import argparse
import pathlib
import statistics
import time

import numpy as np

import eventmimo

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--runs", type=int, default=20)
parser.add_argument("--repeat", type=int, default=3)
args = parser.parse_args()

example = pathlib.Path(__file__).resolve().parent.parent / "examples" / "python" / "own_precoder.py"
source = example.read_text()
namespace: dict = {"np": np, "eventmimo": eventmimo}
exec(source[source.index("def water_fill") : source.index("def strongest_mode")], namespace)


def zero(H, Sigma, noise_variance, power):
    return np.zeros((H.shape[1], 8), dtype=complex)


paper = eventmimo.paper().with_values({"runs": args.runs}).to_toml()


def experiment(name, f):
    text = paper.replace('precoder = "lyapunov_drift"', f'precoder = "{name}"')
    exp = eventmimo.Experiment.from_toml(text)
    return exp if f is None else exp.with_precoder(name, f)


cases = [("built-in F*", "lyapunov_drift", None), ("NumPy F*", "numpy_f_star", namespace["numpy_f_star"]), ("no-op", "zero", zero)]
times: dict = {}
calls: dict = {}
slots = 0
for _ in range(args.repeat):
    for threads in [1, 2]:
        for label, name, f in cases:
            exp = experiment(name, f)
            start = time.perf_counter()
            results = exp.run(threads=threads)
            times.setdefault((label, threads), []).append(time.perf_counter() - start)
            n = 0
            for sweep in results.sweeps:
                r = results.realizations(sweep)
                n += int(r["transmissions"][r["scheme"] == "proposed"].sum())
            calls[label] = n
            slots = results.summary["total_slots"]

print(f"{args.runs} realizations a point, {slots} slots a run, median of {args.repeat} interleaved runs\n")
print("| precoder | calls | 1 thread | 2 threads | speed-up | extra per call (1 thread) | extra per slot |")
print("|---|---|---|---|---|---|---|")
base = statistics.median(times[("built-in F*", 1)])
for label, _, _ in cases:
    one, two = (statistics.median(times[(label, t)]) for t in [1, 2])
    extra = (one - base) / calls[label] * 1e6 if label != "built-in F*" else 0.0
    per_slot = (one - base) / slots * 1e9
    print(f"| {label} | {calls[label]} | {one:.2f} s | {two:.2f} s | {one / two:.2f}× | {extra:.1f} µs | {per_slot:.0f} ns |")
