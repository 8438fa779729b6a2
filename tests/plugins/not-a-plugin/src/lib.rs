//! An ordinary shared library in a plugin folder: no entry symbol, so the
//! host skips it with a note.

/// Some unrelated export.
#[unsafe(no_mangle)]
pub extern "C" fn unrelated_function() -> i32 {
    42
}
