//! Images given by the program that embeds the host, instead of read from
//! files: what GStreamer's `appsrc` is to a GStreamer pipeline.
//!
//! A program (the Python package, a robot's camera loop) holds its images
//! in memory. It names the pipeline inputs it will give in
//! [`LoadOptions::given`](crate::LoadOptions::given), with each image's
//! format, so that validation checks every consumer against the format
//! that will really arrive; reading the pipeline then replaces each such
//! input with a node of the host's `given` operator, as `--input NAME=FILE`
//! replaces it with a `load` node (and leaves out the default generator and
//! what only describes it). At run time [`Given`] carries the images, and
//! [`Runtime::run_given`](crate::Runtime::run_given) puts them on those
//! nodes' outputs instead of running them.
//!
//! `given` is a real operator, called through the same ABI as every other
//! (registered in-process with [`Registry::add_given_operator`]), so the
//! validator, planner and executor need no special case: a `given` node
//! that is run without an image fails with a message saying so.

use crate::data::Data;
use crate::graph::Graph;
use crate::loader::Registry;
use mmpipe_plugin_api::{
    param_enum, params, ErrorKind, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext,
};

/// The name of the host's operator for given images.
pub const GIVEN_OP: &str = "given";

param_enum! {
    /// The format of a given image.
    pub enum GivenFormat {
        /// 8-bit grey levels.
        Gray8 = "gray8",
        /// 16-bit grey levels.
        Gray16 = "gray16",
        /// 32-bit float.
        GrayF32 = "grayf32",
    }
}

impl GivenFormat {
    /// The parameter value naming `format`.
    pub fn name(format: PixelFormat) -> &'static str {
        match format {
            PixelFormat::Gray8 => "gray8",
            PixelFormat::Gray16 => "gray16",
            PixelFormat::GrayF32 => "grayf32",
        }
    }
}

params! {
    /// Parameters of `given`.
    #[derive(Debug, Clone)]
    pub struct GivenParams {
        /// Format of the image the program gives
        pub format: GivenFormat = GivenFormat::Gray8,
    }
}

/// The `given` operator: an image output whose value the embedding program
/// supplies for each run.
#[derive(Debug, Clone, Copy, Default)]
pub struct GivenImage;

impl Operator for GivenImage {
    type Params = GivenParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new("given", "An image given by the program that runs the pipeline")
            .description(
                "A source whose image the embedding program (the Python package, say) hands to the \
                 host for each run, like GStreamer's appsrc; it is never read from a file.",
            )
            .output(
                PortSpec::image(
                    "image",
                    &[PixelFormat::Gray8, PixelFormat::Gray16, PixelFormat::GrayF32],
                )
                .format_param("format")
                .doc("The given image."),
            )
    }

    fn run(&self, _ctx: &RunContext<'_>, _params: &GivenParams) -> Result<(), OpError> {
        Err(OpError::new(
            ErrorKind::InvalidInput,
            "no image was given for this input (give it with the run's inputs)",
        ))
    }
}

mod entry {
    mmpipe_plugin_api::export_plugin!(@linked "host", env!("CARGO_PKG_VERSION"), [super::GivenImage]);
}

impl Registry {
    /// Registers the host's `given` operator (see the [module](self)), for
    /// programs that give images in memory. Idempotent.
    pub fn add_given_operator(&mut self) {
        if self.providers(GIVEN_OP).is_empty() {
            self.add_linked("host", entry::mmpipe_linked_entry);
        }
    }
}

/// Why a value cannot be given to a graph.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GiveError {
    /// No node of that id.
    #[error("the pipeline has no node `{0}`")]
    NoNode(String),
    /// The node is not a `given` node.
    #[error("node `{0}` is not an input given by the program (its operator is `{1}`)")]
    NotGiven(String, String),
    /// The image's format is not the one validation was told.
    #[error("input `{node}` was declared {declared} but the image given is {given}")]
    Format {
        /// The node.
        node: String,
        /// The format it was validated with.
        declared: PixelFormat,
        /// The format of the image.
        given: PixelFormat,
    },
}

/// The images given for one run: `(node index, port index, value)`.
#[derive(Debug, Clone, Default)]
pub struct Given {
    pub(crate) values: Vec<(usize, usize, Data)>,
}

impl Given {
    /// Nothing given.
    pub fn new() -> Self {
        Given::default()
    }

    /// Gives `data` as the image of the `given` node `node` of `graph`
    /// (`input_NAME` for a pipeline input `NAME` of
    /// [`LoadOptions::given`](crate::LoadOptions::given)).
    pub fn set(&mut self, graph: &Graph, node: &str, data: Data) -> Result<(), GiveError> {
        let index = graph
            .nodes
            .iter()
            .position(|n| n.id == node)
            .ok_or_else(|| GiveError::NoNode(node.to_string()))?;
        let n = &graph.nodes[index];
        if n.op.schema.name != GIVEN_OP {
            return Err(GiveError::NotGiven(node.to_string(), n.op.schema.name.clone()));
        }
        if let Data::Image(img) = &data {
            let declared = n.output_formats.first().and_then(|f| f.first()).copied();
            if let Some(declared) = declared.filter(|d| *d != img.format()) {
                return Err(GiveError::Format {
                    node: node.to_string(),
                    declared,
                    given: img.format(),
                });
            }
        }
        self.values.retain(|(i, _, _)| *i != index);
        self.values.push((index, 0, data));
        Ok(())
    }

    /// Whether node `index` has its output given.
    pub(crate) fn has(&self, index: usize) -> bool {
        self.values.iter().any(|(i, _, _)| *i == index)
    }
}
