//! Subcommands of the `porospline` binary.

mod tbss_cmd;

use clap::{Parser, Subcommand};

/// Heterogeneous porous scaffolds: TPMS solids in the parameter cube of a trivariate B-spline
/// solid, graded by a threshold distribution field (Hu & Lin 2019).
#[derive(Debug, Parser)]
#[command(name = "porospline", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Inspect, evaluate and export trivariate B-spline solids.
    Tbss {
        #[command(subcommand)]
        command: tbss_cmd::TbssCommand,
    },
}

/// Runs the command line and returns the process exit status: 0 on success, 2 on bad input.
pub fn run() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Tbss { command } => tbss_cmd::run(command),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e:#}");
            2
        }
    }
}
