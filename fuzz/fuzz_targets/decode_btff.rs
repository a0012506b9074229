//! Audio bytes → decode → resample → BTFF (see biseld_tests::fuzz::decode_btff).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| biseld_tests::fuzz::decode_btff(data));
