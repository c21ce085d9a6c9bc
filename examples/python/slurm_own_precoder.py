"""A Python precoder's experiment on a Slurm cluster: the same script writes the sbatch
files, runs each array task's shard and merges, byte-identical to one `exp.run()`.

    python examples/python/slurm_own_precoder.py OUT [--shards 3] [--runs 8] [--submit]
    python examples/python/slurm_own_precoder.py OUT --plain      # the same on this machine

Without --submit it writes OUT/slurm/*.sbatch and says how to submit them. Every job runs
this script again with the same arguments; `eventmimo.slurm_role()` tells it its part.
"""

import argparse
import pathlib

import numpy as np

import eventmimo

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("out", type=pathlib.Path)
parser.add_argument("--shards", type=int, default=3)
parser.add_argument("--runs", type=int, default=8)
parser.add_argument("--submit", action="store_true")
parser.add_argument("--plain", action="store_true", help="run here, unsharded, into OUT")
args = parser.parse_args()
out = args.out.resolve()


def strongest_mode(H, Sigma, noise_variance, power):
    """All power on the strongest channel mode, carrying the prior's most uncertain direction."""
    gains, V = eventmimo.channel_modes(H)
    variances, S = eventmimo.prior_modes(Sigma)
    return np.sqrt(power) * np.outer(V[:, 0], S[:, 0])


exp = (
    eventmimo.paper()
    .with_values({"runs": args.runs})
    .with_precoder("strongest", strongest_mode, version="1")
    .with_scheme(name="strongest", precoder="strongest", trigger="event")
    .with_scheme(name="strongest_baseline", precoder="water_filling", trigger="periodic", match="strongest")
)

role = eventmimo.slurm_role()
if args.plain:
    exp.run(out=out)
    print(f"ran into {out}")
elif role == "shard":
    print(exp.run(out=out, shard="slurm"))
elif role == "merge":
    eventmimo.merge(out, exp)
    print(f"merged into {out}")
else:
    argv = [str(out), "--shards", str(args.shards), "--runs", str(args.runs)]
    done = exp.slurm(out, shards=args.shards, script=__file__, args=argv, submit=args.submit)
    print("\n".join(done["plan"]))
    if args.submit:
        stage1, stage2, merge = done["jobs"]
        print(f"stage 1 job {stage1}, stage 2 job {stage2}, merge job {merge}")
    else:
        print(f"submit with: {out / 'slurm' / 'submit.sh'}")
