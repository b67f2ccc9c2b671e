#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| hil::fuzzing::suspd_config(data));
