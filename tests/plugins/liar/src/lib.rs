//! Operators that break the promises of their own schemas: the host must
//! catch the output at the faulty node, before anything downstream reads it.

use mmpipe_plugin_api::{AnyImage, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext};

/// Promises an output the size of its input, allocates one pixel wider.
struct WrongSize;

impl Operator for WrongSize {
    type Params = ();

    fn schema(&self) -> OpSchema {
        OpSchema::new("wrong_size", "Claims to keep the size, returns one column more")
            .input(PortSpec::image("image", &[PixelFormat::Gray8]))
            .output(PortSpec::image("image", &[PixelFormat::Gray8]).same_size_as("image"))
    }

    fn run(&self, ctx: &RunContext<'_>, _: &()) -> Result<(), OpError> {
        let img = ctx.image("image")?;
        ctx.alloc::<u8>("image", img.width() + 1, img.height())?;
        Ok(())
    }
}

/// Promises an output in its input's format, allocates `grayf32` instead.
struct WrongFormat;

impl Operator for WrongFormat {
    type Params = ();

    fn schema(&self) -> OpSchema {
        OpSchema::new("wrong_format", "Claims to keep the format, returns grayf32")
            .input(PortSpec::image("image", &PixelFormat::ALL))
            .output(PortSpec::image("image", &PixelFormat::ALL).same_format_as("image"))
    }

    fn run(&self, ctx: &RunContext<'_>, _: &()) -> Result<(), OpError> {
        let img = ctx.image("image")?;
        if let AnyImage::GrayF32(_) = img {
            return Err(OpError::invalid_input("feed me anything but grayf32"));
        }
        ctx.alloc::<f32>("image", img.width(), img.height())?;
        Ok(())
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "liar",
    version: env!("CARGO_PKG_VERSION"),
    operators: [WrongSize, WrongFormat],
}
