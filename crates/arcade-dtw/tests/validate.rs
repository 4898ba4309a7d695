//! Algorithm 2 against a naive re-implementation, across kernels, early abandoning and thread
//! counts, on data built to sit on the threshold.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use arcade_dtw::{
    Decision, Error, Kernel, LEFT_OUT_DOMAIN, Series, SimdLevel, Validator, ValidatorOptions,
    Which, left_out_index,
};
use common::{naive_squared, random_walk, rng};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn series(data: &[Vec<f64>], dims: usize) -> Vec<Series<'_>> {
    data.iter().map(|d| Series::new(d, dims).unwrap()).collect()
}

/// Every option combination this CPU supports.
fn all_options() -> Vec<ValidatorOptions> {
    let mut kernels = vec![Kernel::Scalar, Kernel::Auto];
    kernels.extend(SimdLevel::supported().into_iter().map(Kernel::Batch));
    let mut out = Vec::new();
    for kernel in kernels {
        for early_abandon in [false, true] {
            out.push(ValidatorOptions {
                early_abandon,
                kernel,
            });
        }
    }
    out
}

/// Algorithm 2 written out naively with the full-matrix reference DTW.
struct Naive {
    threshold: f64,
    s: Vec<f64>,
}

impl Naive {
    fn new(accepted: &[Vec<f64>], dims: usize, beta: f64) -> Self {
        let h = accepted.len();
        let dtw = |i: usize, j: usize| naive_squared(&accepted[i], &accepted[j], dims).sqrt();
        let s: Vec<f64> = (0..h)
            .map(|i| {
                let mut sum = 0.0;
                for j in 0..h {
                    if j != i {
                        sum += dtw(i, j);
                    }
                }
                sum
            })
            .collect();
        let min_s = s.iter().copied().fold(f64::INFINITY, f64::min);
        Self {
            threshold: beta * min_s,
            s,
        }
    }

    /// (accepted, l, delta) for candidate `c` with global index `k`.
    fn decide(
        &self,
        accepted: &[Vec<f64>],
        c: &[f64],
        dims: usize,
        seed: u64,
        k: u64,
    ) -> (bool, usize, f64) {
        // The documented derivation, written out independently.
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ LEFT_OUT_DOMAIN);
        rng.set_stream(k);
        let l = rng.random_range(0..accepted.len() as u64) as usize;
        let mut delta = 0.0;
        for (i, a) in accepted.iter().enumerate() {
            if i != l {
                delta += naive_squared(c, a, dims).sqrt();
            }
        }
        (delta <= self.threshold, l, delta)
    }
}

/// A candidate whose delta (for its own left-out index) is about `target`: a mix of `base` and
/// a random walk `noise` of the same length, the mixing weight found by bisection (so that,
/// when the target is T itself, delta lands within rounding of T).
#[allow(clippy::too_many_arguments)]
fn candidate_with_delta(
    accepted: &[Vec<f64>],
    base: &[f64],
    noise: &[f64],
    dims: usize,
    naive: &Naive,
    seed: u64,
    k: u64,
    target: f64,
) -> Vec<f64> {
    let make = |alpha: f64| -> Vec<f64> {
        base.iter()
            .zip(noise)
            .map(|(b, n)| b + alpha * (n - b))
            .collect()
    };
    let delta = |alpha: f64| naive.decide(accepted, &make(alpha), dims, seed, k).2;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    // Widen until the target is bracketed (delta grows with alpha for these data).
    while delta(hi) < target && hi < 1e6 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if delta(mid) <= target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // Alternate between the last point below and the first above the target.
    if k.is_multiple_of(4) {
        make(hi)
    } else {
        make(lo)
    }
}

struct Workload {
    dims: usize,
    accepted: Vec<Vec<f64>>,
    candidates: Vec<Vec<f64>>,
    seed: u64,
    first_index: u64,
}

