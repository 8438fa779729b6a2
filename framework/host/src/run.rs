//! Running a validated graph: the entry point of every run, plain or swept.
//!
//! [`Runtime::run`] checks the plan, creates the output folders (before any
//! operator runs, so a run never fails half-way for want of a folder), and
//! runs the graph in one part, or hands it to [`crate::sweep`] when it has a
//! sweep. It lives apart from the scheduler ([`crate::exec`]) because it
//! sits above both the scheduler and the sweep, which itself drives the
//! scheduler.
//!
//! The host writes only what operators write through the `write_file`
//! service. A sweep's trials come back as a [`SweepReport`] in the
//! [`RunOutput`]; a caller that wants them on disk passes a [`SweepSink`]
//! to [`Runtime::run_with`], which receives the report when the trials are
//! done, before the writers run on the best trial (`mmpipe-report`'s sink
//! writes the trials table and charts there).
//!
//! [`SweepReport`]: crate::outcome::SweepReport

use crate::exec::{Job, RunError, Runtime};
use crate::given::Given;
use crate::graph::{Graph, Plan};
use crate::outcome::RunOutput;
use crate::sweep::SweepSink;
use std::time::Instant;

impl Runtime {
    /// Runs a validated graph (with its sweep, if it has one). A sweep's
    /// report is returned in [`RunOutput::sweep`] and written nowhere.
    pub fn run(&self, graph: &Graph) -> Result<RunOutput, Vec<RunError>> {
        self.run_with(graph, &())
    }

    /// Runs a validated graph, handing a sweep's report to `sweep_sink`
    /// once the trials are done; the files the sink reports are listed in
    /// [`RunOutput::files`] where they were written.
    pub fn run_with(&self, graph: &Graph, sweep_sink: &dyn SweepSink) -> Result<RunOutput, Vec<RunError>> {
        self.run_given_with(graph, &Given::new(), sweep_sink)
    }

    /// Runs a graph whose `given` nodes take the images of `given` (see
    /// [`crate::given`]); a sweep's report is returned, not written.
    pub fn run_given(&self, graph: &Graph, given: &Given) -> Result<RunOutput, Vec<RunError>> {
        self.run_given_with(graph, given, &())
    }

    /// [`Runtime::run_given`], handing a sweep's report to `sweep_sink`.
    pub fn run_given_with(
        &self,
        graph: &Graph,
        given: &Given,
        sweep_sink: &dyn SweepSink,
    ) -> Result<RunOutput, Vec<RunError>> {
        let start = Instant::now();
        Plan::new(graph).map_err(|_| vec![RunError::Cycle])?;
        for dir in graph.output_folders() {
            std::fs::create_dir_all(&dir).map_err(|e| {
                vec![RunError::OutputFolder {
                    path: dir.clone(),
                    reason: e.to_string(),
                }]
            })?;
        }
        if let Some(sweep) = &graph.sweep {
            return crate::sweep::run(self, graph, sweep, given, start, sweep_sink);
        }
        let job = Job::given(graph, given);
        let part = self.run_part(graph, &job)?;
        Ok(part.into_output(graph, start))
    }
}
