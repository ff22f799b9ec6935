//! The manifest loader (parse, validate, build laws and plants) on arbitrary text.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| coordinator::fuzzing::manifest_parse(data));
