//! The `porospline` command line: argument parsing and reporting only; the work is in the library.

mod cli;

fn main() {
    let code = cli::run();
    std::process::exit(code);
}
