//! libFuzzer entry point of the `readers` target; the body is
//! `mmpipe_fuzz_targets::readers`, which the test suite also replays.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    mmpipe_fuzz_targets::readers(mmpipe_fuzz::registry(), data);
});
