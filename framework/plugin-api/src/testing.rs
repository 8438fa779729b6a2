//! Run an operator in-process, without loading a library: the harness for a
//! plugin's own unit tests.
//!
//! The harness plays the host through the same ABI, and the same host side
//! of it ([`crate::host`]), that the real host uses: the operator's own
//! `check` and `run` trampolines, the one host service table, host-owned
//! buffers with padded rows, one thread and a plain loop for
//! `parallel_for`. Parameters are checked as the host's validator checks
//! them — each value by [`crate::params::check_value`], then the
//! operator's own rules through its `check` entry — and those not given
//! take their defaults, so a test sees exactly the refusals a pipeline
//! author would.

use crate::abi::{status, RawImage, Status};
use crate::host::{self, CallInput, OutputValue, Services};
use crate::image::{Image, OwnedImage};
use crate::operator::{self, DynOperator, ErrorKind, OpError, Operator, Target};
use crate::params;
use crate::schema::{OpSchema, PixelFormat};
use crate::value::Value;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::ffi::c_void;
use std::sync::{Mutex, MutexGuard};

/// An input to [`run`].
#[derive(Debug, Clone)]
pub enum TestInput {
    /// An image.
    Image(OwnedImage),
    /// A scalar, path or table.
    Data(Value),
}

impl From<OwnedImage> for TestInput {
    fn from(i: OwnedImage) -> Self {
        TestInput::Image(i)
    }
}
impl From<Image<u8>> for TestInput {
    fn from(i: Image<u8>) -> Self {
        TestInput::Image(i.into())
    }
}
impl From<Image<f32>> for TestInput {
    fn from(i: Image<f32>) -> Self {
        TestInput::Image(i.into())
    }
}
impl From<Value> for TestInput {
    fn from(v: Value) -> Self {
        TestInput::Data(v)
    }
}

/// An output of [`run`].
#[derive(Debug, Clone, PartialEq)]
pub enum TestOutput {
    /// An image.
    Image(OwnedImage),
    /// A scalar, path or table.
    Data(Value),
}

/// The outputs of one call, by port name.
#[derive(Debug, Clone, Default)]
pub struct TestOutputs {
    /// Outputs by port.
    pub ports: BTreeMap<String, TestOutput>,
    /// Files written through the host, by path.
    pub files: BTreeMap<String, Vec<u8>>,
}

impl TestOutputs {
    /// An image output. Panics when missing.
    pub fn image(&self, port: &str) -> &OwnedImage {
        match self.ports.get(port) {
            Some(TestOutput::Image(i)) => i,
            other => panic!("output `{port}` is not an image: {other:?}"),
        }
    }

    /// A data output. Panics when missing.
    pub fn data(&self, port: &str) -> &Value {
        match self.ports.get(port) {
            Some(TestOutput::Data(v)) => v,
            other => panic!("output `{port}` is not data: {other:?}"),
        }
    }

    /// A scalar output. Panics when missing.
    pub fn scalar(&self, port: &str) -> f64 {
        self.data(port).as_f64().expect("a scalar")
    }
}

struct Buffer {
    format: PixelFormat,
    width: usize,
    height: usize,
    bytes: Vec<u64>,
}

/// The harness as the operator's host: what the call produced so far.
#[derive(Default)]
struct Harness {
    recorded: Mutex<Recorded>,
}

#[derive(Default)]
struct Recorded {
    outputs: BTreeMap<u32, Result<TestOutput, Buffer>>,
    files: BTreeMap<String, Vec<u8>>,
    error: Option<String>,
}

impl Harness {
    fn lock(&self) -> MutexGuard<'_, Recorded> {
        self.recorded.lock().unwrap_or_else(|e| e.into_inner())
    }
}

