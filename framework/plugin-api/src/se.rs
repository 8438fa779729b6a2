//! Structuring elements (SE), shared by every morphology operator.
//!
//! The grammar lives here, in the plugin API, so that the host validates an
//! SE with exactly the parser the operator will use: `square:n`, `rect:WxH`,
//! `cross:n` (odd sizes), `disk:r` (the Euclidean disk `dx² + dy² ≤ r²`), or
//! an explicit 0/1 matrix with odd sides. The origin is the centre.

use crate::value::Value;

/// Largest side of a structuring element (pixels).
pub const MAX_SE_SIDE: usize = 4095;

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
    pub fn rect(width: usize, height: usize) -> Result<Self, String> {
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
    pub fn cross(n: usize) -> Result<Self, String> {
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
    pub fn disk(r: usize) -> Result<Self, String> {
        if 2 * r + 1 > MAX_SE_SIDE {
            return Err(format!(
                "disk radius {r} is too large (at most {})",
                MAX_SE_SIDE / 2
            ));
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
    pub fn from_mask(width: usize, height: usize, mask: Vec<bool>) -> Result<Self, String> {
        check_side(width, "matrix width")?;
        check_side(height, "matrix height")?;
        if mask.len() != width * height {
            return Err("matrix rows have different lengths".to_string());
        }
        if !mask.iter().any(|&b| b) {
            return Err("matrix has no 1 entry".to_string());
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
    pub fn parse(value: &Value) -> Result<Self, String> {
        match value {
            Value::Str(s) => Self::parse_str(s),
            Value::List(rows) => {
                let height = rows.len();
                let mut width = None;
                let mut mask = Vec::new();
                for row in rows {
                    let row = row
                        .as_list()
                        .ok_or_else(|| "a matrix SE is a list of rows of 0 and 1".to_string())?;
                    match width {
                        None => width = Some(row.len()),
                        Some(w) if w != row.len() => {
                            return Err("matrix rows have different lengths".to_string())
                        }
                        _ => {}
                    }
                    for cell in row {
                        match cell.as_i64() {
                            Some(0) => mask.push(false),
                            Some(1) => mask.push(true),
                            _ => return Err(format!("matrix entries must be 0 or 1, found {cell}")),
                        }
                    }
                }
                Self::from_mask(width.unwrap_or(0), height, mask)
            }
            other => Err(format!(
                "expected a string such as \"square:3\" or a 0/1 matrix, found a {}",
                other.type_name()
            )),
        }
    }

    fn parse_str(s: &str) -> Result<Self, String> {
        let (kind, arg) = s
            .split_once(':')
            .ok_or_else(|| format!("\"{s}\" is not an SE: write square:n, rect:WxH, cross:n or disk:r"))?;
        let number = |t: &str| -> Result<usize, String> {
            t.trim()
                .parse::<usize>()
                .map_err(|_| format!("\"{t}\" in \"{s}\" is not a non-negative integer"))
        };
        match kind.trim() {
            "square" => {
                let n = number(arg)?;
                Self::rect(n, n)
            }
            "rect" => {
                let (w, h) = arg
                    .split_once(['x', 'X'])
                    .ok_or_else(|| format!("\"{s}\": write rect:WxH, e.g. rect:3x7"))?;
                Self::rect(number(w)?, number(h)?)
            }
            "cross" => Self::cross(number(arg)?),
            "disk" => Self::disk(number(arg)?),
            other => Err(format!(
                "unknown SE shape \"{other}\": expected square, rect, cross or disk"
            )),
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

fn check_side(n: usize, what: &str) -> Result<(), String> {
    if n == 0 || n % 2 == 0 {
        return Err(format!("SE {what} must be odd and at least 1, got {n}"));
    }
    if n > MAX_SE_SIDE {
        return Err(format!("SE {what} {n} is too large (at most {MAX_SE_SIDE})"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn se(s: &str) -> Result<StructuringElement, String> {
        StructuringElement::parse(&Value::Str(s.into()))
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
