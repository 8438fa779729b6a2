//! The in-row min-plus scans `a[x] = min_q a[q] + |x − q|` (one direction
//! at a time): by doubling for city-block rows ([`prefix_minplus`]), and
//! sparse, chunk by chunk, for the chamfer scans ([`prefix_minplus_sparse`]).
//!
//! A plain scan carries a serial dependency from pixel to pixel. Doubling
//! turns it into a few whole-row vector passes (as many as the distances
//! need); the chamfer rows are already almost consistent, so there a
//! vectorized test per chunk finds the few chunks that need a serial scan.

use super::lane::Lane;

/// The largest value of a slice (vectorized).
#[inline]
fn max_of<L: Lane>(a: &[L]) -> L {
    a.iter().fold(L::of(0), |m, &v| m.max(v))
}

/// `a[x] = min_{q ≤ x} a[q] + (x − q)` (saturating), in place, by doubling
/// (Hillis–Steele): after the pass with stride `s` every `q` with
/// `x − q < 2s` is accounted for, and the passes stop as soon as no value
/// exceeds the cost of the nearest `q` not yet seen. `O(n log d)` for
/// distances up to `d`, every pass a vectorized whole-row loop. `tmp` holds
/// at least `a.len()` values.
pub(crate) fn prefix_minplus<L: Lane>(a: &mut [L], tmp: &mut [L]) {
    minplus::<L, false>(a, tmp)
}

/// `a[x] = min_{q ≥ x} a[q] + (q − x)`, as [`prefix_minplus`].
pub(crate) fn suffix_minplus<L: Lane>(a: &mut [L], tmp: &mut [L]) {
    minplus::<L, true>(a, tmp)
}

fn minplus<L: Lane, const SUFFIX: bool>(a: &mut [L], tmp: &mut [L]) {
    let n = a.len();
    let tmp = &mut tmp[..n];
    let mut max = max_of(a);
    let (mut s, mut in_tmp) = (1usize, false);
    // `covered`: every q within covered of x is accounted for.
    let mut covered = 0usize;
    while s < n && L::of(covered + 1) < max {
        let add = L::of(s);
        let (src, dst): (&[L], &mut [L]) = if in_tmp {
            (&*tmp, &mut *a)
        } else {
            (&*a, &mut *tmp)
        };
        let mut m = L::of(0);
        if SUFFIX {
            dst[n - s..].copy_from_slice(&src[n - s..]);
            for ((o, &v), &u) in dst[..n - s].iter_mut().zip(&src[..n - s]).zip(&src[s..]) {
                let r = v.min(u.sat_add(add));
                *o = r;
                m = m.max(r);
            }
            m = m.max(max_of(&src[n - s..]));
        } else {
            dst[..s].copy_from_slice(&src[..s]);
            for ((o, &v), &u) in dst[s..].iter_mut().zip(&src[s..]).zip(&src[..n - s]) {
                let r = v.min(u.sat_add(add));
                *o = r;
                m = m.max(r);
            }
            m = m.max(max_of(&src[..s]));
        }
        max = m;
        in_tmp = !in_tmp;
        covered = 2 * s - 1;
        s *= 2;
    }
    if in_tmp {
        a.copy_from_slice(tmp);
    }
}

/// Pixels per chunk of the sparse min-plus scans.
const SPARSE_CHUNK: usize = 64;

/// [`prefix_minplus`] for rows that already satisfy `a[x] ≤ a[x − 1] + 1`
/// almost everywhere: chunk by chunk, a vectorized test finds whether any
/// pixel breaks that rule against its (final) left neighbour; a chunk that
/// breaks nothing is final as it is, and only the others are scanned one
/// pixel at a time. Exact for every input; fast when the breaks are few.
pub(crate) fn prefix_minplus_sparse<L: Lane>(a: &mut [L]) {
    let n = a.len();
    let one = L::of(1);
    let mut x = 1;
    while x < n {
        let end = (x + SPARSE_CHUNK).min(n);
        let broken = a[x..end]
            .iter()
            .zip(&a[x - 1..end - 1])
            .fold(false, |any, (&v, &left)| any | (v > left.sat_add(one)));
        if broken {
            let mut run = a[x - 1];
            for v in &mut a[x..end] {
                run = (*v).min(run.sat_add(one));
                *v = run;
            }
        }
        x = end;
    }
}

/// [`suffix_minplus`] the way [`prefix_minplus_sparse`] does the prefix.
pub(crate) fn suffix_minplus_sparse<L: Lane>(a: &mut [L]) {
    let n = a.len();
    let one = L::of(1);
    let mut end = n.saturating_sub(1);
    while end > 0 {
        let x = end.saturating_sub(SPARSE_CHUNK);
        let broken = a[x..end]
            .iter()
            .zip(&a[x + 1..=end])
            .fold(false, |any, (&v, &right)| any | (v > right.sat_add(one)));
        if broken {
            let mut run = a[end];
            for v in a[x..end].iter_mut().rev() {
                run = (*v).min(run.sat_add(one));
                *v = run;
            }
        }
        end = x;
    }
}
