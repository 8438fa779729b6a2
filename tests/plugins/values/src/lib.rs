//! Operators that pass non-image values along edges: scalars, tables and
//! paths cross the ABI as value trees, in and out.

use mmpipe_plugin_api::{AnyImage, OpError, OpSchema, Operator, PixelFormat, PortSpec, RunContext, Value};

struct Stats;

impl Operator for Stats {
    type Params = ();

    fn schema(&self) -> OpSchema {
        OpSchema::new(
            "stats",
            "Mean as a scalar, extremes as a table, corners as a path",
        )
        .input(PortSpec::image("image", &[PixelFormat::Gray8]))
        .output(PortSpec::scalar("mean"))
        .output(PortSpec::table("summary"))
        .output(PortSpec::path("corners"))
    }

    fn run(&self, ctx: &RunContext<'_>, _: &()) -> Result<(), OpError> {
        let AnyImage::Gray8(img) = ctx.image("image")? else {
            return Err(OpError::invalid_input("gray8 only"));
        };
        let pixels: Vec<u8> = img.rows().flatten().copied().collect();
        let mean = pixels.iter().map(|&p| f64::from(p)).sum::<f64>() / pixels.len().max(1) as f64;
        ctx.set_scalar("mean", mean)?;
        let min = pixels.iter().copied().min().unwrap_or(0);
        let max = pixels.iter().copied().max().unwrap_or(0);
        ctx.set_data(
            "summary",
            &Value::Table(vec![
                ("statistic".into(), Value::List(vec!["min".into(), "max".into()])),
                (
                    "value".into(),
                    Value::List(vec![Value::Int(min.into()), Value::Int(max.into())]),
                ),
            ]),
        )?;
        let (w, h) = (img.width() as i64, img.height() as i64);
        ctx.set_data(
            "corners",
            &Value::Table(vec![
                ("status".into(), "reached".into()),
                (
                    "points".into(),
                    Value::List(vec![
                        Value::List(vec![0.into(), 0.into()]),
                        Value::List(vec![Value::Int(w - 1), Value::Int(h - 1)]),
                    ]),
                ),
            ]),
        )
    }
}

struct Scale;

impl Operator for Scale {
    type Params = ();

    fn schema(&self) -> OpSchema {
        OpSchema::new("scale", "Multiplies every pixel by a scalar input, saturating")
            .input(PortSpec::image("image", &[PixelFormat::Gray8]))
            .input(PortSpec::scalar("factor"))
            .output(PortSpec::image("image", &[PixelFormat::Gray8]))
    }

    fn run(&self, ctx: &RunContext<'_>, _: &()) -> Result<(), OpError> {
        let AnyImage::Gray8(img) = ctx.image("image")? else {
            return Err(OpError::invalid_input("gray8 only"));
        };
        let factor = ctx.scalar("factor")?;
        let mut out = ctx.alloc::<u8>("image", img.width(), img.height())?;
        out.par_rows(ctx, |y, row| {
            for (o, &p) in row.iter_mut().zip(img.row(y)) {
                *o = (f64::from(p) * factor).round().clamp(0.0, 255.0) as u8;
            }
        })
    }
}

mmpipe_plugin_api::export_plugin! {
    name: "values",
    version: "0.1.0",
    operators: [Stats, Scale],
}
