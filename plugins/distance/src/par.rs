//! How the kernels spread work over threads: the plugin API's
//! [`Parallel`] trait, implemented by the host context, [`Serial`] and
//! [`Threads`]. Every kernel fixes its own chunking (a chunk is a strip of
//! columns or a band of rows whose size depends only on the image size), so
//! results never depend on the thread count or on the implementation used.

pub use mmpipe_plugin_api::parallel::{Parallel, Serial, Threads};
