//! The subcommands' implementations.

mod grasp;
mod hand;
mod mesh;
pub(crate) mod metrics;
mod objects;

use crate::cli::{Cli, Command};

/// Runs the parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Mesh(args) => mesh::run(&args),
        Command::Objects(args) => objects::run(&args),
        Command::Hand(args) => hand::run(&args),
        Command::Grasp(args) => grasp::run(&args),
        Command::Metrics(args) => metrics::run(&args),
    }
}
