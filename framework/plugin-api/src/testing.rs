//! Run an operator in-process, without loading a library: the harness for a
//! plugin's own unit tests.
//!
//! The harness plays the host through the same ABI the real host uses: the
//! operator's own `check` and `run` trampolines, a host service table,
//! host-owned buffers with padded rows, one thread and a plain loop for
//! `parallel_for`. Parameters are checked as the host's validator checks
//! them — each value by [`crate::params::check_value`], then the
//! operator's own rules through its `check` entry — and those not given
//! take their defaults, so a test sees exactly the refusals a pipeline
//! author would.

use crate::abi::{self, status, RawCall, RawCheck, RawImage, RawParam, RawStr, RawValue, Status};
use crate::image::{Image, OwnedImage};
use crate::operator::{self, DynOperator, ErrorKind, OpError, Operator, Target};
use crate::params;
use crate::schema::{OpSchema, PixelFormat};
use crate::value::{self, Value};
use std::collections::BTreeMap;
use std::ffi::c_void;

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

#[derive(Default)]
struct Ctx {
    outputs: BTreeMap<u32, Result<TestOutput, Buffer>>,
    files: BTreeMap<String, Vec<u8>>,
    error: Option<String>,
}

unsafe extern "C" fn set_error(ctx: *mut c_void, message: RawStr) {
    // SAFETY: `ctx` is the harness's `Ctx`, alive for the call.
    let ctx = unsafe { &mut *(ctx as *mut Ctx) };
    // SAFETY: the plugin passes a valid string.
    ctx.error = Some(unsafe { message.to_string_lossy() });
}

unsafe extern "C" fn log(_ctx: *mut c_void, _level: u32, _message: RawStr) {}

unsafe extern "C" fn alloc_image(
    ctx: *mut c_void,
    port: u32,
    format: u32,
    width: u32,
    height: u32,
    out: *mut RawImage,
) -> Status {
    // SAFETY: forwarded from the plugin's call, as received.
    unsafe { alloc(ctx, port, format, width, height, out, 0) }
}

/// The harness hands out buffers "for overwrite" filled with 0xA5 bytes, so
/// that a test of an operator that leaves a pixel unwritten sees garbage
/// instead of a lucky zero.
unsafe extern "C" fn alloc_image_for_overwrite(
    ctx: *mut c_void,
    port: u32,
    format: u32,
    width: u32,
    height: u32,
    out: *mut RawImage,
) -> Status {
    // SAFETY: forwarded from the plugin's call, as received.
    unsafe { alloc(ctx, port, format, width, height, out, 0xA5A5_A5A5_A5A5_A5A5) }
}

/// # Safety
/// `ctx` is the harness's context and `out` writable, as for every host call.
unsafe fn alloc(
    ctx: *mut c_void,
    port: u32,
    format: u32,
    width: u32,
    height: u32,
    out: *mut RawImage,
    fill: u64,
) -> Status {
    // SAFETY: harness context, alive for the call.
    let ctx = unsafe { &mut *(ctx as *mut Ctx) };
    let Some(pf) = PixelFormat::from_code(format) else {
        return status::INVALID_PARAM;
    };
    if ctx.outputs.contains_key(&port) {
        return status::INTERNAL;
    }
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
    // SAFETY: the plugin passes a writable descriptor.
    unsafe { *out = raw };
    ctx.outputs.insert(
        port,
        Err(Buffer {
            format: pf,
            width: w,
            height: h,
            bytes,
        }),
    );
    status::OK
}

/// Rows padded to 8 bytes plus one word, so tests exercise padded strides.
fn padded_stride(row_bytes: usize) -> usize {
    row_bytes.div_ceil(8) * 8 + 8
}

unsafe extern "C" fn set_output(ctx: *mut c_void, port: u32, v: *const RawValue) -> Status {
    // SAFETY: harness context, alive for the call.
    let ctx = unsafe { &mut *(ctx as *mut Ctx) };
    // SAFETY: the plugin passes a valid tree.
    match unsafe { value::decode(&*v) } {
        Ok(v) => {
            ctx.outputs.insert(port, Ok(TestOutput::Data(v)));
            status::OK
        }
        Err(_) => status::INVALID_PARAM,
    }
}

unsafe extern "C" fn parallel_for(
    _ctx: *mut c_void,
    n: usize,
    grain: usize,
    task: abi::TaskFn,
    user: *const c_void,
) -> Status {
    let grain = grain.max(1);
    let mut begin = 0;
    while begin < n {
        let end = (begin + grain).min(n);
        // SAFETY: the plugin's task and its data, valid for the call.
        unsafe { task(user, begin, end) };
        begin = end;
    }
    status::OK
}

