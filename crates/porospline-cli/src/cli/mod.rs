//! Subcommands of the `porospline` binary.

mod args;
mod check;
mod generate;
mod plot;
mod render;
mod tbss_cmd;
mod tdf_cmd;
mod tpms_cmd;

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
    /// Generate a scaffold (with no arguments: the embedded default design).
    Generate(Box<generate::GenerateArgs>),
    /// Check that a mesh (STL, PLY, OBJ, 3MF) is closed, manifold and outward oriented.
    Check(check::CheckArgs),
    /// Build, modify and inspect threshold distribution fields (TDF files).
    Tdf {
        #[command(subcommand)]
        command: Box<tdf_cmd::TdfCommand>,
    },
    /// A PNG preview of a mesh (front faces blue-grey, back faces red).
    Render(render::RenderArgs),
    /// TPMS types, valid ranges and porosity curves.
    Tpms {
        #[command(subcommand)]
        command: tpms_cmd::TpmsCommand,
    },
    /// Inspect, evaluate and export trivariate B-spline solids.
    Tbss {
        #[command(subcommand)]
        command: tbss_cmd::TbssCommand,
    },
}

/// Runs the command line and returns the process exit status: 0 on success, 1 when `check`
/// finds a defective mesh or `generate --keep-invalid` kept one, 2 on bad input or a refused
/// run.
pub fn run() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Generate(args) => generate::run(*args),
        Command::Check(args) => check::run(args),
        Command::Render(args) => render::run(args).map(|_| true),
        Command::Tdf { command } => tdf_cmd::run(*command).map(|_| true),
        Command::Tbss { command } => tbss_cmd::run(command).map(|_| true),
        Command::Tpms { command } => tpms_cmd::run(command).map(|_| true),
    };
    match result {
        Ok(true) => 0,
        Ok(false) => 1,
        Err(e) => {
            eprintln!("error: {e:#}");
            2
        }
    }
}
