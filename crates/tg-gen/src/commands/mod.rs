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