/// H accepted random walks around a common path, candidates whose delta spans 0.9 T .. 1.1 T
/// (half of them bisected to within rounding of T itself), different lengths everywhere.
fn near_threshold_workload(h: usize, count: usize, dims: usize, seed: u64) -> Workload {
    let mut r = rng(seed);
    let len = 24;
    let path = random_walk(&mut r, len, dims);
    let accepted: Vec<Vec<f64>> = (0..h)
        .map(|i| {
            // Accepted demos of different lengths: a prefix of the path plus small noise.
            let n = len - (i % 4);
            let noise = random_walk(&mut r, n, dims);
            path[..n * dims]
                .iter()
                .zip(&noise)
                .map(|(p, e)| p + 0.2 * e)
                .collect()
        })
        .collect();
    let naive = Naive::new(&accepted, dims, 1.0);
    let first_index = 1000;
    let candidates = (0..count)
        .map(|j| {
            let k = first_index + j as u64;
            let n = accepted[0].len() / dims - (j % 5).min(3);
            let noise = random_walk(&mut r, n, dims);
            // Most candidates sit at or near the threshold; every tenth is far above it, which
            // early abandoning (tested on every eighth row only) must stop even with H = 2.
            let target = if j % 2 == 0 {
                naive.threshold
            } else if j % 10 == 9 {
                naive.threshold * 3.0
            } else {
                naive.threshold * (0.9 + 0.2 * (j as f64 / count as f64))
            };
            let base = &accepted[0][..n * dims];
            candidate_with_delta(&accepted, base, &noise, dims, &naive, seed, k, target)
        })
        .collect();
    Workload {
        dims,
        accepted,
        candidates,
        seed,
        first_index,
    }
}

#[test]
fn matches_naive_algorithm_2_near_the_threshold() {
    for (h, dims) in [(2, 1), (3, 2), (5, 3), (6, 8)] {
        let w = near_threshold_workload(h, 60, dims, 100 + h as u64);
        let acc = series(&w.accepted, w.dims);
        let cands = series(&w.candidates, w.dims);
        let naive = Naive::new(&w.accepted, w.dims, 1.0);
        let mut accepted_count = 0;
        let mut reference = None::<Vec<Decision>>;
        for options in all_options() {
            let v = Validator::new(&acc, 1.0)
                .unwrap()
                .with_options(options)
                .unwrap();
            assert_eq!(v.s_values(), &naive.s[..]);
            assert_eq!(v.threshold(), naive.threshold);
            let got = v.validate(&cands, w.seed, w.first_index).unwrap();
            assert_eq!(got.len(), cands.len());
            accepted_count = 0;
            for (j, d) in got.iter().enumerate() {
                let k = w.first_index + j as u64;
                let (acc_ok, l, delta) =
                    naive.decide(&w.accepted, &w.candidates[j], w.dims, w.seed, k);
                assert_eq!(d.index, k);
                assert_eq!(d.left_out, l);
                assert_eq!(d.accepted, acc_ok, "{options:?} candidate {j}");
                if d.abandoned {
                    assert!(options.early_abandon);
                    assert!(!d.accepted);
                    assert!(d.delta > v.threshold() && d.delta <= delta);
                } else {
                    assert_eq!(d.delta, delta, "{options:?} candidate {j}");
                }
                accepted_count += usize::from(d.accepted);
            }
            // Identical across kernels for the same early-abandon setting (lower bounds too).
            if options.early_abandon {
                match &reference {
                    None => reference = Some(got),
                    Some(r) => assert_eq!(r, &got, "{options:?}"),
                }
            }
        }
        // Early abandoning did stop candidates, and many deltas sit within 1e-9 of T.
        let v = Validator::new(&acc, 1.0).unwrap();
        let got = v.validate(&cands, w.seed, w.first_index).unwrap();
        let abandoned = got.iter().filter(|d| d.abandoned).count();
        let t = v.threshold();
        let naive_deltas: Vec<f64> = (0..cands.len())
            .map(|j| {
                let k = w.first_index + j as u64;
                naive
                    .decide(&w.accepted, &w.candidates[j], w.dims, w.seed, k)
                    .2
            })
            .collect();
        let close = naive_deltas
            .iter()
            .filter(|d| ((*d / t) - 1.0).abs() < 1e-9)
            .count();
        let just_above = naive_deltas
            .iter()
            .filter(|&&d| d > t && d / t - 1.0 < 1e-9)
            .count();
        eprintln!(
            "h={h}: {accepted_count} accepted, {abandoned} abandoned, {close} within 1e-9 of T, \
             {just_above} just above"
        );
        assert!(abandoned > 0 && close >= 10 && just_above > 0);
        // The data really straddles the threshold.
        assert!(
            accepted_count > 10 && accepted_count < 50,
            "h={h}: {accepted_count} of 60 accepted"
        );
    }
}

