//! Compiles the record schemas with protox (no `protoc` binary needed) and keeps the
//! binary FileDescriptorSet, which every shard embeds as its MCAP schema.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let proto = "proto/tgrasp/v1/records.proto";
    println!("cargo:rerun-if-changed={proto}");
    let mut fds = protox::compile([proto], ["proto"])?;
    // The comments live in the .proto; every shard embeds the schema several times.
    for f in &mut fds.file {
        f.source_code_info = None;
    }
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(out.join("records.fds"), prost::Message::encode_to_vec(&fds))?;
    prost_build::Config::new().compile_fds(fds)?;
    Ok(())
}
