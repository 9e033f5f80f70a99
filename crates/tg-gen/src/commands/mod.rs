//! The subcommands' implementations.

pub mod bench;
pub mod best;
pub mod export;
pub mod generate;
pub mod grasp;
pub mod hand;
pub mod inspect;
pub mod merge;
pub mod mesh;
pub mod metrics;
pub mod objects;

pub use hand::load_hand;

/// Writes `text` to stdout; a closed pipe (`| head`) ends the output quietly
/// instead of panicking the way `println!` does.
pub fn emit(text: &str) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::anyhow!("cannot write the output: {e}"))
        }
        _ => Ok(()),
    }
}

/// `println!` through [`emit`]: use inside functions returning `anyhow::Result`.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::commands::emit(&format!("{}\n", format_args!($($arg)*)))?
    };
}

use crate::cli::{Cli, Command};

/// Runs the parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Mesh(args) => mesh::run(&args),
        Command::Objects(args) => objects::run(&args),
        Command::Hand(args) => hand::run(&args),
        Command::Grasp(args) => grasp::run(&args),
        Command::Generate(args) => generate::run(&args),
        Command::Worker(args) => crate::worker::run(&args.run, args.threads),
        Command::Merge(args) => merge::run(&args),
        Command::Inspect(args) => inspect::run(&args),
        Command::Best(args) => best::run(&args),
        Command::Export(args) => export::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Metrics(args) => metrics::run(&args),
    }
}
