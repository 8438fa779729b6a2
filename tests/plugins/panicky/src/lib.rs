//! An operator that panics: the host must report the panic message as the
//! node's error, exit cleanly, and keep every other output intact.

use mmpipe_plugin_api::{OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext};

struct Explode;

impl Operator for Explode {
    type Params = ();

    fn schema(&self) -> OpSchema {
        OpSchema::new("explode", "Panics, on purpose")
            .input(PortSpec::image("image", &PixelFormat::ALL))
            .output(PortSpec::image("image", &PixelFormat::ALL))
    }

    fn run(&self, ctx: &RunContext<'_>, _: &()) -> Result<(), OpError> {
        let img = ctx.image("image")?;
        // Panic inside a parallel task, the hardest place to catch it.
        ctx.parallel_for(img.height(), 1, |rows| {
            if rows.start == img.height() / 2 {
                panic!("deliberate test panic at row {}", rows.start);
            }
        })?;
        Ok(())
    }
}

struct PanicNow;

impl Operator for PanicNow {
    type Params = ();

    fn schema(&self) -> OpSchema {
        OpSchema::new("panic_now", "Panics in its own thread, on purpose")
            .input(PortSpec::image("image", &PixelFormat::ALL))
            .output(PortSpec::image("image", &PixelFormat::ALL))
    }

    fn run(&self, _ctx: &RunContext<'_>, _: &()) -> Result<(), OpError> {
        panic!("deliberate test panic in run");
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "panicky",
    version: "0.1.0",
    operators: [Explode, PanicNow],
}
