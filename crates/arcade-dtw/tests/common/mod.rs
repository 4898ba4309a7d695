//! Helpers shared by the integration tests: seeded random data and an independent, naive DTW.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random walk of `len` points in `dims` dimensions (steps uniform in [-1, 1]), row-major.
pub fn random_walk(rng: &mut ChaCha8Rng, len: usize, dims: usize) -> Vec<f64> {
    let mut pos = vec![0.0; dims];
    let mut out = Vec::with_capacity(len * dims);
    for _ in 0..len {
        for p in pos.iter_mut() {
            *p += rng.random_range(-1.0..1.0);
        }
        out.extend_from_slice(&pos);
    }
    out
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// The local cost as the crate defines it bit for bit: `t_0 * t_0`, then `fma(t_d, t_d, s)` for
/// the further dimensions in order (`t_d = a_d - b_d`).
pub fn fused_cost(a: &[f64], b: &[f64]) -> f64 {
    let mut s = 0.0;
    for (d, (x, y)) in a.iter().zip(b).enumerate() {
        let t = x - y;
        s = if d == 0 { t * t } else { t.mul_add(t, s) };
    }
    s
}

/// The local cost with separate multiplications and additions (what dtaidistance and a plain
/// loop compute): agrees with [`fused_cost`] to a few ulps, not bit for bit.
pub fn unfused_cost(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let t = x - y;
            t * t
        })
        .sum()
}

/// The textbook full-matrix DTW (O(nm) memory, explicit boundary cases), written independently
/// of the crate, with the crate's local cost ([`fused_cost`]): returns the accumulated squared
/// cost.
pub fn naive_squared(a: &[f64], b: &[f64], dims: usize) -> f64 {
    naive_squared_with(a, b, dims, fused_cost)
}

/// [`naive_squared`] with another local cost function.
pub fn naive_squared_with(
    a: &[f64],
    b: &[f64],
    dims: usize,
    local: fn(&[f64], &[f64]) -> f64,
) -> f64 {
    let n = a.len() / dims;
    let m = b.len() / dims;
    let cost = |i: usize, j: usize| -> f64 {
        local(&a[i * dims..(i + 1) * dims], &b[j * dims..(j + 1) * dims])
    };
    let mut acc = vec![vec![0.0f64; m]; n];
    for i in 0..n {
        for j in 0..m {
            let c = cost(i, j);
            acc[i][j] = match (i, j) {
                (0, 0) => c,
                (0, _) => c + acc[0][j - 1],
                (_, 0) => c + acc[i - 1][0],
                _ => c + acc[i - 1][j].min(acc[i][j - 1]).min(acc[i - 1][j - 1]),
            };
        }
    }
    acc[n - 1][m - 1]
}

/// Naive banded DTW with the crate's documented band rule: |i - j| <= max(w, |n - m|).
pub fn naive_banded_squared(a: &[f64], b: &[f64], dims: usize, w: usize) -> f64 {
    let n = a.len() / dims;
    let m = b.len() / dims;
    let w = w.max(n.abs_diff(m));
    let inf = f64::INFINITY;
    let mut acc = vec![vec![inf; m]; n];
    for i in 0..n {
        for j in 0..m {
            if i.abs_diff(j) > w {
                continue;
            }
            let c = fused_cost(&a[i * dims..(i + 1) * dims], &b[j * dims..(j + 1) * dims]);
            let best = if i == 0 && j == 0 {
                0.0
            } else {
                let up = if i > 0 { acc[i - 1][j] } else { inf };
                let left = if j > 0 { acc[i][j - 1] } else { inf };
                let diag = if i > 0 && j > 0 {
                    acc[i - 1][j - 1]
                } else {
                    inf
                };
                up.min(left).min(diag)
            };
            acc[i][j] = c + best;
        }
    }
    acc[n - 1][m - 1]
}
