//! The scalar DTW against hand-computed values, a naive reference and its mathematical
//! properties.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use arcade_dtw::{Error, Series, Which, dtw};
use common::{
    naive_banded_squared, naive_squared, naive_squared_with, random_walk, rng, unfused_cost,
};
use rand::Rng;

fn s(data: &[f64], dims: usize) -> Series<'_> {
    Series::new(data, dims).unwrap()
}

#[test]
fn hand_computed_1d() {
    // [0,1,2] vs [0,2]: local costs rows (0,4), (1,1), (4,0); accumulated (0,4), (1,1), (5,1).
    assert_eq!(
        dtw::squared_cost(s(&[0.0, 1.0, 2.0], 1), s(&[0.0, 2.0], 1), None).unwrap(),
        1.0
    );
    assert_eq!(
        dtw::distance(s(&[0.0, 1.0, 2.0], 1), s(&[0.0, 2.0], 1)).unwrap(),
        1.0
    );
    // [1, 2, 3] vs [1, 1, 2, 3] warps perfectly.
    assert_eq!(
        dtw::distance(s(&[1.0, 2.0, 3.0], 1), s(&[1.0, 1.0, 2.0, 3.0], 1)).unwrap(),
        0.0
    );
    // Single points: the Euclidean distance.
    assert_eq!(
        dtw::distance(s(&[0.0, 0.0], 2), s(&[3.0, 4.0], 2)).unwrap(),
        5.0
    );
    // [0] vs [1, 2, 3]: every point of b is matched to the single point of a: 1 + 4 + 9.
    assert_eq!(
        dtw::squared_cost(s(&[0.0], 1), s(&[1.0, 2.0, 3.0], 1), None).unwrap(),
        14.0
    );
}

#[test]
fn hand_computed_2d() {
    // a = (0,0),(1,0),(2,0); b = (0,1),(2,1): local costs (each +1 for y):
    //   a0: 1, 5   a1: 2, 2   a2: 5, 1  -> accumulated (1,6), (3,3), (8,4).
    let a = [0.0, 0.0, 1.0, 0.0, 2.0, 0.0];
    let b = [0.0, 1.0, 2.0, 1.0];
    assert_eq!(dtw::squared_cost(s(&a, 2), s(&b, 2), None).unwrap(), 4.0);
    assert_eq!(dtw::distance(s(&a, 2), s(&b, 2)).unwrap(), 2.0);
}

#[test]
fn matches_naive_reference_exactly() {
    let mut r = rng(1);
    for case in 0..200 {
        let dims = 1 + case % 8;
        let n = r.random_range(1..40);
        let m = r.random_range(1..40);
        let a = random_walk(&mut r, n, dims);
        let b = random_walk(&mut r, m, dims);
        let ours = dtw::squared_cost(s(&a, dims), s(&b, dims), None).unwrap();
        assert_eq!(ours, naive_squared(&a, &b, dims), "case {case}");
        let w = r.random_range(0..10);
        let banded = dtw::squared_cost(s(&a, dims), s(&b, dims), Some(w)).unwrap();
        assert_eq!(
            banded,
            naive_banded_squared(&a, &b, dims, w),
            "case {case}, w {w}"
        );
    }
}

#[test]
fn properties() {
    let mut r = rng(2);
    for case in 0..100 {
        let dims = 1 + case % 5;
        let n = r.random_range(1..30);
        let m = r.random_range(1..30);
        let a = random_walk(&mut r, n, dims);
        let b = random_walk(&mut r, m, dims);
        let (sa, sb) = (s(&a, dims), s(&b, dims));
        // Symmetric, bit for bit.
        assert_eq!(
            dtw::distance(sa, sb).unwrap(),
            dtw::distance(sb, sa).unwrap()
        );
        // Identity.
        assert_eq!(dtw::distance(sa, sa).unwrap(), 0.0);
        // Non-negative and finite.
        let d = dtw::distance(sa, sb).unwrap();
        assert!(d >= 0.0 && d.is_finite());
        // A band no narrower than the matrix is the unbanded DTW; narrowing never lowers it.
        let full = dtw::distance_with_band(sa, sb, None).unwrap();
        assert_eq!(
            dtw::distance_with_band(sa, sb, Some(n.max(m))).unwrap(),
            full
        );
        assert_eq!(
            dtw::distance_with_band(sa, sb, Some(usize::MAX)).unwrap(),
            full
        );
        let mut last = full;
        for w in (0..n.max(m)).rev() {
            let dw = dtw::distance_with_band(sa, sb, Some(w)).unwrap();
            assert!(dw >= last, "band {w}: {dw} < {last}");
            last = dw;
        }
        // Equal lengths: DTW <= Euclidean distance (the diagonal path), which is band 0.
        let c = random_walk(&mut r, n, dims);
        let sc = s(&c, dims);
        let euclid: f64 = a
            .iter()
            .zip(&c)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt();
        assert!(dtw::distance(sa, sc).unwrap() <= euclid * (1.0 + 1e-15));
        let band0 = dtw::distance_with_band(sa, sc, Some(0)).unwrap();
        assert!((band0 - euclid).abs() <= 1e-12 * euclid.max(1.0));
    }
}

