//! The `recoat` command line: parses the arguments, then hands them to [`recoat::cli`]; prints
//! the error, if any, and picks the exit status.

use clap::Parser;
use recoat::cli::{Cli, Interrupted};
use std::process::ExitCode;

#[global_allocator]
static ALLOCATOR: recoat::hugepages::HugePageAllocator = recoat::hugepages::HugePageAllocator;

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Rust ignores SIGPIPE, so a closed pipe (`recoat inspect --json | head`) made `println!`
    // panic; with the default back, the process ends quietly, as any Unix tool does.
    // SAFETY: no other thread exists yet; SIG_DFL is a valid disposition for SIGPIPE.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    recoat::interrupt::install();
    if std::env::var_os("BURN_DEVICE").is_none() {
        // Burn puts some state (a loaded optimiser's) on its default device, which is the GPU
        // whenever wgpu is compiled in: pin it to the CPU unless asked otherwise.
        // SAFETY: no other thread exists yet.
        unsafe { std::env::set_var("BURN_DEVICE", "flex") };
    }
    match recoat::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Each error says only its own part, so the chain holds every cause once; a message
            // that lists several problems on lines of its own is printed on one line too.
            eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
            if e.is::<Interrupted>() {
                let signal = recoat::interrupt::signal();
                ExitCode::from(
                    signal.map_or(recoat::interrupt::EXIT_INTERRUPTED, |s| s.exit_status()),
                )
            } else {
                ExitCode::FAILURE
            }
        }
    }
}
