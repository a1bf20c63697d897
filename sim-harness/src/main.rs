//! `wtw-sim`: the simulation harness's command line.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "wtw-sim",
    about = "Walk These Ways: simulation, evaluation and numerics checks"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run the adaptation module and body on given histories; one JSON line per case.
    Infer {
        /// Adaptation module: .safetensors, upstream .jit, or a WTWB blob.
        #[arg(long)]
        adaptation: PathBuf,
        /// Body: .safetensors, upstream .jit, or a WTWB blob.
        #[arg(long)]
        body: PathBuf,
        /// JSON file {"cases":[{"name":..,"obs_history":[2100 floats]}]} ("-" for stdin).
        #[arg(long)]
        input: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Cmd::Infer {
            adaptation,
            body,
            input,
        } => infer(&adaptation, &body, &input),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("wtw-sim: {e}");
            ExitCode::FAILURE
        }
    }
}

fn infer(adaptation: &PathBuf, body: &PathBuf, input: &PathBuf) -> Result<(), String> {
    let a = wtw_sim::infer::load_module(adaptation)?;
    let b = wtw_sim::infer::load_module(body)?;
    let text = if input.as_os_str() == "-" {
        std::io::read_to_string(std::io::stdin()).map_err(|e| format!("stdin: {e}"))?
    } else {
        std::fs::read_to_string(input).map_err(|e| format!("{}: {e}", input.display()))?
    };
    for line in wtw_sim::infer::run(&a, &b, &text)? {
        println!("{line}");
    }
    Ok(())
}
