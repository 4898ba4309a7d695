//! The scalar DTW kernel: one pair of series, two rows of memory, optional Sakoe-Chiba band,
//! optional early abandoning.
//!
//! This is the reference every other kernel is checked against bit for bit: the batched kernels
//! in [`super::batch`] perform the same floating-point operations in the same order per cell.
//!
//! The local costs of a row are computed first, across the row's columns (independent of each
//! other, so they vectorise: `b` is copied once per call into a dimension-major scratch), then the
//! recurrence runs along the row; the dimension is a constant for `D = 1..=8`. Each cost is still
//! the same sequence of operations as in the definition below.
//!
//! # Definition
//! With `c(i, j) = sum_d (a[i][d] - b[j][d])^2`, evaluated as `t_0 * t_0` for the first dimension
//! and then one fused multiply-add `fma(t_d, t_d, s)` per further dimension in dimension order
//! (`t_d = a[i][d] - b[j][d]`; one rounding per step), and `D(-1, -1) = 0`,
//! `D(-1, j) = D(i, -1) = inf` otherwise,
//!
//! `D(i, j) = c(i, j) + min(min(D(i-1, j), D(i-1, j-1)), D(i, j-1))`
//!
//! and the kernel returns the squared cost `D(n-1, m-1)`; the DTW distance is its square root.
//! `min` is exact whatever the order of its arguments (all values are `+0.0`, positive or `inf`,
//! never NaN or `-0.0`); the order is chosen so that the dependency on the left neighbour comes
//! last (shorter latency chain along a row).
//!
//! # Band (a change of definition)
//! With `band = Some(w)` only cells with `|i - j| <= w_eff` are allowed, where
//! `w_eff = max(w, |n - m|)`. Widening the band to `|n - m|` guarantees that the final cell and a
//! path to it exist for series of different lengths (otherwise the banded distance would be
//! infinite). Consequences: `w = 0` on equal lengths is the Euclidean distance of the stacked
//! points; any `w >= max(n, m) - 1` is the unbanded DTW. A banded DTW is an upper bound of the
//! unbanded one and, in general, a different number: it is not what Algorithm 2 or dtaidistance's
//! defaults compute.
//!
//! # Early abandoning (exact)
//! Every warping path visits every row, local costs are `>= 0`, and `fl(c + x) >= x` for
//! `c >= 0`, so every cell of row `i + 1` is `>=` the minimum of row `i` (by induction along the
//! row), in floating point as well as in exact arithmetic. Hence once the minimum of a whole row
//! exceeds `max_squared_cost`, the final squared cost does too, and the kernel may stop:
//! `Abandoned { row_min }` carries that row minimum as a lower bound of the result. Only every
//! `ABANDON_EVERY`-th row (8) is tested (which is still exact, and cheaper); the last row
//! is not checked (its end is the exact result, returned as such).
//!
//! Which rows are checked depends on the orientation: the row minima of `(a, b)` and of `(b, a)`
//! are different bounds, so the two may abandon at different places (both correctly). The
//! batched kernel puts the candidates on the rows, like this kernel called as
//! `(candidate, query)`, and then abandons at exactly the same row.

use super::{Outcome, min2, tests_row};

/// Squared DTW cost of `a` (rows) against `b` (columns), both row-major with `dims` values per
/// point, non-empty and of whole points (checked by the callers).
///
/// With `ABANDON`, stops with [`Outcome::Abandoned`] as soon as the minimum of a row exceeds
/// `max_squared_cost` (`f64::INFINITY` never stops). `rows` is scratch space, reused between
/// calls to avoid allocating.
///
/// On x86-64 CPUs with FMA this runs a copy compiled with the `fma` target feature (one
/// instruction per fused multiply-add); elsewhere the same code, where `f64::mul_add` is the
/// hardware instruction (aarch64) or the C library's correctly rounded `fma` (x86-64 without
/// FMA: the same numbers, more slowly).
pub(crate) fn squared_cost<const ABANDON: bool>(
    a: &[f64],
    b: &[f64],
    dims: usize,
    band: Option<usize>,
    max_squared_cost: f64,
    rows: &mut Vec<f64>,
) -> Outcome {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports FMA (checked on the line above).
        return unsafe { squared_cost_fma::<ABANDON>(a, b, dims, band, max_squared_cost, rows) };
    }
    by_dims::<ABANDON>(a, b, dims, band, max_squared_cost, rows)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
fn squared_cost_fma<const ABANDON: bool>(
    a: &[f64],
    b: &[f64],
    dims: usize,
    band: Option<usize>,
    max_squared_cost: f64,
    rows: &mut Vec<f64>,
) -> Outcome {
    by_dims::<ABANDON>(a, b, dims, band, max_squared_cost, rows)
}

