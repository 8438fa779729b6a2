//! # mmpipe host
//!
//! Everything between a pipeline file and the operators that run it:
//!
//! * [`loader`] finds plugin libraries and checks their ABI;
//! * [`document`] reads a pipeline file as written, with spans;
//! * [`validate`] checks it against the operators' schemas and resolves it
//!   into a [`graph::Graph`], reporting every problem with its location
//!   ([`diagnostic`]);
//! * [`graph`] plans the run (order, last uses);
//! * [`exec`] runs it on one thread pool shared with the plugins, calling
//!   each operator through the plugin API's host side of the ABI (`call`),
//!   with host-owned buffers ([`data`], recycled through [`pool`]) and
//!   atomic file output ([`atomic`]);
//! * `run` is the entry of every run ([`Runtime::run`]), and [`sweep`]
//!   runs parameter sweeps; what they return ([`outcome`]) is data;
//! * [`modes`] are the ways of running a pipeline many times — a batch of
//!   inputs, a sequence of frames, a calibration over a data set — as
//!   functions an embedding program calls with options and a progress
//!   callback, getting back everything there is to report.
//!
//! The host writes no file of its own: files come from operators, through
//! the `write_file` service. Tables, charts and summaries of what a run
//! returns are the `mmpipe-report` crate's, which also writes a sweep's
//! trials table and charts through a [`sweep::SweepSink`].
#![deny(missing_docs)]

pub mod atomic;
pub mod builder;
mod call;
pub mod catalogue;
pub mod codes;
pub mod data;
pub mod diagnostic;
pub mod document;
pub mod exec;
pub mod given;
pub mod graph;
pub mod loader;
pub mod modes;
pub mod outcome;
pub mod pool;
mod run;
pub mod schema_json;
pub mod sweep;
pub mod validate;

pub use codes::Code;
pub use data::{Data, HostImage};
pub use diagnostic::{Problem, Sources};
pub use exec::{RunError, Runtime};
pub use given::Given;
pub use graph::{Graph, Plan};
pub use loader::{Registry, SearchPath};
pub use outcome::{RunOutput, SweepReport};
pub use pool::{BufferPool, PoolStats};
pub use validate::{load_file, load_text, Checked, LoadOptions};
