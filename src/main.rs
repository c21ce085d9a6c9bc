//! The `eventmimo` command line: parses arguments, calls the library, reports.
//!
//! Exit codes: 0 success, 2 bad input (file, flags, values), 1 a failure during a run.

use clap::{Args, Parser, Subcommand, ValueEnum};
use eventmimo::experiments::{
    Experiment, ExperimentError, ExperimentResults, PAPER_EXPERIMENT, claims, run_experiment,
};
use eventmimo::output::{self, RunSummary, report};
use eventmimo::simulation::{RunMetrics, Scheme, SimConfig, simulate_with_trace};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::fmt::Write as _;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(
    version,
    about = "Event-based MIMO communication for UAV formation control: simulator and paper reproduction"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Reproduce the paper's Section IV (Figs. 2–4) from the embedded experiment
    /// experiments/paper.toml, and compare with the paper's numbers.
    Reproduce(RunOptions),
    /// Run an experiment file (same format as experiments/paper.toml).
    Run {
        /// The experiment file (TOML).
        file: PathBuf,
        #[command(flatten)]
        options: RunOptions,
    },
    /// Validate an experiment file and print the resolved experiment; runs nothing.
    Check {
        /// The experiment file (TOML).
        file: PathBuf,
    },
    /// Run one realization at one operating point of the paper's configuration and print
    /// its metrics.
    Simulate {
        /// Which scheme: the proposed one, the baseline (periodic at the proposed scheme's
        /// interval in the same realization, unless --interval is given), or both.
        #[arg(long, value_enum, default_value_t = SchemeChoice::Both)]
        scheme: SchemeChoice,
        /// SNR = P_max/σ_z² in dB.
        #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
        snr_db: f64,
        /// Event-trigger threshold L_max.
        #[arg(long, default_value_t = 1.0)]
        l_max: f64,
        /// Baseline interval ΔT/Ts in slots (default: the proposed scheme's).
        #[arg(long)]
        interval: Option<f64>,
        /// Seed of the realization's random streams.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

#[derive(Args)]
struct RunOptions {
    /// Output folder.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Realizations per point (default: the experiment's, 50 for the paper).
    #[arg(long)]
    runs: Option<u64>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SchemeChoice {
    Proposed,
    Baseline,
    Both,
}

/// A failure, classified for the exit code.
enum Failure {
    /// Bad input: exit code 2.
    Input(String),
    /// A failure during a run: exit code 1.
    Run(String),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Reproduce(options) => {
            load(PAPER_EXPERIMENT, "the embedded paper experiment").and_then(|e| run(e, &options))
        }
        Command::Run { file, options } => read(&file).and_then(|e| run(e, &options)),
        Command::Check { file } => read(&file).map(|e| check(&e)),
        Command::Simulate {
            scheme,
            snr_db,
            l_max,
            interval,
            seed,
        } => simulate(scheme, snr_db, l_max, interval, seed),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(message)) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
        Err(Failure::Run(message)) => {
            eprintln!("error: {message}");
            ExitCode::from(1)
        }
    }
}

/// Writes to standard output; a closed pipe (`eventmimo … | head`) ends the output quietly,
/// since the results are already on disk.
fn emit(text: &str) {
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
        && e.kind() != std::io::ErrorKind::BrokenPipe
    {
        eprintln!("error: cannot write to standard output: {e}");
    }
}

fn read(path: &Path) -> Result<Experiment, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::Input(format!("cannot read {}: {e}", path.display())))?;
    load(&text, &path.display().to_string())
}

fn load(text: &str, origin: &str) -> Result<Experiment, Failure> {
    Experiment::from_toml(text)
        .map_err(|e: ExperimentError| Failure::Input(format!("{origin}: {e}")))
}

