//! libFuzzer entry point of the `pipeline` target; the body is
//! `mmpipe_fuzz_targets::pipeline`, which the test suite also replays.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    mmpipe_fuzz_targets::pipeline(mmpipe_fuzz::registry(), data);
});