// SAFETY: `alloc_image` hands out a fresh `Vec<u64>` per output (so 8-byte
// aligned, for every pixel type) of `height` rows of `padded_stride` bytes,
// filled with zeros or the 0xA5 pattern, and keeps it, untouched, until
// `run` unpacks it after the call; `parallel_for` is a plain loop.
unsafe impl Services for Harness {
    /// Buffers "for overwrite" (`clear` unset) are filled with 0xA5 bytes,
    /// so that a test of an operator that leaves a pixel unwritten sees
    /// garbage instead of a lucky zero.
    fn alloc_image(
        &self,
        port: u32,
        format: u32,
        width: u32,
        height: u32,
        clear: bool,
    ) -> Result<RawImage, Status> {
        let Some(pf) = PixelFormat::from_code(format) else {
            return Err(status::INVALID_PARAM);
        };
        let mut recorded = self.lock();
        if recorded.outputs.contains_key(&port) {
            return Err(status::INTERNAL);
        }
        let fill = if clear { 0 } else { 0xA5A5_A5A5_A5A5_A5A5 };
        let (w, h) = (width as usize, height as usize);
        let stride = padded_stride(w * pf.bytes_per_pixel());
        let mut bytes = vec![fill; (stride * h).div_ceil(8).max(1)];
        let raw = RawImage {
            format,
            width,
            height,
            reserved: 0,
            stride,
            data: bytes.as_mut_ptr() as *mut u8,
        };
        recorded.outputs.insert(
            port,
            Err(Buffer {
                format: pf,
                width: w,
                height: h,
                bytes,
            }),
        );
        Ok(raw)
    }

    fn set_output(&self, port: u32, value: OutputValue) -> Status {
        match value {
            OutputValue::Value(v) => {
                self.lock().outputs.insert(port, Ok(TestOutput::Data(v)));
                status::OK
            }
            OutputValue::Invalid(_) | OutputValue::Missing => status::INVALID_PARAM,
        }
    }

    fn set_error(&self, message: String) {
        self.lock().error = Some(message);
    }

    fn log(&self, _level: u32, _message: &str) {}

    /// One thread, a plain loop.
    fn parallel_for(&self, chunks: usize, task: &(dyn Fn(usize) + Sync)) {
        (0..chunks).for_each(task);
    }

    fn write_file(&self, path: &str, bytes: &[u8]) -> Status {
        self.lock().files.insert(path.to_string(), bytes.to_vec());
        status::OK
    }

    fn is_cancelled(&self) -> bool {
        false
    }
}

/// Rows padded to 8 bytes plus one word, so tests exercise padded strides.
fn padded_stride(row_bytes: usize) -> usize {
    row_bytes.div_ceil(8) * 8 + 8
}

fn raw_image(img: &OwnedImage) -> RawImage {
    let (format, width, height, data, bpp) = match img {
        OwnedImage::Gray8(i) => (
            PixelFormat::Gray8,
            i.width(),
            i.height(),
            i.pixels().as_ptr() as *mut u8,
            1,
        ),
        OwnedImage::Gray16(i) => (
            PixelFormat::Gray16,
            i.width(),
            i.height(),
            i.pixels().as_ptr() as *mut u8,
            2,
        ),
        OwnedImage::GrayF32(i) => (
            PixelFormat::GrayF32,
            i.width(),
            i.height(),
            i.pixels().as_ptr() as *mut u8,
            4,
        ),
    };
    RawImage {
        format: format.code(),
        width: width as u32,
        height: height as u32,
        reserved: 0,
        stride: width * bpp,
        data,
    }
}

