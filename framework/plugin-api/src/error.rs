//! How an operator fails: an [`ErrorKind`] that crosses the ABI as a status
//! code, and a message for the user.

use crate::abi::{status, Status};
use crate::schema::PixelFormat;

/// Why an operator failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A parameter value the operator cannot use.
    InvalidParam,
    /// An input the operator cannot use.
    InvalidInput,
    /// An input format the operator does not support.
    UnsupportedFormat,
    /// An allocation failed.
    OutOfMemory,
    /// The host asked to stop.
    Cancelled,
    /// The operator panicked.
    Panic,
    /// A broken invariant.
    Internal,
    /// Reading or writing a file failed.
    Io,
    /// A limit was exceeded.
    Limit,
}

impl ErrorKind {
    /// The ABI status code.
    pub fn status(self) -> Status {
        match self {
            ErrorKind::InvalidParam => status::INVALID_PARAM,
            ErrorKind::InvalidInput => status::INVALID_INPUT,
            ErrorKind::UnsupportedFormat => status::UNSUPPORTED_FORMAT,
            ErrorKind::OutOfMemory => status::OUT_OF_MEMORY,
            ErrorKind::Cancelled => status::CANCELLED,
            ErrorKind::Panic => status::PANIC,
            ErrorKind::Internal => status::INTERNAL,
            ErrorKind::Io => status::IO,
            ErrorKind::Limit => status::LIMIT,
        }
    }

    /// The kind of an ABI status code (unknown codes are `Internal`).
    pub fn from_status(code: Status) -> Self {
        match code {
            status::INVALID_PARAM => ErrorKind::InvalidParam,
            status::INVALID_INPUT => ErrorKind::InvalidInput,
            status::UNSUPPORTED_FORMAT => ErrorKind::UnsupportedFormat,
            status::OUT_OF_MEMORY => ErrorKind::OutOfMemory,
            status::CANCELLED => ErrorKind::Cancelled,
            status::PANIC => ErrorKind::Panic,
            status::IO => ErrorKind::Io,
            status::LIMIT => ErrorKind::Limit,
            _ => ErrorKind::Internal,
        }
    }

    /// A short phrase for messages.
    pub fn describe(self) -> &'static str {
        match self {
            ErrorKind::InvalidParam => "invalid parameter",
            ErrorKind::InvalidInput => "invalid input",
            ErrorKind::UnsupportedFormat => "unsupported format",
            ErrorKind::OutOfMemory => "out of memory",
            ErrorKind::Cancelled => "cancelled",
            ErrorKind::Panic => "panicked",
            ErrorKind::Internal => "internal error",
            ErrorKind::Io => "i/o error",
            ErrorKind::Limit => "limit exceeded",
        }
    }
}

/// An operator error: a kind and a message for the user.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OpError {
    /// What went wrong.
    pub kind: ErrorKind,
    /// Says what and, where possible, how to fix it.
    pub message: String,
}

impl OpError {
    /// An error of any kind.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        OpError {
            kind,
            message: message.into(),
        }
    }

    /// A parameter the operator cannot use.
    pub fn invalid_param(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::InvalidParam, message)
    }

    /// An input the operator cannot use.
    pub fn invalid_input(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::InvalidInput, message)
    }

    /// An input format the operator does not support.
    pub fn unsupported_format(port: &str, format: PixelFormat) -> Self {
        Self::new(
            ErrorKind::UnsupportedFormat,
            format!("input `{port}` is {format}, which this operator does not support"),
        )
    }

    /// A file could not be read or written.
    pub fn io(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Io, message)
    }

    /// A limit was exceeded.
    pub fn limit(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Limit, message)
    }

    /// A broken invariant.
    pub fn internal(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Internal, message)
    }
}

impl std::fmt::Display for OpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.kind.describe(), self.message)
    }
}

impl std::error::Error for OpError {}
