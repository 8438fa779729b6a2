//! The exact linear scans of the row pass, for the rows the window path
//! does not settle: the lower envelope of parabolas for Euclidean rows
//! (Felzenszwalb & Huttenlocher), the lower envelope of cones for
//! chessboard rows (Meijster, Roerdink & Hesselink), and two plain scans
//! for city-block rows.
//!
//! They cost `O(W)` per row whatever the distances, which bounds the whole
//! transform at `O(N)`; they are branchy, so they run only where the
//! vectorized paths give up. They work in 64-bit integers (`i128` for the
//! parabola crossings), exact for every image the host accepts.

use super::columns::INF;

/// Lower envelope of the parabolas `(x − q)² + g(q)²` over the columns `q`
/// with a finite `g`, sampled at every `x` (Felzenszwalb & Huttenlocher,
/// 2012): `out[x] = min_q (x − q)² + g(q)²`, or `u64::MAX` when no column is
/// finite. The scan is division-free: a parabola is dropped when the next
/// one crosses it no later than it crossed its predecessor, compared by
/// cross-multiplication in `i128`; the crossings of the parabolas that
/// remain are divided out afterwards, independently of each other. Linear
/// time: each column is pushed and popped at most once.
pub(super) fn parabola_envelope(g: &[u32], v: &mut [u32], fv: &mut [i64], out: &mut [u64]) {
    let mut len = 0usize;
    for (u, &gu) in g.iter().enumerate() {
        if gu == INF {
            continue;
        }
        let ui = u as i64;
        // F(q) = g(q)² + q²: the parabola's value at x is F(q) − 2xq + x².
        let fu = i64::from(gu) * i64::from(gu) + ui * ui;
        while len >= 2 {
            let (a, b) = (i64::from(v[len - 2]), i64::from(v[len - 1]));
            let (fa, fb) = (fv[len - 2], fv[len - 1]);
            // Crossings: x(a, b) = (F(b) − F(a)) / 2(b − a), x(b, u) likewise.
            // Drop b when x(b, u) ≤ x(a, b): b is then never strictly lowest.
            let lhs = i128::from(fu - fb) * i128::from(b - a);
            let rhs = i128::from(fb - fa) * i128::from(ui - b);
            if lhs <= rhs {
                len -= 1;
            } else {
                break;
            }
        }
        v[len] = u as u32;
        fv[len] = fu;
        len += 1;
    }
    if len == 0 {
        out.fill(u64::MAX);
        return;
    }
    // Parabola k is the lowest from the first integer at or after its
    // crossing with parabola k − 1 (the crossings increase along the
    // envelope) up to the next one. The divisions are independent of each
    // other, unlike in the scan above, so they overlap.
    let m = out.len() as i64;
    let mut x = 0usize;
    for k in 0..len {
        let end = if k + 1 < len {
            let (a, b) = (i64::from(v[k]), i64::from(v[k + 1]));
            let num = fv[k + 1] - fv[k];
            let den = 2 * (b - a);
            // ceil(num / den), den > 0.
            (num.div_euclid(den) + i64::from(num.rem_euclid(den) != 0)).clamp(0, m) as usize
        } else {
            out.len()
        };
        if end > x {
            let q = i64::from(v[k]);
            let g2 = fv[k] - q * q;
            for (i, o) in out[x..end].iter_mut().enumerate() {
                let dx = (x + i) as i64 - q;
                *o = (g2 + dx * dx) as u64;
            }
            x = end;
        }
    }
}

/// `max(|x − i|, g)`, the chessboard cost at `x` of column `i`.
#[inline(always)]
fn chess_f(x: i64, i: i64, g: i64) -> i64 {
    (x - i).abs().max(g)
}

/// For `i < u`, the largest integer `x` with `chess_f(x, i) ≤ chess_f(x, u)`
/// (Meijster, Roerdink & Hesselink, 2000).
#[inline(always)]
fn chess_sep(i: i64, gi: i64, u: i64, gu: i64) -> i64 {
    if gi <= gu {
        (i + gu).max((i + u) / 2)
    } else {
        (u - gi).min((i + u) / 2)
    }
}

/// Lower envelope of the chessboard cones `max(|x − q|, g(q))` over the
/// columns with a finite `g` (Meijster et al., 2000): `out[x] = min_q ..`,
/// or `u64::MAX` when no column is finite. `s` holds the candidates and `t`
/// where each starts to be the minimum. Linear time.
pub(super) fn chessboard_envelope(g: &[u32], s: &mut [u32], t: &mut [u32], out: &mut [u64]) {
    let m = g.len();
    let mut top: usize = 0; // stack size
    for (u, &gu) in g.iter().enumerate() {
        if gu == INF {
            continue;
        }
        let (ui, gui) = (u as i64, i64::from(gu));
        while top > 0 {
            let (tq, sq) = (i64::from(t[top - 1]), s[top - 1] as usize);
            if chess_f(tq, sq as i64, i64::from(g[sq])) > chess_f(tq, ui, gui) {
                top -= 1;
            } else {
                break;
            }
        }
        if top == 0 {
            s[0] = u as u32;
            t[0] = 0;
            top = 1;
        } else {
            let sq = s[top - 1] as usize;
            let w = 1 + chess_sep(sq as i64, i64::from(g[sq]), ui, gui);
            if w < m as i64 {
                s[top] = u as u32;
                t[top] = w as u32;
                top += 1;
            }
        }
    }
    if top == 0 {
        out.fill(u64::MAX);
        return;
    }
    for x in (0..m).rev() {
        let q = s[top - 1] as usize;
        out[x] = chess_f(x as i64, q as i64, i64::from(g[q])) as u64;
        if x as u32 == t[top - 1] {
            top -= 1;
        }
    }
}

/// City block along a row: `out[x] = min_q |x − q| + g(q)`, two scans.
pub(super) fn cityblock_scan(g: &[u32], out: &mut [u64]) {
    let mut run = u64::MAX;
    for (o, &v) in out.iter_mut().zip(g) {
        let v = if v == INF { u64::MAX } else { u64::from(v) };
        run = v.min(run.saturating_add(1));
        *o = run;
    }
    run = u64::MAX;
    for o in out.iter_mut().rev() {
        run = (*o).min(run.saturating_add(1));
        *o = run;
    }
}
