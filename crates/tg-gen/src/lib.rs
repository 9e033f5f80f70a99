//! tgrasp's generator as a library: the configuration, the process pool, the MCAP
//! shard format and its damage-tolerant reader, and the subcommands of `tg-gen`.

pub mod cli;
pub mod commands;
pub mod config;
pub mod plan;
pub mod pool;
pub mod protocol;
pub mod record;
pub mod scan;
pub mod shard;
pub mod worker;