/// The kernel with the dimension as a constant for 1..=8 (unrolled cost) or read at run time.
#[inline(always)]
fn by_dims<const ABANDON: bool>(
    a: &[f64],
    b: &[f64],
    dims: usize,
    band: Option<usize>,
    max_squared_cost: f64,
    rows: &mut Vec<f64>,
) -> Outcome {
    let t = max_squared_cost;
    match dims {
        1 => squared_cost_impl::<ABANDON, 1>(a, b, dims, band, t, rows),
        2 => squared_cost_impl::<ABANDON, 2>(a, b, dims, band, t, rows),
        3 => squared_cost_impl::<ABANDON, 3>(a, b, dims, band, t, rows),
        4 => squared_cost_impl::<ABANDON, 4>(a, b, dims, band, t, rows),
        5 => squared_cost_impl::<ABANDON, 5>(a, b, dims, band, t, rows),
        6 => squared_cost_impl::<ABANDON, 6>(a, b, dims, band, t, rows),
        7 => squared_cost_impl::<ABANDON, 7>(a, b, dims, band, t, rows),
        8 => squared_cost_impl::<ABANDON, 8>(a, b, dims, band, t, rows),
        _ => squared_cost_impl::<ABANDON, 0>(a, b, dims, band, t, rows),
    }
}

