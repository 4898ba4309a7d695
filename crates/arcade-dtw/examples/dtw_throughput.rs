//! Throughput of the DTW kernels and of Algorithm 2 on the BENCHMARKS.md section 1 workload.
//!
//! `cargo run --release -p arcade-dtw --example dtw_throughput [-- --lengths 100,200,400
//!  --candidates 2000 --accepted 12 --dims 8 --scalar-candidates 200 --threads 1,2 --reps 3
//!  --levels avx512,avx2,portable]`
//!
//! Data: random walks (uniform steps in [-1, 1)) from `ChaCha8Rng::seed_from_u64(2024)`.
//! "cells" are the cells of the full computation (`n * m` per DTW), also for early-abandoning
//! runs, so cells/s there is the effective rate. The scalar kernel is timed on the first
//! `--scalar-candidates` candidates only (it is the slow one; a rate does not need all of them).
//! Every row is measured `--reps` times in interleaved rounds and the best time is kept, which
//! tames the noise of a shared machine.
//! Rows:
//! - `pairs`: all `N x H` DTWs (what dtaidistance's `distance_matrix_fast` computes for the block),
//!   with the scalar kernel and the batched kernel at every SIMD level this CPU supports,
//! - `validate`: [`Validator::validate`], `N x (H - 1)` DTWs, scalar and at the best SIMD level,
//!   with and without early abandoning; beta is set so that about a quarter of the candidates is
//!   accepted (like demo data).
//!
//! Then the arithmetic ceiling: the measured peak rate of independent vector additions per level
//! times the f64 lanes per register, divided by the vector instructions per cell.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::time::Instant;

