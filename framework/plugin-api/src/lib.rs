//! # mmpipe plugin API
//!
//! The one crate an mmpipe operator plugin depends on. A plugin is a
//! `cdylib` that implements [`Operator`] for each of its operators and
//! exports them with [`export_plugin!`]:
//!
//! ```
//! use mmpipe_plugin_api::{AnyImage, OpError, OpSchema, Operator, ParamSpec, PixelFormat, PortSpec, RunContext};
//!
//! /// Adds a constant to every pixel of an 8-bit image, saturating at 255.
//! struct Brighten;
//!
//! impl Operator for Brighten {
//!     fn schema(&self) -> OpSchema {
//!         OpSchema::new("brighten", "Adds a constant to every pixel")
//!             .input(PortSpec::image("image", &[PixelFormat::Gray8]))
//!             .output(PortSpec::image("image", &[PixelFormat::Gray8]))
//!             .param(ParamSpec::int("amount", Some(0), Some(255)).default(10))
//!     }
//!
//!     fn run(&self, ctx: &RunContext<'_>) -> Result<(), OpError> {
//!         let AnyImage::Gray8(src) = ctx.image("image")? else {
//!             return Err(OpError::unsupported_format("image", ctx.image("image")?.format()));
//!         };
//!         let amount = ctx.i64("amount")? as u8;
//!         let mut out = ctx.alloc::<u8>("image", src.width(), src.height())?;
//!         out.par_rows(ctx, |y, row| {
//!             for (o, &p) in row.iter_mut().zip(src.row(y)) {
//!                 *o = p.saturating_add(amount);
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
//! # }
//! ```
//!
//! The host validates pipelines against each operator's [`OpSchema`] before
//! anything runs, so `run` receives only well-typed, in-range parameters. The
//! host owns output buffers ([`RunContext::alloc`]) and the thread pool
//! ([`RunContext::parallel_for`], [`ImageMut::par_rows`]). Panics are caught
//! at the boundary and reported as errors.
//!
//! [`testing::run`] runs an operator in-process for unit tests, through the
//! same ABI the host uses.
#![deny(missing_docs)]

pub mod abi;
pub mod image;
pub mod operator;
pub mod parallel;
pub mod schema;
pub mod se;
pub mod testing;
pub mod value;

pub use image::{AnyImage, Image, ImageMut, ImageView, OwnedImage, Pixel};
pub use operator::{ErrorKind, OpError, Operator, RunContext};
pub use schema::{ChoiceVariant, OpSchema, ParamSpec, ParamType, PixelFormat, PortKind, PortSpec};
pub use se::{SeShape, StructuringElement};
pub use value::Value;
