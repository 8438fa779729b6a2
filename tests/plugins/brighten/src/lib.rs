//! A third-party mmpipe operator: adds a constant to every pixel of an 8-bit
//! image, saturating at 255. Depends only on `mmpipe-plugin-api`.

use mmpipe_plugin_api::{
    AnyImage, OpError, OpSchema, Operator, ParamSpec, PixelFormat, PortSpec, RunContext,
};

struct Brighten;

impl Operator for Brighten {
    fn schema(&self) -> OpSchema {
        OpSchema::new("brighten", "Adds a constant to every pixel, saturating at 255")
            .input(PortSpec::image("image", &[PixelFormat::Gray8]).doc("The image to brighten."))
            .output(PortSpec::image("image", &[PixelFormat::Gray8]).doc("The brightened image."))
            .param(
                ParamSpec::int("amount", Some(0), Some(255))
                    .default(10)
                    .unit("grey level")
                    .doc("What to add."),
            )
    }

    fn run(&self, ctx: &RunContext<'_>) -> Result<(), OpError> {
        let AnyImage::Gray8(src) = ctx.image("image")? else {
            return Err(OpError::unsupported_format("image", ctx.image("image")?.format()));
        };
        let amount = ctx.i64("amount")? as u8;
        let mut out = ctx.alloc::<u8>("image", src.width(), src.height())?;
        out.par_rows(ctx, |y, row| {
            for (o, &p) in row.iter_mut().zip(src.row(y)) {
                *o = p.saturating_add(amount);
            }
        })
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "brighten",
    version: env!("CARGO_PKG_VERSION"),
    operators: [Brighten],
}