use arcade_dtw::dtw::{self, batch};
use arcade_dtw::{Kernel, Series, SimdLevel, Validator, ValidatorOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

struct Args {
    lengths: Vec<usize>,
    candidates: usize,
    accepted: usize,
    dims: usize,
    scalar_candidates: usize,
    threads: Vec<usize>,
    reps: usize,
    /// SIMD levels for the `pairs` rows (default: every supported one).
    levels: Option<Vec<String>>,
}

fn parse_list(s: &str) -> Vec<usize> {
    s.split(',')
        .map(|x| x.trim().parse().expect("a number"))
        .collect()
}

fn parse_args() -> Args {
    let mut a = Args {
        lengths: vec![100, 200, 400],
        candidates: 2000,
        accepted: 12,
        dims: 8,
        scalar_candidates: 200,
        threads: vec![1, 2],
        reps: 3,
        levels: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let value = it.next().unwrap_or_else(|| panic!("{flag} needs a value"));
        match flag.as_str() {
            "--lengths" => a.lengths = parse_list(&value),
            "--candidates" => a.candidates = value.parse().expect("a number"),
            "--accepted" => a.accepted = value.parse().expect("a number"),
            "--dims" => a.dims = value.parse().expect("a number"),
            "--scalar-candidates" => a.scalar_candidates = value.parse().expect("a number"),
            "--threads" => a.threads = parse_list(&value),
            "--reps" => a.reps = value.parse().expect("a number"),
            "--levels" => a.levels = Some(value.split(',').map(|x| x.trim().to_string()).collect()),
            _ => panic!("unknown flag {flag}"),
        }
    }
    a
}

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

/// Best of `reps` wall-clock times of `f`, in seconds.
fn time_best(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn pairs_scalar(acc: &[Series], cands: &[Series]) -> f64 {
    cands
        .par_iter()
        .map(|c| {
            acc.iter()
                .map(|a| dtw::squared_cost(*c, *a, None).unwrap())
                .sum::<f64>()
        })
        .sum()
}

fn pairs_batch(acc: &[Series], cands: &[Series], level: SimdLevel) -> f64 {
    let chunk = level.lanes() * 4;
    acc.iter()
        .map(|a| {
            cands
                .par_chunks(chunk)
                .map(|c| {
                    batch::squared_costs(*a, c, level)
                        .unwrap()
                        .iter()
                        .sum::<f64>()
                })
                .sum::<f64>()
        })
        .sum()
}

// ---- the arithmetic ceiling: peak rate of independent vector additions ----
// Written with intrinsics (not lane arrays) so that the probe measures exactly one instruction
// kind: 16 independent accumulators, enough to hide the add latency on every port.

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn add_chains_avx512(iters: u64) -> f64 {
    use std::arch::x86_64::*;
    let inc = _mm512_set1_pd(black_box(1e-9));
    let mut acc = [_mm512_setzero_pd(); 16];
    for _ in 0..iters {
        for a in acc.iter_mut() {
            *a = _mm512_add_pd(*a, inc);
        }
    }
    let acc = black_box(acc);
    acc.iter().map(|a| _mm512_reduce_add_pd(*a)).sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn add_chains_avx2(iters: u64) -> f64 {
    use std::arch::x86_64::*;
    let inc = _mm256_set1_pd(black_box(1e-9));
    let mut acc = [_mm256_setzero_pd(); 16];
    for _ in 0..iters {
        for a in acc.iter_mut() {
            *a = _mm256_add_pd(*a, inc);
        }
    }
    let acc = black_box(acc);
    // Lane 0 of the sum of the accumulators: enough to keep the work observable.
    _mm256_cvtsd_f64(
        acc.iter()
            .fold(_mm256_setzero_pd(), |s, a| _mm256_add_pd(s, *a)),
    )
}

/// Two-lane adds at the build's baseline (SSE2 on x86-64).
fn add_chains_portable(iters: u64) -> f64 {
    let inc = black_box([1e-9f64; 2]);
    let mut acc = [[0.0f64; 2]; 16];
    for _ in 0..iters {
        for a in acc.iter_mut() {
            a[0] += inc[0];
            a[1] += inc[1];
        }
        acc = black_box(acc);
    }
    acc.iter().flatten().sum()
}

/// (f64 lanes per register, vector additions per second on one thread) for `level`.
fn peak_vector_ops(level: SimdLevel) -> (usize, f64) {
    let iters = 20_000_000u64;
    let (width, secs) = match level {
        #[cfg(target_arch = "x86_64")]
        SimdLevel::Avx512 => (
            8,
            // SAFETY: only called for levels this CPU supports.
            time_best(5, || {
                black_box(unsafe { add_chains_avx512(iters) });
            }),
        ),
        #[cfg(target_arch = "x86_64")]
        SimdLevel::Avx2 => (
            4,
            // SAFETY: only called for levels this CPU supports.
            time_best(5, || {
                black_box(unsafe { add_chains_avx2(iters) });
            }),
        ),
        _ => (
            2,
            time_best(5, || {
                black_box(add_chains_portable(iters));
            }),
        ),
    };
    (width, (iters * 16) as f64 / secs)
}

/// One line of the table: what is measured, and how.
struct Job<'a> {
    what: &'static str,
    kernel: String,
    abandon: &'static str,
    threads: usize,
    cells: f64,
    run: Box<dyn FnMut() -> String + 'a>,
    best_secs: f64,
    note: String,
}

fn main() {
    let args = parse_args();
    let best = SimdLevel::detect();
    let levels: Vec<SimdLevel> = SimdLevel::supported()
        .into_iter()
        .filter(|l| {
            args.levels
                .as_ref()
                .is_none_or(|v| v.iter().any(|n| n == l.name()))
        })
        .collect();
    println!(
        "CPU SIMD levels: {} (best: {best}, {} lanes); available parallelism: {}",
        levels
            .iter()
            .map(|l| l.name())
            .collect::<Vec<_>>()
            .join(", "),
        best.lanes(),
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    println!(
        "workload: N = {} candidates x H = {} accepted, D = {}, random walks (seed 2024); \
         scalar rows on the first {} candidates; best of {} interleaved rounds\n",
        args.candidates, args.accepted, args.dims, args.scalar_candidates, args.reps
    );
    let pools: Vec<(usize, rayon::ThreadPool)> = args
        .threads
        .iter()
        .map(|&t| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap();
            (t, pool)
        })
        .collect();

    println!(
        "{:<6} {:<9} {:<18} {:<7} {:>7} {:>11} {:>9}  notes",
        "length", "what", "kernel", "abandon", "threads", "cells/s", "seconds"
    );
    for &len in &args.lengths {
        let mut rng = ChaCha8Rng::seed_from_u64(2024);
        let acc_data: Vec<Vec<f64>> = (0..args.accepted)
            .map(|_| random_walk(&mut rng, len, args.dims))
            .collect();
        let cand_data: Vec<Vec<f64>> = (0..args.candidates)
            .map(|_| random_walk(&mut rng, len, args.dims))
            .collect();
        let dims = args.dims;
        let acc: Vec<Series> = acc_data
            .iter()
            .map(|d| Series::new(d, dims).unwrap())
            .collect();
        let cands: Vec<Series> = cand_data
            .iter()
            .map(|d| Series::new(d, dims).unwrap())
            .collect();
        let scalar_cands = &cands[..args.scalar_candidates.min(cands.len())];
        let cells_per_dtw = (len * len) as f64;
        let pair_cells = |n: usize| (n * args.accepted) as f64 * cells_per_dtw;
        let validate_cells = |n: usize| (n * (args.accepted - 1)) as f64 * cells_per_dtw;

        // Beta so that about a quarter of the candidates is accepted.
        let calibration = Validator::new(&acc, 1.0)
            .unwrap()
            .with_options(ValidatorOptions {
                early_abandon: false,
                kernel: Kernel::Auto,
            })
            .unwrap();
        let mut deltas: Vec<f64> = calibration
            .validate(&cands, 7, 0)
            .unwrap()
            .iter()
            .map(|d| d.delta)
            .collect();
        deltas.sort_by(f64::total_cmp);
        let beta = deltas[deltas.len() / 4] / calibration.min_s();
        let validator = Validator::new(&acc, beta).unwrap();

        let mut jobs: Vec<Job> = Vec::new();
        for (t, pool) in &pools {
            let (acc, cands) = (&acc, &cands);
            jobs.push(Job {
                what: "pairs",
                kernel: "scalar".into(),
                abandon: "-",
                threads: *t,
                cells: pair_cells(scalar_cands.len()),
                run: Box::new(move || {
                    pool.install(|| black_box(pairs_scalar(acc, scalar_cands)));
                    String::new()
                }),
                best_secs: f64::INFINITY,
                note: String::new(),
            });
            for &level in &levels {
                jobs.push(Job {
                    what: "pairs",
                    kernel: format!("batch {level} x{}", level.lanes()),
                    abandon: "-",
                    threads: *t,
                    cells: pair_cells(cands.len()),
                    run: Box::new(move || {
                        pool.install(|| black_box(pairs_batch(acc, cands, level)));
                        String::new()
                    }),
                    best_secs: f64::INFINITY,
                    note: String::new(),
                });
            }
            for (kernel, name) in [
                (Kernel::Scalar, "scalar".to_string()),
                (
                    Kernel::Batch(best),
                    format!("batch {best} x{}", best.lanes()),
                ),
            ] {
                for early_abandon in [false, true] {
                    let v = validator
                        .clone()
                        .with_options(ValidatorOptions {
                            early_abandon,
                            kernel,
                        })
                        .unwrap();
                    let set = if kernel == Kernel::Scalar {
                        scalar_cands
                    } else {
                        &cands[..]
                    };
                    jobs.push(Job {
                        what: "validate",
                        kernel: name.clone(),
                        abandon: if early_abandon { "yes" } else { "no" },
                        threads: *t,
                        cells: validate_cells(set.len()),
                        run: Box::new(move || {
                            let d = pool.install(|| v.validate(set, 7, 0).unwrap());
                            let count = |f: fn(&arcade_dtw::Decision) -> bool| {
                                100.0 * d.iter().filter(|x| f(x)).count() as f64 / d.len() as f64
                            };
                            format!(
                                "beta {beta:.4}: {:.1}% accepted, {:.1}% abandoned",
                                count(|x| x.accepted),
                                count(|x| x.abandoned)
                            )
                        }),
                        best_secs: f64::INFINITY,
                        note: String::new(),
                    });
                }
            }
        }
        for _ in 0..args.reps {
            for job in jobs.iter_mut() {
                let t = Instant::now();
                job.note = (job.run)();
                job.best_secs = job.best_secs.min(t.elapsed().as_secs_f64());
            }
        }
        for j in &jobs {
            println!(
                "{len:<6} {:<9} {:<18} {:<7} {:>7} {:>11.3e} {:>9.3}  {}",
                j.what,
                j.kernel,
                j.abandon,
                j.threads,
                j.cells / j.best_secs,
                j.best_secs,
                j.note
            );
        }
        println!();
    }

    // The ceiling: per cell, D subtractions + 1 multiplication + (D - 1) fused multiply-adds for
    // the cost, 2 min + 1 add for the recurrence (+1 min for the row minimum when abandoning);
    // one instruction each on full vectors, as the kernels issue them.
    let d = args.dims as f64;
    let ops = 2.0 * d + 3.0;
    println!(
        "arithmetic ceiling, one thread: {ops} vector instructions per cell with FMA \
         ({} with the row minimum; BENCHMARKS.md counts 19 at D = 8)",
        ops + 1.0
    );
    for &level in &levels {
        let (width, rate) = peak_vector_ops(level);
        let ceiling = rate * width as f64 / ops;
        println!(
            "  {level:<9} {width} f64/register, {rate:.3e} vector adds/s measured -> \
             {ceiling:.3e} cells/s"
        );
    }
}
