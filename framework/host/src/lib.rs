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
//! * [`sweep`] runs parameter sweeps, and [`plot`] charts their trials.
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
pub mod graph;
pub mod loader;
pub mod plot;
pub mod pool;
pub mod schema_json;
pub mod sweep;
pub mod validate;

pub use codes::Code;
pub use data::{Data, HostImage};
pub use diagnostic::{Problem, Sources};
pub use exec::{RunError, RunOutput, Runtime};
pub use graph::{Graph, Plan};
pub use loader::{Registry, SearchPath};
pub use pool::{BufferPool, PoolStats};
pub use validate::{load_file, load_text, Checked, LoadOptions};
