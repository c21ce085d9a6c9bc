"""eventmimo: the simulator of "An Energy-Efficient Event-Based MIMO Communication Scheme
for UAV Formation Control" (Karacora & Sezgin) and its extensions, from Python (SPEC 14).

The Rust core is the single implementation; this package calls it. ::

    import eventmimo
    exp = eventmimo.paper()                      # Sec. IV: Figs. 2-4
    results = exp.run(runs=8)                    # the GIL is released; Ctrl-C stops it
    table = results.sweep("snr_sweep")           # NumPy columns of snr_sweep.csv
    run = eventmimo.simulate(scheme="baseline", precoder=my_precoder)
    frame = results.to_pandas("snr_sweep")       # by (scheme, point); pandas is optional
    H = eventmimo.draw_channel(exp, "snr_sweep", point=0, realization=3, slot=12)
    F, allocation = eventmimo.precode("water_filling", H, Sigma, noise_variance, power)

Experiments, results and realizations pickle (copy.deepcopy, multiprocessing), and two
experiments are equal when their files are.

Bad input raises ValueError naming the field or argument (an unreadable file OSError naming
its path); what the CLI warns of on stderr is an EventmimoWarning, a RuntimeWarning.

Experiment files and every field: the guide, guide/src/experiment-file.md.
"""

from ._eventmimo import (
    EventmimoWarning,
    Experiment,
    Realization,
    Results,
    SimulationError,
    __version__,
    channel_modes,
    draw_channel,
    merge,
    paper,
    precode,
    prior_modes,
    simulate,
    slurm_role,
)

__all__ = [
    "EventmimoWarning",
    "Experiment",
    "Realization",
    "Results",
    "SimulationError",
    "__version__",
    "channel_modes",
    "draw_channel",
    "merge",
    "paper",
    "precode",
    "prior_modes",
    "simulate",
    "slurm_role",
]
