//! A third-party mmpipe operator: adds a constant to every pixel of an 8-bit
//! image, saturating at 255. Depends only on `mmpipe-plugin-api`.

use mmpipe_plugin_api::{params, AnyImage, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext};

params! {
    /// Parameters of `brighten`.
    #[derive(Debug, Clone)]
    pub struct BrightenParams {
        /// What to add.
        #[param(unit("grey level"))]
        pub amount: u8 = 10,
    }
}

struct Brighten;

impl Operator for Brighten {
    type Params = BrightenParams;

    fn schema(&self) -> OpSchema {
        OpSchema::new("brighten", "Adds a constant to every pixel, saturating at 255")
            .input(PortSpec::image("image", &[PixelFormat::Gray8]).doc("The image to brighten."))
            .output(PortSpec::image("image", &[PixelFormat::Gray8]).doc("The brightened image."))
    }

    fn run(&self, ctx: &RunContext<'_>, params: &BrightenParams) -> Result<(), OpError> {
        let AnyImage::Gray8(src) = ctx.image("image")? else {
            return Err(OpError::unsupported_format("image", ctx.image("image")?.format()));
        };
        let amount = params.amount;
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
