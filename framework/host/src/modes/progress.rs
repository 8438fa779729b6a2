//! The progress events every run mode reports, one type for all of them so
//! that one progress bar (or log, or UI) serves every mode.

/// What a run mode reports while it works. `T` is the mode's result for
/// one item (an input of a batch, a frame, a pair of a data set).
#[derive(Debug)]
pub enum Progress<'a, T> {
    /// The mode is about to go through `total` items.
    Start {
        /// Items to go through.
        total: usize,
    },
    /// Item `index` (in the mode's order) starts.
    Item {
        /// Position of the item in the mode's order.
        index: usize,
        /// The item's name.
        name: &'a str,
    },
    /// Item `index` is done. Every item that started ends with this event;
    /// items never started (after a cancellation) report nothing.
    Done {
        /// Position of the item in the mode's order.
        index: usize,
        /// What became of it.
        result: &'a T,
    },
}

/// The progress callback of the run modes. It is `Send` because a batch
/// calls it from its worker threads (one call at a time).
pub type OnProgress<'f, T> = dyn FnMut(Progress<'_, T>) + Send + 'f;
