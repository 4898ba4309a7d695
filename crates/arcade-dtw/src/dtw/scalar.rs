//! The scalar DTW kernel: one pair of series, two rows of memory, optional Sakoe-Chiba band,
//! optional early abandoning.
//!
//! This is the reference every other kernel is checked against bit for bit: the batched kernels
//! in [`super::batch`] perform the same floating-point operations in the same order per cell.
//!
//! # Definition
//! With `c(i, j) = sum_d (a[i][d] - b[j][d])^2` (summed in dimension order, no fused
//! multiply-add) and `D(-1, -1) = 0`, `D(-1, j) = D(i, -1) = inf` otherwise,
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
//! `Abandoned { row_min }` carries that row minimum as a lower bound of the result. The last row
//! is not checked (its end is the exact result, returned as such).
//!
//! Which rows are checked depends on the orientation: the row minima of `(a, b)` and of `(b, a)`
//! are different bounds, so the two may abandon at different places (both correctly). The
//! batched kernel puts the candidates on the rows, like this kernel called as
//! `(candidate, query)`, and then abandons at exactly the same row.

use super::{Outcome, min2, sq_dist};

/// Squared DTW cost of `a` (rows) against `b` (columns), both row-major with `dims` values per
/// point, non-empty and of whole points (checked by the callers).
///
/// With `ABANDON`, stops with [`Outcome::Abandoned`] as soon as the minimum of a row exceeds
/// `max_squared_cost` (`f64::INFINITY` never stops). `rows` is scratch space, reused between
/// calls to avoid allocating.
pub(crate) fn squared_cost<const ABANDON: bool>(
    a: &[f64],
    b: &[f64],
    dims: usize,
    band: Option<usize>,
    max_squared_cost: f64,
    rows: &mut Vec<f64>,
) -> Outcome {
    let n = a.len() / dims;
    let m = b.len() / dims;
    if n == 0 || m == 0 {
        // Unreachable through the public API (inputs are checked); no path, infinite cost.
        return Outcome::Finished(f64::INFINITY);
    }
    let band = band.map(|w| w.max(n.abs_diff(m)));
    // Two rows of m + 1 entries; entry j + 1 holds column j, entry 0 is column -1.
    rows.clear();
    rows.resize(2 * (m + 1), f64::INFINITY);
    let (mut prev, mut cur) = rows.split_at_mut(m + 1);
    // The virtual row -1: D(-1, -1) = 0, everything else infinite.
    prev[0] = 0.0;
    for (i, p) in a.chunks_exact(dims).enumerate() {
        let (lo, hi) = match band {
            None => (0, m - 1),
            Some(w) => (i.saturating_sub(w), i.saturating_add(w).min(m - 1)),
        };
        // Column lo - 1 of this row is outside the band (or is column -1): infinite. The next
        // row may read it as its diagonal neighbour.
        cur[lo] = f64::INFINITY;
        let mut left = f64::INFINITY;
        let mut row_min = f64::INFINITY;
        let cols = b.chunks_exact(dims).skip(lo).take(hi + 1 - lo);
        let ups = prev.get(lo..=hi + 1).unwrap_or(&[]).windows(2);
        let outs = cur.get_mut(lo + 1..=hi + 1).unwrap_or(&mut []);
        for ((q, up_diag), out) in cols.zip(ups).zip(outs) {
            let (diag, up) = (up_diag[0], up_diag[1]);
            let v = sq_dist(p, q) + min2(min2(up, diag), left);
            *out = v;
            left = v;
            if ABANDON {
                row_min = min2(row_min, v);
            }
        }
        // The last row needs no check: its end is the exact result, which is returned instead.
        if ABANDON && i + 1 < n && row_min > max_squared_cost {
            return Outcome::Abandoned { row_min };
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
        // Final cost 1; row minima are 0, 1, 1.
        assert_eq!(
            squared_cost::<true>(&a, &b, 1, None, 1.0, &mut rows),
            Outcome::Finished(1.0)
        );
        assert_eq!(
            squared_cost::<true>(&a, &b, 1, None, 0.5, &mut rows),
            Outcome::Abandoned { row_min: 1.0 }
        );
    }
}
