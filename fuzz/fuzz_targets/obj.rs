#![no_main]
//! Fuzzes the OBJ parser: no input may panic, and every accepted soup is valid.

mod common;

use libfuzzer_sys::fuzz_target;
use tg_core::mesh::Format;

fuzz_target!(|data: &[u8]| common::check(Format::Obj, data));