fn unpack(buf: Buffer) -> OwnedImage {
    let bpp = buf.format.bytes_per_pixel();
    let row_bytes = buf.width * bpp;
    let stride = padded_stride(row_bytes);
    // SAFETY: `bytes` is a live u64 buffer; reading it as bytes is always valid.
    let all = unsafe { std::slice::from_raw_parts(buf.bytes.as_ptr() as *const u8, buf.bytes.len() * 8) };
    let mut packed = Vec::with_capacity(row_bytes * buf.height);
    for y in 0..buf.height {
        packed.extend_from_slice(&all[y * stride..y * stride + row_bytes]);
    }
    let (w, h) = (buf.width, buf.height);
    match buf.format {
        PixelFormat::Gray8 => OwnedImage::Gray8(Image::from_vec(w, h, packed)),
        PixelFormat::Gray16 => OwnedImage::Gray16(Image::from_vec(
            w,
            h,
            packed
                .chunks_exact(2)
                .map(|c| u16::from_ne_bytes([c[0], c[1]]))
                .collect(),
        )),
        PixelFormat::GrayF32 => OwnedImage::GrayF32(Image::from_vec(
            w,
            h,
            packed
                .chunks_exact(4)
                .map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        )),
    }
}

/// An operator seen through its descriptor's `user` pointer.
struct Local<'a> {
    op: &'a dyn DynOperator,
    schema: OpSchema,
}

impl Target for Local<'_> {
    fn op(&self) -> &dyn DynOperator {
        self.op
    }
    fn schema(&self) -> &OpSchema {
        &self.schema
    }
}

/// Checks and completes the parameters of a call as the host's validator
/// does: unknown names and invalid values are refused, defaults filled in.
fn complete_params(schema: &OpSchema, given: &[(&str, Value)]) -> Result<Vec<(String, Value)>, OpError> {
    for (name, _) in given {
        if schema.find_param(name).is_none() {
            return Err(OpError::invalid_param(format!(
                "`{}` has no parameter `{name}`",
                schema.name
            )));
        }
    }
    let mut all = Vec::with_capacity(schema.params.len());
    for spec in &schema.params {
        let value = match given.iter().find(|(n, _)| *n == spec.name) {
            Some((_, v)) => params::check_value(spec, v)?,
            None => match &spec.default {
                Some(d) => d.clone(),
                None => return Err(params::ParamError::new(spec, params::Violation::Missing).into()),
            },
        };
        all.push((spec.name.clone(), value));
    }
    Ok(all)
}

/// Runs `op` once on the given inputs (by port) and parameters (by name).
///
/// Parameters go through the host's checks first (see the module docs): an
/// invalid value comes back as an [`ErrorKind::InvalidParam`] error with
/// the message `mmpipe validate` would print, and the operator does not run.
pub fn run<O: Operator>(
    op: &O,
    inputs: &[(&str, TestInput)],
    params: &[(&str, Value)],
) -> Result<TestOutputs, OpError> {
    let target = Local {
        op,
        schema: operator::schema_of(op),
    };
    let schema = &target.schema;
    for (port, _) in inputs {
        if schema.input_index(port).is_none() {
            return Err(OpError::internal(format!(
                "`{}` has no input port `{port}`",
                schema.name
            )));
        }
    }
    let all_params = complete_params(schema, params)?;
    let call_inputs: Vec<CallInput<'_>> = schema
        .inputs
        .iter()
        .map(|port| match inputs.iter().find(|(p, _)| *p == port.name) {
            Some((_, TestInput::Image(img))) => CallInput::Image(raw_image(img)),
            Some((_, TestInput::Data(v))) => CallInput::Value(Cow::Borrowed(v)),
            None => CallInput::None,
        })
        .collect();
    let user = &target as *const Local<'_> as *const c_void;

    // The validator's question first: does the operator accept these
    // parameters with these inputs connected?
    let connected: Vec<bool> = call_inputs
        .iter()
        .map(|i| !matches!(i, CallInput::None))
        .collect();
    // SAFETY: the operator's own trampoline, whose `user` is `target`,
    // alive until this returns.
    let checked = unsafe {
        host::check(
            operator::check_trampoline::<Local<'_>>,
            user,
            &schema.name,
            &all_params,
            &connected,
        )
    };
    if let Err(refusal) = checked {
        let kind = if refusal.panicked {
            ErrorKind::Panic
        } else {
            ErrorKind::InvalidParam
        };
        return Err(OpError::new(kind, refusal.message));
    }

    let harness = Harness::default();
    // SAFETY: as above; the input images are the caller's, borrowed (so
    // unwritten) until this returns.
    let code = unsafe {
        host::call(
            operator::run_trampoline::<Local<'_>>,
            user,
            &call_inputs,
            &all_params,
            1 << 30,
            &harness,
        )
    };
    let recorded = harness.recorded.into_inner().unwrap_or_else(|e| e.into_inner());
    if code != status::OK {
        return Err(OpError::new(
            ErrorKind::from_status(code),
            recorded
                .error
                .unwrap_or_else(|| "the operator failed without a message".to_string()),
        ));
    }
    let mut out = TestOutputs {
        files: recorded.files,
        ..Default::default()
    };
    for (index, value) in recorded.outputs {
        let name = schema.outputs[index as usize].name.clone();
        let value = match value {
            Ok(v) => v,
            Err(buf) => TestOutput::Image(unpack(buf)),
        };
        out.ports.insert(name, value);
    }
    Ok(out)
}

