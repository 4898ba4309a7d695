//! Criterion benchmarks: one DTW (200 x 200, D = 8) with the scalar kernel, one batch of
//! candidates with each batched kernel this CPU supports, and one `Validator::validate` call.
//!
//! `cargo bench -p arcade-dtw` (throughput is reported in cells, `n * m` per DTW).

// `criterion_group!` generates undocumented functions.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;

use arcade_dtw::dtw::{self, batch};
use arcade_dtw::{Kernel, Series, SimdLevel, Validator, ValidatorOptions};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const LEN: usize = 200;
const DIMS: usize = 8;

fn random_walk(rng: &mut ChaCha8Rng, len: usize, dims: usize) -> Vec<f64> {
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

fn walks(seed: u64, count: usize) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| random_walk(&mut rng, LEN, DIMS))
        .collect()
}

fn series(data: &[Vec<f64>]) -> Vec<Series<'_>> {
    data.iter().map(|d| Series::new(d, DIMS).unwrap()).collect()
}

fn one_dtw(c: &mut Criterion) {
    let data = walks(1, 2);
    let s = series(&data);
    let mut group = c.benchmark_group("dtw");
    group.throughput(Throughput::Elements((LEN * LEN) as u64));
    group.bench_function("scalar 200x200x8", |b| {
        b.iter(|| dtw::squared_cost(black_box(s[0]), black_box(s[1]), None).unwrap())
    });
    group.finish();
}

fn dtw_batch(c: &mut Criterion) {
    let data = walks(2, 65);
    let s = series(&data);
    let (query, candidates) = (s[0], &s[1..]);
    let mut group = c.benchmark_group("dtw_batch");
    group.throughput(Throughput::Elements((candidates.len() * LEN * LEN) as u64));
    group.bench_function("scalar 64 candidates 200x200x8", |b| {
        b.iter(|| {
            candidates
                .iter()
                .map(|c| dtw::squared_cost(query, *c, None).unwrap())
                .sum::<f64>()
        })
    });
    for level in SimdLevel::supported() {
        group.bench_function(
            format!("{level} x{} 64 candidates 200x200x8", level.lanes()),
            |b| b.iter(|| batch::squared_costs(black_box(query), candidates, level).unwrap()),
        );
    }
    group.finish();
}

fn validate(c: &mut Criterion) {
    let accepted_data = walks(3, 12);
    let candidate_data = walks(4, 128);
    let accepted = series(&accepted_data);
    let candidates = series(&candidate_data);
    let base = Validator::new(&accepted, 1.05).unwrap();
    let mut group = c.benchmark_group("validate");
    group.sample_size(10);
    group.throughput(Throughput::Elements(
        (candidates.len() * (accepted.len() - 1) * LEN * LEN) as u64,
    ));
    for (name, kernel) in [("scalar", Kernel::Scalar), ("auto", Kernel::Auto)] {
        for early_abandon in [false, true] {
            let v = base
                .clone()
                .with_options(ValidatorOptions {
                    early_abandon,
                    kernel,
                })
                .unwrap();
            group.bench_function(
                format!("{name} abandon={early_abandon} N=128 H=12 200x8"),
                |b| b.iter(|| v.validate(black_box(&candidates), 7, 0).unwrap()),
            );
        }
    }
    group.finish();
}

criterion_group!(benches, one_dtw, dtw_batch, validate);
criterion_main!(benches);
