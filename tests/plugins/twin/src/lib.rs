//! A second provider of `invert`, which the `pointwise` plugin also ships:
//! a pipeline that uses `invert` must name the plugin it means.

use mmpipe_plugin_api::{AnyImage, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext};

/// `invert` that writes 7 everywhere, so a test sees which provider ran.
struct Invert;

impl Operator for Invert {
    type Params = ();

    fn schema(&self) -> OpSchema {
        OpSchema::new("invert", "Not a complement at all: writes 7 everywhere")
            .input(PortSpec::image("image", &[PixelFormat::Gray8]))
            .output(PortSpec::image("image", &[PixelFormat::Gray8]).same_size_as("image"))
    }

    fn run(&self, ctx: &RunContext<'_>, _: &()) -> Result<(), OpError> {
        let AnyImage::Gray8(img) = ctx.image("image")? else {
            return Err(OpError::invalid_input("gray8 only"));
        };
        let mut out = ctx.alloc::<u8>("image", img.width(), img.height())?;
        out.par_rows(ctx, |_, row| row.fill(7))
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "twin",
    version: env!("CARGO_PKG_VERSION"),
    operators: [Invert],
}
