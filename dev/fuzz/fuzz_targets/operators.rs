//! libFuzzer entry point of the `operators` target; the body is
//! `mmpipe_fuzz_targets::operators`, which the test suite also replays.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    mmpipe_fuzz_targets::operators(mmpipe_fuzz::registry(), data);
});