/// `DIMS > 0`: the dimension as a constant (must equal `dims`); `DIMS = 0`: `dims` at run time.
#[inline(always)]
fn squared_cost_impl<const ABANDON: bool, const DIMS: usize>(
    a: &[f64],
    b: &[f64],
    dims: usize,
    band: Option<usize>,
    max_squared_cost: f64,
    rows: &mut Vec<f64>,
) -> Outcome {
    let dims = if DIMS == 0 { dims } else { DIMS };
    let n = a.len() / dims;
    let m = b.len() / dims;
    if n == 0 || m == 0 {
        // Unreachable through the public API (inputs are checked); no path, infinite cost.
        return Outcome::Finished(f64::INFINITY);
    }
    let band = band.map(|w| w.max(n.abs_diff(m)));
    // Scratch: two rows of m + 1 entries (entry j + 1 holds column j, entry 0 is column -1), the
    // local costs of the current row (m), and `b` transposed to dimension-major (`m * dims`,
    // value d of point j at `d * m + j`) so that the costs of a row vectorise across columns.
    rows.clear();
    rows.resize(2 * (m + 1) + m + m * dims, f64::INFINITY);
    let (two_rows, rest) = rows.split_at_mut(2 * (m + 1));
    let (costs, bt) = rest.split_at_mut(m);
    for (j, q) in b.chunks_exact(dims).enumerate() {
        for (d, &x) in q.iter().enumerate() {
            if let Some(slot) = bt.get_mut(d * m + j) {
                *slot = x;
            }
        }
    }
    let (mut prev, mut cur) = two_rows.split_at_mut(m + 1);
    // The virtual row -1: D(-1, -1) = 0, everything else infinite.
    prev[0] = 0.0;
    for (i, p) in a.chunks_exact(dims).enumerate() {
        let (lo, hi) = match band {
            None => (0, m - 1),
            Some(w) => (i.saturating_sub(w), i.saturating_add(w).min(m - 1)),
        };
        // The local costs of columns lo..=hi: `t * t` for the first dimension, then one fused
        // multiply-add per dimension (the definition above), each column independent.
        let cs = &mut costs[lo..=hi];
        for (d, (&pd, col)) in p.iter().zip(bt.chunks_exact(m)).enumerate() {
            let col = &col[lo..=hi];
            if d == 0 {
                for (c, &x) in cs.iter_mut().zip(col) {
                    let t = pd - x;
                    *c = t * t;
                }
            } else {
                for (c, &x) in cs.iter_mut().zip(col) {
                    let t = pd - x;
                    *c = t.mul_add(t, *c);
                }
            }
        }
        // Column lo - 1 of this row is outside the band (or is column -1): infinite. The next
        // row may read it as its diagonal neighbour.
        cur[lo] = f64::INFINITY;
        let mut left = f64::INFINITY;
        let ups = prev.get(lo..=hi + 1).unwrap_or(&[]).windows(2);
        let outs = cur.get_mut(lo + 1..=hi + 1).unwrap_or(&mut []);
        for ((&c, up_diag), out) in cs.iter().zip(ups).zip(outs) {
            let (diag, up) = (up_diag[0], up_diag[1]);
            let v = c + min2(min2(up, diag), left);
            *out = v;
            left = v;
        }
        // Only every `ABANDON_EVERY`-th row is tested, never the last one (its end is the exact
        // result, which is returned instead).
        if ABANDON && tests_row(i, n) {
            let row_min = cur
                .get(lo + 1..=hi + 1)
                .unwrap_or(&[])
                .iter()
                .fold(f64::INFINITY, |m, &v| min2(m, v));
            if row_min > max_squared_cost {
                return Outcome::Abandoned { row_min };
            }
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    Outcome::Finished(prev[m])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn sq(a: &[f64], b: &[f64], dims: usize, band: Option<usize>) -> f64 {
        match squared_cost::<false>(a, b, dims, band, f64::INFINITY, &mut Vec::new()) {
            Outcome::Finished(x) => x,
            Outcome::Abandoned { .. } => unreachable!(),
        }
    }

    #[test]
    fn library_fma_copy_is_identical() {
        // The copy that CPUs without FMA run (`f64::mul_add` through the C library) gives the
        // same numbers as the one this CPU selects.
        let mut x = 0.61_f64;
        let mut next = || {
            x = (x * 3.9 * (1.0 - x)).clamp(0.01, 0.99);
            x * 10.0 - 5.0
        };
        for dims in [1, 2, 8, 11] {
            let a: Vec<f64> = (0..17 * dims).map(|_| next()).collect();
            let b: Vec<f64> = (0..29 * dims).map(|_| next()).collect();
            for band in [None, Some(3)] {
                let selected = sq(&a, &b, dims, band);
                let library = by_dims::<false>(&a, &b, dims, band, f64::INFINITY, &mut Vec::new());
                assert_eq!(library, Outcome::Finished(selected), "dims {dims}");
            }
        }
    }

    #[test]
    fn hand_computed_1d() {
        // a = [0, 1, 2], b = [0, 2]. Local costs (a_i - b_j)^2:
        //        b=0  b=2
        // a=0     0    4
        // a=1     1    1
        // a=2     4    0
        // Accumulated: row 0: 0, 4; row 1: 1, 1 + min(4, 0, 1) = 1; row 2: 5, 0 + min(1, 1, 5) = 1.
        assert_eq!(sq(&[0.0, 1.0, 2.0], &[0.0, 2.0], 1, None), 1.0);
        assert_eq!(sq(&[0.0, 2.0], &[0.0, 1.0, 2.0], 1, None), 1.0);
    }

    #[test]
    fn hand_computed_2d() {
        // a = [(0,0), (1,1)], b = [(0,1)]: c = 1, then 1 + 1 = 2.
        assert_eq!(sq(&[0.0, 0.0, 1.0, 1.0], &[0.0, 1.0], 2, None), 2.0);
    }

    #[test]
    fn band_zero_is_euclidean_on_equal_lengths() {
        let a = [0.0, 3.0, 1.0, 4.0];
        let b = [1.0, 1.0, 5.0, 9.0];
        let euclid: f64 = a.iter().zip(&b).map(|(x, y)| (x - y) * (x - y)).sum();
        assert_eq!(sq(&a, &b, 1, Some(0)), euclid);
        assert!(sq(&a, &b, 1, None) <= euclid);
    }

    #[test]
    fn band_is_widened_for_unequal_lengths() {
        // |n - m| = 3 > w = 0: the band becomes 3 and a path exists.
        let a = [0.0, 1.0, 2.0, 3.0, 4.0];
        let b = [0.0, 4.0];
        let banded = sq(&a, &b, 1, Some(0));
        assert!(banded.is_finite());
        assert_eq!(banded, sq(&a, &b, 1, Some(3)));
        assert_eq!(sq(&a, &b, 1, Some(4)), sq(&a, &b, 1, None));
    }

    #[test]
    fn abandons_only_above_threshold() {
        let a = [0.0, 1.0, 2.0];
        let b = [0.0, 2.0];
        let mut rows = Vec::new();
        // Final cost 1; row minima are 0, 1, 1; three rows: none is tested.
        assert_eq!(
            squared_cost::<true>(&a, &b, 1, None, 1.0, &mut rows),
            Outcome::Finished(1.0)
        );
        assert_eq!(
            squared_cost::<true>(&a, &b, 1, None, 0.5, &mut rows),
            Outcome::Finished(1.0)
        );
    }

    #[test]
    fn abandons_on_every_eighth_row() {
        // 20 rows of 0 against two columns of 10: every cell costs 100 and the minimum of row i
        // is 100 (i + 1); the final cost is 2000. Rows 7 and 15 are tested (not 19, the last).
        let a = [0.0; 20];
        let b = [10.0, 10.0];
        let mut rows = Vec::new();
        let run =
            |budget: f64, rows: &mut Vec<f64>| squared_cost::<true>(&a, &b, 1, None, budget, rows);
        assert_eq!(run(750.0, &mut rows), Outcome::Abandoned { row_min: 800.0 });
        assert_eq!(
            run(850.0, &mut rows),
            Outcome::Abandoned { row_min: 1600.0 }
        );
        assert_eq!(run(1999.0, &mut rows), Outcome::Finished(2000.0));
        assert_eq!(run(f64::INFINITY, &mut rows), Outcome::Finished(2000.0));
    }
}
