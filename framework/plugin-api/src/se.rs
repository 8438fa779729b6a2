//! Structuring elements (SE), shared by every morphology operator.
//!
//! The grammar lives here, in the plugin API, so that the host validates an
//! SE with exactly the parser the operator will use: `square:n`, `rect:WxH`,
//! `cross:n` (odd sizes), `disk:r` (the Euclidean disk `dx² + dy² ≤ r²`), or
//! an explicit 0/1 matrix with odd sides. The origin is the centre.

use crate::value::Value;

/// Largest side of a structuring element (pixels).
pub const MAX_SE_SIDE: usize = 4095;

/// Why a structuring element was refused. Its `Display` is the message users
/// see (after ``parameter `se`: ``).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum SeError {
    /// A side (`width`, `height`, `size`, `matrix width`, ...) is even or zero.
    EvenSide {
        /// Which side.
        what: &'static str,
        /// The size given.
        got: usize,
    },
    /// A side is larger than [`MAX_SE_SIDE`].
    TooLarge {
        /// Which side.
        what: &'static str,
        /// The size given.
        got: usize,
    },
    /// A disk radius whose diameter exceeds [`MAX_SE_SIDE`].
    DiskTooLarge {
        /// The radius given.
        radius: usize,
    },
    /// The rows of a matrix have different lengths.
    RaggedMatrix,
    /// A matrix without a single 1.
    EmptyMatrix,
    /// A matrix row that is not a list.
    RowNotAList,
    /// A matrix entry other than 0 or 1 (as written).
    BadEntry(String),
    /// Text without a `shape:` prefix.
    NotAShape(String),
    /// A size that is not a non-negative integer: the token and the whole text.
    NotANumber {
        /// The offending token.
        token: String,
        /// The whole SE text.
        text: String,
    },
    /// `rect:` without `WxH`.
    BadRect(String),
    /// A shape name other than square, rect, cross or disk.
    UnknownShape(String),
    /// A value that is neither a string nor a list (its TOML type name).
    WrongType(&'static str),
}

impl std::fmt::Display for SeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SeError::EvenSide { what, got } => write!(f, "SE {what} must be odd and at least 1, got {got}"),
            SeError::TooLarge { what, got } => {
                write!(f, "SE {what} {got} is too large (at most {MAX_SE_SIDE})")
            }
            SeError::DiskTooLarge { radius } => write!(
                f,
                "disk radius {radius} is too large (at most {})",
                MAX_SE_SIDE / 2
            ),
            SeError::RaggedMatrix => f.write_str("matrix rows have different lengths"),
            SeError::EmptyMatrix => f.write_str("matrix has no 1 entry"),
            SeError::RowNotAList => f.write_str("a matrix SE is a list of rows of 0 and 1"),
            SeError::BadEntry(cell) => write!(f, "matrix entries must be 0 or 1, found {cell}"),
            SeError::NotAShape(s) => {
                write!(
                    f,
                    "\"{s}\" is not an SE: write square:n, rect:WxH, cross:n or disk:r"
                )
            }
            SeError::NotANumber { token, text } => {
                write!(f, "\"{token}\" in \"{text}\" is not a non-negative integer")
            }
            SeError::BadRect(s) => write!(f, "\"{s}\": write rect:WxH, e.g. rect:3x7"),
            SeError::UnknownShape(s) => {
                write!(
                    f,
                    "unknown SE shape \"{s}\": expected square, rect, cross or disk"
                )
            }
            SeError::WrongType(found) => write!(
                f,
                "expected a string such as \"square:3\" or a 0/1 matrix, found {} {found}",
                crate::params::article(found)
            ),
        }
    }
}

impl std::error::Error for SeError {}

/// The shape an SE was written as; kernels use it to pick a fast path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SeShape {
    /// A full `width × height` rectangle (`square:n`, `rect:WxH`).
    Rect {
        /// Columns (odd).
        width: usize,
        /// Rows (odd).
        height: usize,
    },
    /// A plus sign of size `n` (odd).
    Cross {
        /// Arm-to-arm size.
        n: usize,
    },
    /// The Euclidean disk of radius `r`.
    Disk {
        /// Radius in pixels.
        r: usize,
    },
    /// An explicit matrix.
    Matrix,
}

/// A flat structuring element: a `width × height` 0/1 mask with its origin
/// at the centre.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StructuringElement {
    width: usize,
    height: usize,
    mask: Vec<bool>,
    shape: SeShape,
}