#[test]
fn agrees_with_unfused_arithmetic_to_1e12() {
    // The crate's local cost uses fused multiply-adds; a plain loop (and dtaidistance) multiplies
    // and adds separately. The two definitions must agree to far better than 1e-12 relative.
    let mut r = rng(4);
    let mut differ = 0;
    for case in 0..60 {
        let dims = 1 + case % 8;
        let n = r.random_range(1..120);
        let m = r.random_range(1..120);
        let a = random_walk(&mut r, n, dims);
        let b = random_walk(&mut r, m, dims);
        let ours = dtw::squared_cost(s(&a, dims), s(&b, dims), None).unwrap();
        let plain = naive_squared_with(&a, &b, dims, unfused_cost);
        assert!(
            (ours - plain).abs() <= 1e-12 * plain.abs(),
            "case {case}: {ours} vs {plain}"
        );
        let (d_ours, d_plain) = (ours.sqrt(), plain.sqrt());
        assert!((d_ours - d_plain).abs() <= 1e-12 * d_plain.abs());
        differ += usize::from(ours != plain);
    }
    // Not a tautology: fused and unfused results do differ in the last bits for some cases
    // (most local-cost differences vanish in the rounding of the much larger accumulated sum).
    assert!(differ > 0, "no case differs");
}

#[test]
fn abandoning_is_exact() {
    let mut r = rng(3);
    for _ in 0..300 {
        let dims = r.random_range(1..5);
        let a = {
            let len = r.random_range(1..25);
            random_walk(&mut r, len, dims)
        };
        let b = {
            let len = r.random_range(1..25);
            random_walk(&mut r, len, dims)
        };
        let (sa, sb) = (s(&a, dims), s(&b, dims));
        let exact = dtw::squared_cost(sa, sb, None).unwrap();
        let threshold = exact * r.random_range(0.5..1.5);
        match dtw::squared_cost_or_abandon(sa, sb, None, threshold).unwrap() {
            Some(x) => assert_eq!(x, exact),
            None => assert!(exact > threshold),
        }
        // At the exact value it never abandons.
        assert_eq!(
            dtw::squared_cost_or_abandon(sa, sb, None, exact).unwrap(),
            Some(exact)
        );
        assert_eq!(
            dtw::squared_cost_or_abandon(sa, sb, None, f64::NAN).unwrap(),
            Some(exact)
        );
    }
}

#[test]
fn input_errors() {
    let a = [0.0, 1.0];
    let b = [0.0, 1.0, 2.0];
    assert!(matches!(
        dtw::distance(s(&a, 2), s(&b, 1)),
        Err(Error::DimensionMismatch {
            expected: 2,
            found: 1,
            which: Which::B
        })
    ));
    assert!(matches!(
        dtw::distance(s(&[], 1), s(&b, 1)),
        Err(Error::EmptySeries { which: Which::A })
    ));
    assert!(matches!(
        dtw::distance(s(&a, 1), s(&[], 1)),
        Err(Error::EmptySeries { which: Which::B })
    ));
    assert!(matches!(
        dtw::distance(s(&a, 1), s(&[0.0, f64::INFINITY], 1)),
        Err(Error::NonFinite {
            which: Which::B,
            index: 1,
            dim: 0
        })
    ));
    assert!(matches!(
        dtw::distance(s(&[f64::NAN], 1), s(&a, 1)),
        Err(Error::NonFinite {
            which: Which::A,
            index: 0,
            dim: 0
        })
    ));
}
