//! # mmpipe plugin API
//!
//! The one crate an mmpipe operator plugin depends on. A plugin is a
//! `cdylib` that implements [`Operator`] for each of its operators and
//! exports them with [`export_plugin!`]:
//!
//! ```
//! use mmpipe_plugin_api::{params, AnyImage, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext};
//!
//! params! {
//!     /// Parameters of `brighten`.
//!     #[derive(Debug, Clone)]
//!     pub struct BrightenParams {
//!         /// What to add to every pixel.
//!         #[param(unit("grey level"))]
//!         pub amount: u8 = 10,
//!     }
//! }
//!
//! /// Adds a constant to every pixel of an 8-bit image, saturating at 255.
//! struct Brighten;
//!
//! impl Operator for Brighten {
//!     type Params = BrightenParams;
//!
//!     fn schema(&self) -> OpSchema {
//!         OpSchema::new("brighten", "Adds a constant to every pixel")
//!             .input(PortSpec::image("image", &[PixelFormat::Gray8]))
//!             .output(PortSpec::image("image", &[PixelFormat::Gray8]).same_size_as("image"))
//!     }
//!
//!     fn run(&self, ctx: &RunContext<'_>, p: &BrightenParams) -> Result<(), OpError> {
//!         let AnyImage::Gray8(src) = ctx.image("image")? else {
//!             return Err(OpError::unsupported_format("image", ctx.image("image")?.format()));
//!         };
//!         let mut out = ctx.alloc_for_overwrite::<u8>("image", src.width(), src.height())?;
//!         out.par_rows(ctx, |y, row| {
//!             for (o, &v) in row.iter_mut().zip(src.row(y)) {
//!                 *o = v.saturating_add(p.amount);
//!             }
//!         })
//!     }
//! }
//!
//! mmpipe_plugin_api::export_plugin! {
//!     name: "brighten",
//!     version: "0.1.0",
//!     operators: [Brighten],
//! }
//! # fn main() {
//! #     use mmpipe_plugin_api::{testing, Image, Value};
//! #     let out = testing::run(&Brighten, &[("image", Image::<u8>::from_vec(2, 1, vec![1, 250]).into())],
//! #         &[("amount", Value::Int(10))]).unwrap();
//! #     assert_eq!(out.image("image").as_gray8().unwrap().pixels(), &[11, 255]);
//! #     let err = testing::run(&Brighten, &[("image", Image::<u8>::new(1, 1).into())],
//! #         &[("amount", Value::Int(300))]).unwrap_err();
//! #     assert_eq!(err.message, "parameter `amount` = 300 is out of range");
//! # }
//! ```
//!
//! Parameters are declared once, as a struct ([`params!`], see [`params`](mod@params)):
//! the declaration is the schema the host validates pipelines against
//! before anything runs, and `run` receives the struct decoded, every rule
//! of the declaration already checked. The host owns output buffers
//! ([`RunContext::alloc`]) and the thread pool ([`RunContext::parallel_for`],
//! [`ImageMut::par_rows`], [`parallel::for_each_band`]). Panics are caught
//! at the boundary and reported as errors.
//!
//! [`testing::run`] runs an operator in-process for unit tests, through the
//! same ABI the host uses. [`host`] is the host's side of the ABI, for
//! hosts: mmpipe's own host and the in-process test harness. [`random`] is
//! the one seeded generator of the tree, for operators that draw at random
//! (and the tools around them), so that what a seed gives never changes.
#![deny(missing_docs)]

pub mod abi;
pub mod compare;
mod error;
mod export;
pub mod host;
pub mod image;
mod json;
pub mod operator;
pub mod parallel;
pub mod params;
pub mod random;
pub mod reconstruction;
pub mod schema;
pub mod se;
pub mod testing;
pub mod value;

pub use error::{ErrorKind, OpError};
pub use image::{AnyImage, Image, ImageMut, ImageView, OwnedImage, Pixel};
pub use operator::{schema_of, Operator, RunContext};
pub use params::{
    CheckContext, InputPath, OutputPath, ParamEnum, ParamError, ParamKind, Params, Point, Violation,
};
pub use schema::{ChoiceVariant, OpSchema, ParamSpec, ParamType, PixelFormat, PortKind, PortSpec};
pub use se::{SeError, SeShape, StructuringElement};
pub use value::Value;