fn check(experiment: &Experiment) {
    let mut out = String::new();
    let _ = writeln!(out, "experiment \"{}\": valid", experiment.name);
    let _ = writeln!(
        out,
        "  seed {}, {} realizations per point, {} slots per realization",
        experiment.seed,
        experiment.runs,
        experiment
            .scenario
            .slots(experiment.model.params().sample_time)
    );
    let _ = writeln!(out, "  link: {:?}", experiment.link);
    let _ = writeln!(out, "  scenario: {:?}", experiment.scenario);
    for s in &experiment.schemes {
        let _ = writeln!(
            out,
            "  scheme \"{}\": {:?}, {:?}",
            s.name, s.trigger, s.precoder
        );
    }
    for s in &experiment.sweeps {
        let _ = writeln!(out, "  sweep \"{}\": {} points", s.name, s.points.len());
        for p in &s.points {
            let _ = writeln!(out, "    SNR {} dB, L_max {}", p.snr_db, p.l_max);
        }
    }
    if let Some(t) = &experiment.trajectory {
        let _ = writeln!(
            out,
            "  trajectory: SNR {} dB, L_max {}, realization {}",
            t.point.snr_db, t.point.l_max, t.realization
        );
    }
    for f in &experiment.figures {
        let _ = writeln!(
            out,
            "  figure \"{}\": {:?} against {:?} of sweep \"{}\"",
            f.name, f.y, f.x, experiment.sweeps[f.sweep].name
        );
    }
    let _ = writeln!(out, "  {} slots in all", experiment.total_slots());
    emit(&out);
}

fn run(mut experiment: Experiment, options: &RunOptions) -> Result<(), Failure> {
    if let Some(runs) = options.runs {
        if runs == 0 {
            return Err(Failure::Input("--runs must be at least 1".into()));
        }
        if experiment.trajectory.is_some_and(|t| t.realization >= runs) {
            return Err(Failure::Input(
                "--runs must exceed the trajectory's realization index".into(),
            ));
        }
        experiment.runs = runs;
    }
    let threads = match options.threads {
        Some(0) => return Err(Failure::Input("--threads must be at least 1".into())),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Failure::Run(format!("cannot start {threads} threads: {e}")))?;

    let realizations: u64 = experiment
        .sweeps
        .iter()
        .map(|s| s.points.len() as u64)
        .sum::<u64>()
        * experiment.runs
        * experiment.schemes.len() as u64;
    let bar = if std::io::stderr().is_terminal() {
        ProgressBar::with_draw_target(Some(realizations), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} realizations ({eta} left)",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    let start = Instant::now();
    let results = pool
        .install(|| run_experiment(&experiment, &|| bar.inc(1)))
        .map_err(|e| Failure::Run(e.to_string()))?;
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();

    let total_slots = results.total_slots();
    let summary = RunSummary {
        version: env!("CARGO_PKG_VERSION").into(),
        experiment: experiment.name.clone(),
        seed: experiment.seed,
        runs: experiment.runs,
        threads,
        total_slots,
        wall_time_s: wall,
        slots_per_second: total_slots as f64 / wall,
        ns_per_slot: wall * 1e9 / total_slots as f64,
    };
    let written = output::write_all(&options.out, &experiment, &results, &summary)
        .map_err(|e| Failure::Run(e.to_string()))?;
    print_summary(&experiment, &results, &summary, &options.out, written.len());
    Ok(())
}

fn print_summary(
    experiment: &Experiment,
    results: &ExperimentResults,
    summary: &RunSummary,
    dir: &Path,
    files: usize,
) {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}: {} realizations per point, seed {}, {} threads: {} slots in {:.3} s ({:.0} ns/slot)",
        experiment.name,
        experiment.runs,
        experiment.seed,
        summary.threads,
        summary.total_slots,
        summary.wall_time_s,
        summary.ns_per_slot
    );
    for sweep in &results.sweeps {
        let _ = writeln!(
            out,
            "\n{:<12} {:>8} {:>7} {:>20} {:>9} {:>16} {:>7}",
            sweep.name, "SNR dB", "L_max", "eᵀPe mean ± CI", "median", "‖u_F‖² mean", "ΔT/Ts"
        );
        for p in &sweep.points {
            for s in &p.schemes {
                let _ = writeln!(
                    out,
                    "{:<12} {:>8.2} {:>7.3} {:>12.4} ± {:<7.4} {:>8.4} {:>16.4} {:>7}",
                    s.scheme,
                    p.point.snr_db,
                    p.point.l_max,
                    s.deviation.mean,
                    s.deviation.ci95.unwrap_or(0.0),
                    s.deviation.median,
                    s.input_power.mean,
                    s.interval_slots().map_or("—".into(), |v| format!("{v:.2}"))
                );
            }
        }
    }
    if let Some(claims) = claims::evaluate(&results.sweeps) {
        let _ = writeln!(out);
        for c in claims {
            let _ = writeln!(
                out,
                "claim {}: {:<21} {}",
                c.number,
                c.verdict.describe(),
                c.statement
            );
        }
    }
    if let Some(c) = report::calibration(&results.sweeps) {
        let _ = writeln!(
            out,
            "calibration: worst ΔT/Ts ratio {:.3} ({:.2} dB), worst eᵀPe ratio {:.3} ({:.2} dB): {}",
            c.interval.0,
            c.interval.1,
            c.deviation.0,
            c.deviation.1,
            if c.within_targets() {
                "within targets"
            } else {
                "OUTSIDE targets"
            }
        );
    }
    let _ = writeln!(out, "\n{files} files in {}", dir.display());
    emit(&out);
}

