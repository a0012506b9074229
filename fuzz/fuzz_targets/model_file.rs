//! Model-file bytes → parse → build → forward (see biseld_tests::fuzz::model_file).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| biseld_tests::fuzz::model_file(data));
