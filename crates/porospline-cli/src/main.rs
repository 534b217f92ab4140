//! The `porospline` command line: argument parsing and reporting only; the work is in the library.

#[cfg(target_os = "linux")]
mod alloc;
mod cli;

#[cfg(target_os = "linux")]
#[global_allocator]
static ALLOCATOR: alloc::HugePages = alloc::HugePages;

fn main() {
    // A closed pipe ends the program quietly, as it does other Unix tools
    // (`porospline tpms list | head -1`), instead of a panic on the next print.
    #[cfg(unix)]
    // SAFETY: called first, before any other thread exists; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // SIGINT, SIGTERM and SIGHUP remove any named temporary file before the process ends
    // (unnamed ones vanish by themselves).
    porospline::io::atomic::remove_temporaries_on_signals();
    let code = cli::run();
    std::process::exit(code);
}
