//! Run modes: a pipeline run many times, the ways the `mmpipe` command
//! offers, as functions any program can call.
//!
//! * [`batch`] runs one pipeline over many inputs side by side, each into a
//!   folder of its own (`mmpipe run --input GLOB --output DIR`);
//! * [`frames`] runs it over sequences of images one frame after another,
//!   timing each (`mmpipe run --frames DIR`);
//! * [`calibrate`] runs its sweep on every pair of a data set and picks the
//!   value with the best mean metric (`mmpipe calibrate`).
//!
//! They share one shape, so that a program learns it once: the caller
//! validates what has to be validated first (and shows the diagnostics its
//! own way), then calls the mode's `run` with the runtime, the mode's
//! options, a [`SweepSink`](crate::sweep::SweepSink) where sweeps are run
//! with their writers, and a progress callback taking [`Progress`] events;
//! the mode returns a report holding every per-item result, timing and
//! summary there is to print. The modes print nothing and handle no
//! signals: cancelling is the runtime's `cancel` flag (and, for sequences,
//! a flag to stop between frames), set by whoever catches Ctrl-C.

pub mod batch;
pub mod calibrate;
pub mod frames;
mod progress;

pub use progress::{OnProgress, Progress};