unsafe extern "C" fn write_file(ctx: *mut c_void, path: RawStr, data: *const u8, len: usize) -> Status {
    // SAFETY: harness context, alive for the call.
    let ctx = unsafe { &mut *(ctx as *mut Ctx) };
    let bytes = if len == 0 {
        Vec::new()
    } else {
        // SAFETY: the plugin passes `len` readable bytes.
        unsafe { std::slice::from_raw_parts(data, len) }.to_vec()
    };
    // SAFETY: as above.
    ctx.files.insert(unsafe { path.to_string_lossy() }, bytes);
    status::OK
}

unsafe extern "C" fn is_cancelled(_ctx: *mut c_void) -> u32 {
    0
}

static HOST: abi::HostApi = abi::HostApi {
    struct_size: abi::HOST_API_SIZE,
    abi_major: abi::ABI_MAJOR,
    abi_minor: abi::ABI_MINOR,
    reserved0: 0,
    set_error,
    log,
    alloc_image,
    set_output,
    parallel_for,
    write_file,
    is_cancelled,
    alloc_image_for_overwrite: Some(alloc_image_for_overwrite),
    reserved: [0; 7],
};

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

unsafe extern "C" fn report(ctx: *mut c_void, _param: RawStr, message: RawStr) {
    // SAFETY: `ctx` is the `Option<String>` of `check`, alive for the call.
    let slot = unsafe { &mut *(ctx as *mut Option<String>) };
    // SAFETY: the plugin passes a valid string.
    *slot = Some(unsafe { message.to_string_lossy() });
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
    let encoded: Vec<_> = all_params.iter().map(|(_, v)| value::encode(v)).collect();
    let raw_params: Vec<RawParam> = all_params
        .iter()
        .zip(&encoded)
        .map(|((name, _), enc)| RawParam {
            name: RawStr::borrow(name),
            value: *enc.raw(),
        })
        .collect();
    let data_inputs: Vec<Option<value::Encoded<'_>>> = schema
        .inputs
        .iter()
        .map(|port| match inputs.iter().find(|(p, _)| *p == port.name) {
            Some((_, TestInput::Data(v))) => Some(value::encode(v)),
            _ => None,
        })
        .collect();
    let raw_inputs: Vec<RawValue> = schema
        .inputs
        .iter()
        .zip(&data_inputs)
        .map(
            |(port, enc)| match (inputs.iter().find(|(p, _)| *p == port.name), enc) {
                (Some((_, TestInput::Image(img))), _) => {
                    let mut v = RawValue::none();
                    v.kind = abi::value_kind::IMAGE;
                    v.image = raw_image(img);
                    v
                }
                (_, Some(enc)) => *enc.raw(),
                _ => RawValue::none(),
            },
        )
        .collect();
    let user = &target as *const Local<'_> as *const c_void;

    // The validator's question first: does the operator accept these
    // parameters with these inputs connected?
    let connected: Vec<u8> = raw_inputs
        .iter()
        .map(|v| u8::from(v.kind != abi::value_kind::NONE))
        .collect();
    let mut refusal: Option<String> = None;
    let check = RawCheck {
        struct_size: abi::CHECK_SIZE,
        n_params: raw_params.len() as u32,
        n_inputs: connected.len() as u32,
        reserved0: 0,
        params: raw_params.as_ptr(),
        connected: connected.as_ptr(),
        ctx: &mut refusal as *mut Option<String> as *mut c_void,
        report,
        reserved: [0; 4],
    };
    // SAFETY: `user` is `target`, and `check` with everything it points to
    // lives until this returns.
    let code = unsafe { operator::check_trampoline::<Local<'_>>(user, &check) };
    if code != status::OK {
        return Err(OpError::new(
            ErrorKind::from_status(code),
            refusal.unwrap_or_else(|| "the operator refused its parameters".to_string()),
        ));
    }

    let mut ctx = Ctx::default();
    let call = RawCall {
        struct_size: abi::CALL_SIZE,
        n_inputs: raw_inputs.len() as u32,
        n_params: raw_params.len() as u32,
        reserved0: 0,
        inputs: raw_inputs.as_ptr(),
        params: raw_params.as_ptr(),
        max_pixels: 1 << 30,
        host: &HOST,
        ctx: &mut ctx as *mut Ctx as *mut c_void,
        reserved: [0; 4],
    };
    // SAFETY: as above, for `call`.
    let code = unsafe { operator::run_trampoline::<Local<'_>>(user, &call) };
    if code != status::OK {
        return Err(OpError::new(
            ErrorKind::from_status(code),
            ctx.error
                .take()
                .unwrap_or_else(|| "the operator failed without a message".to_string()),
        ));
    }
    let mut out = TestOutputs {
        files: std::mem::take(&mut ctx.files),
        ..Default::default()
    };
    for (index, value) in std::mem::take(&mut ctx.outputs) {
        let name = schema.outputs[index as usize].name.clone();
        let value = match value {
            Ok(v) => v,
            Err(buf) => TestOutput::Image(unpack(buf)),
        };
        out.ports.insert(name, value);
    }
    Ok(out)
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
