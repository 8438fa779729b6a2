//! # mmpipe-report
//!
//! What a run leaves for people to read, kept out of the engine: the host
//! runs pipelines and sweeps and returns reports as data; this crate turns
//! them into tables and charts.
#![deny(missing_docs)]
