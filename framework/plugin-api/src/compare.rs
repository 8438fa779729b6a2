//! Exact comparisons of `f32` pixels with `f64` thresholds.
//!
//! Parameters are `f64` and pixels often `f32`. Converting every pixel to
//! `f64` to compare it is exact but keeps the loop from running in `f32`
//! vector lanes; rounding the threshold to `f32` is fast but decides the
//! pixels next to it wrongly. [`f32_ceil`] gives the one `f32` bound that
//! decides every `f32` value exactly as the `f64` comparison would, so a
//! kernel compares in `f32` and keeps the `f64` answer.

/// The smallest `f32` above `x`, for `x` neither `+inf` nor NaN (`-inf`
/// gives `f32::MIN`, either zero the smallest positive subnormal).
pub fn next_up(x: f32) -> f32 {
    if x == 0.0 {
        f32::from_bits(1)
    } else if x > 0.0 {
        f32::from_bits(x.to_bits() + 1)
    } else {
        f32::from_bits(x.to_bits() - 1)
    }
}

/// The smallest `f32` that is `>= e`. For every `f32` value `v`,
/// `v >= f32_ceil(e)` exactly when `f64::from(v) >= e`, and so `v <
/// f32_ceil(e)` exactly when `f64::from(v) < e`: a smaller `f32` is below
/// `e`, since `f32_ceil(e)` is the smallest not below it, and a larger or
/// equal one is at least `e`. A NaN `e` gives NaN, for which both
/// comparisons are false, as in `f64`; beyond `f32`'s range it gives
/// `±inf` or `f32::MIN`.
pub fn f32_ceil(e: f64) -> f32 {
    let f = e as f32; // nearest, possibly below `e`
    if f64::from(f) < e {
        next_up(f)
    } else {
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bound_decides_every_value_near_it_as_f64_does() {
        let thresholds = [
            0.0,
            -0.0,
            1e-50,
            -1e-50,
            f64::from(f32::from_bits(1)) / 2.0,
            0.1,
            -0.1,
            1.0 / 3.0,
            255.5,
            1e30,
            f64::from(f32::MAX),
            f64::from(f32::MAX) * 1.000_000_1,
            -f64::from(f32::MAX) * 1.000_000_1,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for e in thresholds {
            let c = f32_ceil(e);
            let near = e as f32;
            let mut values = vec![
                0.0,
                -0.0,
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::NAN,
                f32::MAX,
                f32::MIN,
            ];
            for k in -3i32..=3 {
                values.push(f32::from_bits(near.to_bits().wrapping_add(k as u32)));
                values.push(f32::from_bits(c.to_bits().wrapping_add(k as u32)));
            }
            for v in values {
                assert_eq!(v < c, f64::from(v) < e, "v {v:e} e {e:e} bound {c:e}");
                assert_eq!(v >= c, f64::from(v) >= e, "v {v:e} e {e:e} bound {c:e}");
            }
        }
    }
}
