//! The integration tests: one binary, driving the `mmpipe` command the way a
//! user does, with the plugins loaded from shared libraries.
//!
//! Tests that need `../shared` (oracle fixtures, real data) say loudly when
//! it is missing and pass without checking; every other test always runs.

mod support;

mod boundaries;
mod cli;
mod diagnostics;
mod evaluate;
mod fixtures;
mod frames;
mod guide;
mod hostile;
mod landmap;
mod limits;
mod newcomer;
mod pipelines;
mod planning;
mod plugins;
mod regression;
mod sweeps;
