//! Every batched kernel this CPU supports gives exactly the scalar kernel's numbers.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use arcade_dtw::dtw::{self, batch};
use arcade_dtw::{Error, Series, SimdLevel};
use common::{fused_cost, random_walk, rng, unfused_cost};
use rand::Rng;

#[test]
fn cpu_levels_are_listed() {
    let levels = SimdLevel::supported();
    eprintln!("supported SIMD levels: {levels:?}");
    assert!(levels.contains(&SimdLevel::Portable));
}

#[test]
fn batch_equals_scalar_bit_for_bit() {
    let mut r = rng(10);
    for level in SimdLevel::supported() {
        for case in 0..40 {
            let dims = 1 + case % 9;
            let query = {
                let len = r.random_range(1..60);
                random_walk(&mut r, len, dims)
            };
            // Enough candidates for several batches plus a partial one, lengths 1..80.
            let count = r.random_range(1..3 * level.lanes() + 2);
            let cands: Vec<Vec<f64>> = (0..count)
                .map(|_| {
                    let len = r.random_range(1..80);
                    random_walk(&mut r, len, dims)
                })
                .collect();
            let series: Vec<Series> = cands
                .iter()
                .map(|c| Series::new(c, dims).unwrap())
                .collect();
            let q = Series::new(&query, dims).unwrap();
            let got = batch::squared_costs(q, &series, level).unwrap();
            for (k, (g, c)) in got.iter().zip(&series).enumerate() {
                let want = dtw::squared_cost(q, *c, None).unwrap();
                assert_eq!(
                    g.to_bits(),
                    want.to_bits(),
                    "{level}, case {case}, candidate {k}"
                );
            }
        }
    }
}

#[test]
fn every_kernel_uses_fused_multiply_add() {
    // Single points whose fused and unfused squared distances differ in the last bit: every
    // kernel (scalar and each batched level, in every lane position) must give the fused one.
    // A kernel that multiplied and added separately would fail here even if it agreed with the
    // others elsewhere.
    let mut r = rng(12);
    let mut found = 0;
    for dims in 2..=9 {
        for _ in 0..2000 {
            let a: Vec<f64> = (0..dims).map(|_| r.random_range(-10.0..10.0)).collect();
            let b: Vec<f64> = (0..dims).map(|_| r.random_range(-10.0..10.0)).collect();
            let fused = fused_cost(&a, &b);
            if fused == unfused_cost(&a, &b) {
                continue;
            }
            found += 1;
            let (sa, sb) = (
                Series::new(&a, dims).unwrap(),
                Series::new(&b, dims).unwrap(),
            );
            assert_eq!(dtw::squared_cost(sa, sb, None).unwrap(), fused);
            assert_eq!(dtw::squared_cost(sb, sa, None).unwrap(), fused);
            for level in SimdLevel::supported() {
                let cands = vec![sb; level.lanes() + 1];
                for got in batch::squared_costs(sa, &cands, level).unwrap() {
                    assert_eq!(got.to_bits(), fused.to_bits(), "{level}, dims {dims}");
                }
            }
            break;
        }
    }
    assert_eq!(found, 8, "no differing pair found for some dimension");
}

#[test]
fn batch_abandoning_equals_scalar_abandoning() {
    let mut r = rng(11);
    for level in SimdLevel::supported() {
        for case in 0..30 {
            let dims = 1 + case % 4;
            let query = {
                let len = r.random_range(1..40);
                random_walk(&mut r, len, dims)
            };
            let count = r.random_range(1..2 * level.lanes() + 3);
            let cands: Vec<Vec<f64>> = (0..count)
                .map(|_| {
                    let len = r.random_range(1..50);
                    random_walk(&mut r, len, dims)
                })
                .collect();
            let series: Vec<Series> = cands
                .iter()
                .map(|c| Series::new(c, dims).unwrap())
                .collect();
            let q = Series::new(&query, dims).unwrap();
            let exact = batch::squared_costs(q, &series, level).unwrap();
            // Budgets around each exact value, some exactly at it, some infinite.
            let budgets: Vec<f64> = exact
                .iter()
                .enumerate()
                .map(|(k, &x)| match k % 4 {
                    0 => x,
                    1 => f64::INFINITY,
                    _ => x * r.random_range(0.3..1.3),
                })
                .collect();
            let got = batch::squared_costs_or_abandon(q, &series, &budgets, level).unwrap();
            for k in 0..count {
                let want = dtw::squared_cost_or_abandon(series[k], q, None, budgets[k]).unwrap();
                assert_eq!(got[k], want, "{level}, case {case}, candidate {k}");
                if got[k].is_none() {
                    assert!(exact[k] > budgets[k]);
                }
            }
        }
    }
}

#[test]
fn batch_errors() {
    let q = [0.0, 1.0];
    let c = [0.0, 1.0, 2.0];
    let qs = Series::new(&q, 1).unwrap();
    let cs = Series::new(&c, 1).unwrap();
    let c2 = Series::new(&c[..2], 2).unwrap();
    assert!(matches!(
        batch::squared_costs(qs, &[cs, c2], SimdLevel::Portable),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        batch::squared_costs_or_abandon(qs, &[cs], &[1.0, 2.0], SimdLevel::Portable),
        Err(Error::BudgetCount {
            candidates: 1,
            budgets: 2
        })
    ));
    assert!(
        batch::squared_costs(qs, &[], SimdLevel::Portable)
            .unwrap()
            .is_empty()
    );
    for level in [SimdLevel::Avx512, SimdLevel::Avx2] {
        if !level.is_supported() {
            assert!(matches!(
                batch::squared_costs(qs, &[cs], level),
                Err(Error::UnsupportedSimd { .. })
            ));
        }
    }
}
