//! # mmpipe-evaluate
//!
//! Every planner on folders of benchmark maps, as a library: the run mode
//! behind `mmpipe evaluate`, callable by any program that embeds the host.
#![deny(missing_docs)]