impl StructuringElement {
    /// A full rectangle.
    pub fn rect(width: usize, height: usize) -> Result<Self, SeError> {
        check_side(width, "width")?;
        check_side(height, "height")?;
        Ok(StructuringElement {
            width,
            height,
            mask: vec![true; width * height],
            shape: SeShape::Rect { width, height },
        })
    }

    /// A plus-shaped SE of size `n`.
    pub fn cross(n: usize) -> Result<Self, SeError> {
        check_side(n, "size")?;
        let c = n / 2;
        let mask = (0..n * n).map(|i| i / n == c || i % n == c).collect();
        Ok(StructuringElement {
            width: n,
            height: n,
            mask,
            shape: SeShape::Cross { n },
        })
    }

    /// The Euclidean disk of radius `r`: offsets with `dx² + dy² ≤ r²`.
    pub fn disk(r: usize) -> Result<Self, SeError> {
        if r > MAX_SE_SIDE / 2 {
            return Err(SeError::DiskTooLarge { radius: r });
        }
        let n = 2 * r + 1;
        let r2 = (r * r) as i64;
        let c = r as i64;
        let mask = (0..n * n)
            .map(|i| {
                let dy = (i / n) as i64 - c;
                let dx = (i % n) as i64 - c;
                dx * dx + dy * dy <= r2
            })
            .collect();
        Ok(StructuringElement {
            width: n,
            height: n,
            mask,
            shape: SeShape::Disk { r },
        })
    }

    /// An explicit mask, row-major.
    pub fn from_mask(width: usize, height: usize, mask: Vec<bool>) -> Result<Self, SeError> {
        check_side(width, "matrix width")?;
        check_side(height, "matrix height")?;
        if mask.len() != width * height {
            return Err(SeError::RaggedMatrix);
        }
        if !mask.iter().any(|&b| b) {
            return Err(SeError::EmptyMatrix);
        }
        let shape = if mask.iter().all(|&b| b) {
            SeShape::Rect { width, height }
        } else {
            SeShape::Matrix
        };
        Ok(StructuringElement {
            width,
            height,
            mask,
            shape,
        })
    }

    /// Parses the SE text form (`square:3`) or a 0/1 matrix value.
    pub fn parse(value: &Value) -> Result<Self, SeError> {
        match value {
            Value::Str(s) => Self::parse_str(s),
            Value::List(rows) => {
                let height = rows.len();
                let mut width = None;
                let mut mask = Vec::new();
                for row in rows {
                    let row = row.as_list().ok_or(SeError::RowNotAList)?;
                    match width {
                        None => width = Some(row.len()),
                        Some(w) if w != row.len() => return Err(SeError::RaggedMatrix),
                        _ => {}
                    }
                    for cell in row {
                        match cell.as_i64() {
                            Some(0) => mask.push(false),
                            Some(1) => mask.push(true),
                            _ => return Err(SeError::BadEntry(cell.to_string())),
                        }
                    }
                }
                Self::from_mask(width.unwrap_or(0), height, mask)
            }
            other => Err(SeError::WrongType(other.toml_type_name())),
        }
    }

    fn parse_str(s: &str) -> Result<Self, SeError> {
        let (kind, arg) = s
            .split_once(':')
            .ok_or_else(|| SeError::NotAShape(s.to_string()))?;
        let number = |t: &str| -> Result<usize, SeError> {
            t.trim().parse::<usize>().map_err(|_| SeError::NotANumber {
                token: t.to_string(),
                text: s.to_string(),
            })
        };
        match kind.trim() {
            "square" => {
                let n = number(arg)?;
                Self::rect(n, n)
            }
            "rect" => {
                let (w, h) = arg
                    .split_once(['x', 'X'])
                    .ok_or_else(|| SeError::BadRect(s.to_string()))?;
                Self::rect(number(w)?, number(h)?)
            }
            "cross" => Self::cross(number(arg)?),
            "disk" => Self::disk(number(arg)?),
            other => Err(SeError::UnknownShape(other.to_string())),
        }
    }

