//! `tg-gen`: the tgrasp command line.
fn main() {}