#[test]
fn deltas_exactly_at_the_threshold_are_accepted() {
    // Candidate = accepted demo m* with the smallest S, beta = 1, left-out l = m*: then delta is
    // S_{m*} = T to the last bit and must be accepted, with or without early abandoning.
    let mut r = rng(7);
    let dims = 3;
    let accepted: Vec<Vec<f64>> = (0..4)
        .map(|i| {
            let len = 20 + i;
            random_walk(&mut r, len, dims)
        })
        .collect();
    let acc = series(&accepted, dims);
    let v0 = Validator::new(&acc, 1.0).unwrap();
    let m_star = (0..4)
        .min_by(|&a, &b| v0.s_values()[a].total_cmp(&v0.s_values()[b]))
        .unwrap();
    let seed = 5;
    let candidates: Vec<Vec<f64>> = (0..64).map(|_| accepted[m_star].clone()).collect();
    let cands = series(&candidates, dims);
    let mut hits = 0;
    for options in all_options() {
        let v = v0.clone().with_options(options).unwrap();
        for d in v.validate(&cands, seed, 0).unwrap() {
            if d.left_out == m_star {
                assert_eq!(d.delta, v.threshold());
                assert!(d.accepted && !d.abandoned, "{options:?}");
                hits += 1;
            }
        }
    }
    assert!(hits > 0);
}

#[test]
fn same_decisions_for_any_thread_count_and_split() {
    let w = near_threshold_workload(4, 50, 2, 9);
    let acc = series(&w.accepted, w.dims);
    let cands = series(&w.candidates, w.dims);
    let v = Validator::new(&acc, 1.0).unwrap();
    let whole = v.validate(&cands, w.seed, w.first_index).unwrap();
    for threads in [1, 2, 4] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        for options in all_options() {
            let vo = v.clone().with_options(options).unwrap();
            let got = pool
                .install(|| vo.validate(&cands, w.seed, w.first_index))
                .unwrap();
            let accepted: Vec<bool> = got.iter().map(|d| d.accepted).collect();
            let want: Vec<bool> = whole.iter().map(|d| d.accepted).collect();
            assert_eq!(accepted, want, "{threads} threads, {options:?}");
            if options.early_abandon {
                assert_eq!(got, whole, "{threads} threads, {options:?}");
            }
        }
    }
    // Validating in two batches with the right first_index gives the same decisions.
    let (a, b) = cands.split_at(17);
    let mut split = v.validate(a, w.seed, w.first_index).unwrap();
    split.extend(v.validate(b, w.seed, w.first_index + 17).unwrap());
    assert_eq!(split, whole);
}

#[test]
fn two_accepted_demos() {
    let mut r = rng(3);
    let a = vec![random_walk(&mut r, 10, 2), random_walk(&mut r, 12, 2)];
    let acc = series(&a, 2);
    let v = Validator::new(&acc, 1.5).unwrap();
    assert_eq!(v.s_values()[0], v.s_values()[1]);
    let d01 = naive_squared(&a[0], &a[1], 2).sqrt();
    assert_eq!(v.s_values()[0], d01);
    assert_eq!(v.min_s(), d01);
    assert_eq!(v.threshold(), 1.5 * d01);
    assert_eq!(v.accepted_distance(0, 1), Some(d01));
    assert_eq!(v.accepted_distance(1, 1), Some(0.0));
    assert_eq!(v.accepted_distance(2, 0), None);
    let c = random_walk(&mut r, 7, 2);
    let cands = [Series::new(&c, 2).unwrap()];
    let d = v.validate(&cands, 1, 0).unwrap()[0];
    // One DTW remains: against the demo that was not left out.
    let other = 1 - d.left_out;
    assert_eq!(d.delta, naive_squared(&c, &a[other], 2).sqrt());
    assert_eq!(d.accepted, d.delta <= v.threshold());
}

#[test]
fn empty_candidate_list() {
    let a = [vec![0.0, 1.0], vec![1.0, 2.0]];
    let v = Validator::new(&series(&a, 1), 1.0).unwrap();
    assert!(v.validate(&[], 0, 0).unwrap().is_empty());
}