/// The environment variable naming a file where [`missing_data`] also
/// appends one line per test, so that a test script can sum them up at
/// the end of its run.
pub const MISSING_DATA_LOG: &str = "MMPIPE_MISSING_DATA_LOG";

/// Says that `test` checked nothing because the data at `path` is missing.
///
/// Tests that read data which is not part of the repository (third-party
/// images, benchmark maps) pass without checking when it is absent, and
/// must not do so silently. The harness captures what a test prints with
/// `println!` and `eprintln!` and shows it only for failed tests, so this
/// writes to the process's standard error directly, where the default
/// output of `cargo test` shows it; and when [`MISSING_DATA_LOG`] names a
/// file, it appends `test<TAB>path` to it.
pub fn missing_data(test: &str, path: &std::path::Path) {
    use std::io::Write as _;
    let line = format!(
        "warning: {} is missing: test {test} checked nothing\n",
        path.display()
    );
    // Not `eprintln!`: that is captured.
    let _ = std::io::stderr().lock().write_all(line.as_bytes());
    if let Some(log) = std::env::var_os(MISSING_DATA_LOG) {
        let entry = format!("{test}\t{}\n", path.display());
        // One write of a short line with O_APPEND: lines from parallel
        // tests and processes do not interleave.
        if let Ok(mut file) = std::fs::OpenOptions::new().create(true).append(true).open(log) {
            let _ = file.write_all(entry.as_bytes());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PortSpec;

    /// Writes only the first pixel of its output.
    struct Lazy {
        overwrite: bool,
    }

    impl Operator for Lazy {
        type Params = ();

        fn schema(&self) -> OpSchema {
            OpSchema::new("lazy", "writes one pixel").output(PortSpec::image("image", &[PixelFormat::Gray8]))
        }

        fn run(&self, ctx: &crate::RunContext<'_>, _: &()) -> Result<(), OpError> {
            let mut out = if self.overwrite {
                ctx.alloc_for_overwrite::<u8>("image", 3, 2)?
            } else {
                ctx.alloc::<u8>("image", 3, 2)?
            };
            out.row_mut(0)[0] = 1;
            Ok(())
        }
    }

    #[test]
    fn buffers_for_overwrite_are_poisoned_so_unwritten_pixels_show() {
        let out = run(&Lazy { overwrite: true }, &[], &[]).unwrap();
        let img = out.image("image").as_gray8().unwrap();
        assert_eq!(img.pixels(), &[1, 0xA5, 0xA5, 0xA5, 0xA5, 0xA5]);
        let out = run(&Lazy { overwrite: false }, &[], &[]).unwrap();
        assert_eq!(
            out.image("image").as_gray8().unwrap().pixels(),
            &[1, 0, 0, 0, 0, 0]
        );
    }
}
