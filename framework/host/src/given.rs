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
//! Values other than images (a scalar, a path, a table) are given the same
//! way, through `given_scalar`, `given_path` and `given_table` nodes.
//!
//! `given` is a real operator, called through the same ABI as every other
//! (registered in-process with [`Registry::add_given_operator`]), so the
//! validator, planner and executor need no special case: a `given` node
//! that is run without an image fails with a message saying so.

use crate::data::Data;
use crate::graph::Graph;
use crate::loader::Registry;
use mmpipe_plugin_api::{
    param_enum, params, ErrorKind, OpError, OpSchema, Operator, PixelFormat, PortKind, PortSpec, RunContext,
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

params! {
    /// `given_scalar`, `given_path` and `given_table` take no parameters.
    #[derive(Debug, Clone)]
    pub struct NoParams {}
}

/// The operators for given values other than images: a scalar (the
/// threshold a program computed), a path (a route planned elsewhere), a
/// table.
#[derive(Debug, Clone, Copy)]
pub struct GivenValue {
    kind: ValueKind,
}

/// Which value a [`GivenValue`] gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ValueKind {
    Scalar,
    Path,
    Table,
}

impl ValueKind {
    const ALL: [ValueKind; 3] = [ValueKind::Scalar, ValueKind::Path, ValueKind::Table];

    fn op(self) -> &'static str {
        match self {
            ValueKind::Scalar => GIVEN_SCALAR_OP,
            ValueKind::Path => GIVEN_PATH_OP,
            ValueKind::Table => GIVEN_TABLE_OP,
        }
    }

    fn port(self) -> PortSpec {
        match self {
            ValueKind::Scalar => PortSpec::scalar("value").doc("The given number."),
            ValueKind::Path => PortSpec::path("value").doc("The given path."),
            ValueKind::Table => PortSpec::table("value").doc("The given table."),
        }
    }
}

/// The name of the host's operator for a given scalar.
pub const GIVEN_SCALAR_OP: &str = "given_scalar";
/// The name of the host's operator for a given path.
pub const GIVEN_PATH_OP: &str = "given_path";
/// The name of the host's operator for a given table.
pub const GIVEN_TABLE_OP: &str = "given_table";

/// Whether `op` is one of the host's operators for given values.
pub fn is_given_op(op: &str) -> bool {
    op == GIVEN_OP || ValueKind::ALL.iter().any(|k| k.op() == op)
}

impl Operator for GivenValue {
    type Params = NoParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            self.kind.op(),
            "A value given by the program that runs the pipeline",
        )
        .description(
            "A source whose value the embedding program hands to the host for each run \
                 (see `given`); it is never read from a file.",
        )
        .output(self.kind.port())
    }

    fn run(&self, _ctx: &RunContext<'_>, _params: &NoParams) -> Result<(), OpError> {
        Err(OpError::new(
            ErrorKind::InvalidInput,
            "no value was given for this input (give it with the run's inputs)",
        ))
    }
}

mod entry {
    use super::{GivenImage, GivenValue, ValueKind};
    mmpipe_plugin_api::export_plugin!(@linked "host", env!("CARGO_PKG_VERSION"), [
        GivenImage,
        GivenValue { kind: ValueKind::Scalar },
        GivenValue { kind: ValueKind::Path },
        GivenValue { kind: ValueKind::Table }
    ]);
}

impl Registry {
    /// Registers the host's `given` operators (see the [module](self)):
    /// `given` for images, `given_scalar`, `given_path` and `given_table`
    /// for other values, for programs that give them in memory. Idempotent.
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
    /// The value is not of the kind the node gives.
    #[error("node `{node}` ({op}) cannot give a {given}")]
    Kind {
        /// The node.
        node: String,
        /// Its operator.
        op: String,
        /// What was given.
        given: String,
    },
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

/// The node that stands for a named input given in memory (what
/// [`LoadOptions::given`](crate::LoadOptions::given) and `--input`
/// replace the input with): `input_NAME`.
pub fn input_node(name: &str) -> String {
    format!("input_{name}")
}

/// The host operator that gives a value for a port of `kind`.
pub fn given_op_for(kind: &PortKind) -> &'static str {
    match kind {
        PortKind::Image(_) => GIVEN_OP,
        PortKind::Scalar => ValueKind::Scalar.op(),
        PortKind::Path => ValueKind::Path.op(),
        PortKind::Table => ValueKind::Table.op(),
    }
}

/// The values given for one run: `(node index, value)`, each the only
/// output of its `given` node.
#[derive(Debug, Clone, Default)]
pub struct Given {
    pub(crate) values: Vec<(usize, Data)>,
}

impl Given {
    /// Nothing given.
    pub fn new() -> Self {
        Given::default()
    }

    /// Gives `data` as the value of the `given` node `node` of `graph`
    /// (see [`Given::set_input`] for a pipeline input by name).
    pub fn set(&mut self, graph: &Graph, node: &str, data: Data) -> Result<(), GiveError> {
        let index = graph
            .nodes
            .iter()
            .position(|n| n.id == node)
            .ok_or_else(|| GiveError::NoNode(node.to_string()))?;
        let n = &graph.nodes[index];
        let op = n.op.schema.name.as_str();
        if !is_given_op(op) {
            return Err(GiveError::NotGiven(node.to_string(), op.to_string()));
        }
        let fits = match &data {
            Data::Image(_) => op == GIVEN_OP,
            Data::Scalar(_) => op == GIVEN_SCALAR_OP,
            Data::Value(_) => op == GIVEN_PATH_OP || op == GIVEN_TABLE_OP,
        };
        if !fits {
            return Err(GiveError::Kind {
                node: node.to_string(),
                op: op.to_string(),
                given: data.describe(),
            });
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
        self.values.retain(|(i, _)| *i != index);
        self.values.push((index, data));
        Ok(())
    }

    /// [`Given::set`] for the pipeline input `name` (its node is
    /// [`input_node`]`(name)`).
    pub fn set_input(&mut self, graph: &Graph, name: &str, data: Data) -> Result<(), GiveError> {
        self.set(graph, &input_node(name), data)
    }
}
