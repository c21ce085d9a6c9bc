//! The `eventmimo` command line: parses arguments and calls the library.

use clap::{Parser, Subcommand};
use eventmimo::simulation::{RunMetrics, Scheme, SimConfig, simulate};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    version,
    about = "Event-based MIMO communication for UAV formation control"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one realization of the proposed scheme and of the baseline at the same average
    /// interval, and print their metrics.
    Simulate {
        /// SNR = P_max/σ_z² in dB.
        #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
        snr_db: f64,
        /// Event-trigger threshold L_max.
        #[arg(long, default_value_t = 1.0)]
        l_max: f64,
        /// Seed of the realization's random streams.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Simulate {
            snr_db,
            l_max,
            seed,
        } => match run_pair(snr_db, l_max, seed) {
            Ok(()) => ExitCode::SUCCESS,
            Err(message) => {
                eprintln!("error: {message}");
                ExitCode::FAILURE
            }
        },
    }
}

fn run_pair(snr_db: f64, l_max: f64, seed: u64) -> Result<(), String> {
    let config = SimConfig::paper(snr_db);
    let proposed = simulate(&config, &Scheme::proposed(l_max), seed).map_err(|e| e.to_string())?;
    let interval = proposed
        .metrics
        .interval_slots()
        .ok_or("the proposed scheme never transmitted; the baseline needs its interval")?;
    let baseline =
        simulate(&config, &Scheme::baseline(interval), seed).map_err(|e| e.to_string())?;
    println!("SNR {snr_db} dB, L_max {l_max}, seed {seed}");
    println!(
        "{:<10} {:>8} {:>14} {:>12} {:>10} {:>10}",
        "scheme", "slots", "mean eᵀPe", "mean ‖u_F‖²", "sent", "ΔT/Ts"
    );
    print_row("proposed", &proposed.metrics);
    print_row("baseline", &baseline.metrics);
    Ok(())
}

fn print_row(name: &str, m: &RunMetrics) {
    println!(
        "{name:<10} {:>8} {:>14.6} {:>12.6} {:>10} {:>10.4}",
        m.slots,
        m.mean_deviation,
        m.mean_input_power,
        m.transmissions,
        m.interval_slots().unwrap_or(f64::NAN)
    );
}