    /// The SE as a pipeline writes it: `square:n`, `rect:WxH`, `cross:n`,
    /// `disk:r`, or the 0/1 matrix; [`StructuringElement::parse`] reads it
    /// back as the same SE.
    pub fn to_value(&self) -> Value {
        match self.shape {
            SeShape::Rect { width, height } if width == height => Value::Str(format!("square:{width}")),
            SeShape::Rect { width, height } => Value::Str(format!("rect:{width}x{height}")),
            SeShape::Cross { n } => Value::Str(format!("cross:{n}")),
            SeShape::Disk { r } => Value::Str(format!("disk:{r}")),
            SeShape::Matrix => Value::List(
                self.mask
                    .chunks(self.width)
                    .map(|row| Value::List(row.iter().map(|&b| Value::Int(i64::from(b))).collect()))
                    .collect(),
            ),
        }
    }

    /// Columns of the mask.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows of the mask.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The shape it was written as.
    pub fn shape(&self) -> &SeShape {
        &self.shape
    }

    /// Whether the mask covers offset `(dx, dy)` from the origin.
    pub fn contains(&self, dx: isize, dy: isize) -> bool {
        let x = dx + (self.width / 2) as isize;
        let y = dy + (self.height / 2) as isize;
        x >= 0
            && y >= 0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.mask[y as usize * self.width + x as usize]
    }

    /// The covered offsets `(dx, dy)`, row-major.
    pub fn offsets(&self) -> Vec<(isize, isize)> {
        let (cx, cy) = ((self.width / 2) as isize, (self.height / 2) as isize);
        (0..self.width * self.height)
            .filter(|&i| self.mask[i])
            .map(|i| ((i % self.width) as isize - cx, (i / self.width) as isize - cy))
            .collect()
    }

    /// The SE reflected through its origin (`B̌ = { -b : b ∈ B }`).
    pub fn reflected(&self) -> Self {
        let mut mask = self.mask.clone();
        mask.reverse();
        StructuringElement {
            width: self.width,
            height: self.height,
            mask,
            shape: self.shape.clone(),
        }
    }

    /// Whether the SE equals its reflection (true for every named shape).
    pub fn is_symmetric(&self) -> bool {
        self.mask.iter().eq(self.mask.iter().rev())
    }
}

fn check_side(n: usize, what: &'static str) -> Result<(), SeError> {
    if n == 0 || n % 2 == 0 {
        return Err(SeError::EvenSide { what, got: n });
    }
    if n > MAX_SE_SIDE {
        return Err(SeError::TooLarge { what, got: n });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn se(s: &str) -> Result<StructuringElement, String> {
        StructuringElement::parse(&Value::Str(s.into())).map_err(|e| e.to_string())
    }

    #[test]
    fn named_shapes() {
        assert_eq!(se("square:3").unwrap().offsets().len(), 9);
        assert_eq!(se("rect:3x7").unwrap().height(), 7);
        assert_eq!(se("cross:5").unwrap().offsets().len(), 9);
        // r = 1: the 4-neighbourhood plus the centre.
        assert_eq!(se("disk:1").unwrap().offsets().len(), 5);
        assert_eq!(se("disk:3").unwrap().offsets().len(), 29);
    }

    #[test]
    fn even_and_zero_sizes_are_refused() {
        assert!(se("square:4").unwrap_err().contains("odd"));
        assert!(se("square:0").is_err());
        assert!(se("rect:3x2").is_err());
        assert!(se("blob:3").unwrap_err().contains("unknown SE shape"));
        assert!(se("square").is_err());
        assert!(se("square:99999").unwrap_err().contains("too large"));
    }

    #[test]
    fn every_shape_reads_back_from_its_value() {
        let m = StructuringElement::from_mask(3, 1, vec![true, false, true]).unwrap();
        for s in [
            se("square:5").unwrap(),
            se("rect:3x7").unwrap(),
            se("cross:5").unwrap(),
            se("disk:4").unwrap(),
            m,
        ] {
            assert_eq!(StructuringElement::parse(&s.to_value()).unwrap(), s);
        }
    }

    #[test]
    fn matrix_form() {
        let m = Value::List(vec![
            Value::List(vec![0.into(), 1.into(), 0.into()]),
            Value::List(vec![1.into(), 1.into(), 1.into()]),
            Value::List(vec![0.into(), 1.into(), 0.into()]),
        ]);
        let s = StructuringElement::parse(&m).unwrap();
        assert_eq!(s, StructuringElement::cross(3).unwrap().with_shape_matrix());
        assert!(s.is_symmetric());
        let bad = Value::List(vec![Value::List(vec![1.into(), 1.into()])]);
        assert!(StructuringElement::parse(&bad).is_err());
    }

    impl StructuringElement {
        fn with_shape_matrix(mut self) -> Self {
            self.shape = SeShape::Matrix;
            self
        }
    }
}
