//! Every wire decoder and the coordinator's receive paths on arbitrary bytes.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| coordinator::fuzzing::wire_decode(data));