#[test]
fn input_errors() {
    let one = [vec![0.0, 1.0]];
    assert!(matches!(
        Validator::new(&series(&one, 1), 1.0),
        Err(Error::TooFewAccepted { count: 1 })
    ));
    assert!(matches!(
        Validator::new(&[], 1.0),
        Err(Error::TooFewAccepted { count: 0 })
    ));
    let two = [vec![0.0, 1.0], vec![1.0, 2.0]];
    for beta in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            Validator::new(&series(&two, 1), beta),
            Err(Error::InvalidBeta { .. })
        ));
    }
    // Accepted demos of different dimensions.
    let a0 = [0.0, 1.0];
    let a1 = [0.0, 1.0, 2.0];
    let mixed = [Series::new(&a0, 2).unwrap(), Series::new(&a1, 1).unwrap()];
    assert!(matches!(
        Validator::new(&mixed, 1.0),
        Err(Error::DimensionMismatch {
            expected: 2,
            found: 1,
            which: Which::Accepted(1)
        })
    ));
    let nan = [vec![0.0, 1.0], vec![1.0, f64::NAN]];
    assert!(matches!(
        Validator::new(&series(&nan, 1), 1.0),
        Err(Error::NonFinite {
            which: Which::Accepted(1),
            index: 1,
            dim: 0
        })
    ));
    let v = Validator::new(&series(&two, 1), 1.0).unwrap();
    let c_ok = [0.0, 1.0];
    let c_2d = [0.0, 1.0];
    let c_nan = [0.0, f64::NAN];
    assert!(matches!(
        v.validate(
            &[
                Series::new(&c_ok, 1).unwrap(),
                Series::new(&c_2d, 2).unwrap()
            ],
            0,
            10
        ),
        Err(Error::DimensionMismatch {
            expected: 1,
            found: 2,
            which: Which::Candidate(11)
        })
    ));
    assert!(matches!(
        v.validate(&[Series::new(&c_nan, 1).unwrap()], 0, 3),
        Err(Error::NonFinite {
            which: Which::Candidate(3),
            index: 1,
            dim: 0
        })
    ));
    assert!(matches!(
        v.validate(&[Series::new(&[], 1).unwrap()], 0, 0),
        Err(Error::EmptySeries {
            which: Which::Candidate(0)
        })
    ));
    let msg = v
        .validate(&[Series::new(&c_nan, 1).unwrap()], 0, 3)
        .unwrap_err()
        .to_string();
    assert_eq!(
        msg,
        "candidate 3 has a non-finite value at time step 1, dimension 0"
    );
}

#[test]
fn left_out_index_is_the_documented_stream() {
    for k in [0u64, 1, 2, 1 << 40] {
        let mut rng = ChaCha8Rng::seed_from_u64(99 ^ LEFT_OUT_DOMAIN);
        rng.set_stream(k);
        let want = rng.random_range(0..12u64) as usize;
        assert_eq!(left_out_index(99, k, 12), want);
    }
}

#[test]
fn batched_tasks_and_repacking_match_the_scalar_path() {
    // Enough candidates for tasks of several batches, most far from the accepted set (abandoned
    // after one or two DTWs, which closes lanes and makes tasks repack), the others near it.
    let mut r = rng(21);
    let (h, dims) = (5, 3);
    let accepted: Vec<Vec<f64>> = (0..h).map(|i| random_walk(&mut r, 14 + i, dims)).collect();
    let candidates: Vec<Vec<f64>> = (0..700)
        .map(|j| {
            let len = 10 + j % 9;
            let walk = random_walk(&mut r, len, dims);
            if j % 3 == 0 {
                let base = &accepted[j % h];
                let n = len.min(base.len() / dims);
                base[..n * dims]
                    .iter()
                    .zip(&walk)
                    .map(|(a, e)| a + 0.05 * e)
                    .collect()
            } else {
                walk.iter().map(|x| x * 3.0 + 4.0).collect()
            }
        })
        .collect();
    let acc = series(&accepted, dims);
    let cands = series(&candidates, dims);
    let v = Validator::new(&acc, 1.0).unwrap();
    let with = |options: ValidatorOptions, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let vo = v.clone().with_options(options).unwrap();
        pool.install(|| vo.validate(&cands, 3, 50)).unwrap()
    };
    let scalar = |early_abandon| ValidatorOptions {
        early_abandon,
        kernel: Kernel::Scalar,
    };
    let full = with(scalar(false), 1);
    let abandoning = with(scalar(true), 1);
    let accepted_count = full.iter().filter(|d| d.accepted).count();
    let abandoned = abandoning.iter().filter(|d| d.abandoned).count();
    assert!(
        accepted_count > 50 && abandoned > 300,
        "{accepted_count} accepted, {abandoned} abandoned"
    );
    for level in SimdLevel::supported() {
        for threads in [1, 3] {
            for (early_abandon, want) in [(false, &full), (true, &abandoning)] {
                let options = ValidatorOptions {
                    early_abandon,
                    kernel: Kernel::Batch(level),
                };
                let got = with(options, threads);
                assert_eq!(&got, want, "{level}, {threads} threads, {options:?}");
            }
        }
    }
}