fn simulate(
    choice: SchemeChoice,
    snr_db: f64,
    l_max: f64,
    interval: Option<f64>,
    seed: u64,
) -> Result<(), Failure> {
    let config = SimConfig::new(
        eventmimo::model::Model::paper(),
        eventmimo::simulation::LinkParams {
            snr_db,
            ..Default::default()
        },
        eventmimo::scenario::Scenario::default(),
    )
    .map_err(|e| Failure::Input(e.to_string()))?;
    let proposed_scheme = Scheme::proposed(l_max);
    proposed_scheme
        .validate()
        .map_err(|e| Failure::Input(e.to_string()))?;
    if let Some(i) = interval {
        Scheme::baseline(i)
            .validate()
            .map_err(|e| Failure::Input(e.to_string()))?;
    }
    let run = |scheme: &Scheme| {
        simulate_with_trace(&config, scheme, seed).map_err(|e| Failure::Run(e.to_string()))
    };
    let mut rows: Vec<(&str, RunMetrics)> = Vec::new();
    let proposed = if choice != SchemeChoice::Baseline || interval.is_none() {
        Some(run(&proposed_scheme)?)
    } else {
        None
    };
    if choice != SchemeChoice::Baseline {
        rows.push(("proposed", proposed.as_ref().expect("ran").metrics));
    }
    if choice != SchemeChoice::Proposed {
        let interval = match interval {
            Some(i) => i,
            None => proposed
                .as_ref()
                .and_then(|p| p.metrics.interval_slots())
                .ok_or_else(|| {
                    Failure::Run(
                        "the proposed scheme never transmitted; give the baseline an --interval"
                            .into(),
                    )
                })?,
        };
        rows.push(("baseline", run(&Scheme::baseline(interval))?.metrics));
    }
    let mut out = String::new();
    let _ = writeln!(out, "SNR {snr_db} dB, L_max {l_max}, seed {seed}");
    let _ = writeln!(
        out,
        "{:<10} {:>8} {:>14} {:>12} {:>10} {:>10} {:>10}",
        "scheme", "slots", "mean eᵀPe", "mean ‖u_F‖²", "sent", "ΔT/Ts", "energy"
    );
    for (name, m) in rows {
        let _ = writeln!(
            out,
            "{name:<10} {:>8} {:>14.6} {:>12.6} {:>10} {:>10} {:>10.4}",
            m.slots,
            m.mean_deviation,
            m.mean_input_power,
            m.transmissions,
            m.interval_slots().map_or("—".into(), |v| format!("{v:.4}")),
            m.energy
        );
    }
    emit(&out);
    Ok(())
}
