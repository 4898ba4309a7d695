//! Automatic validation at scale: the paper's Algorithm 2.
//!
//! Given the accepted set `A` (`H >= 2` demonstrations, chosen by the user):
//!
//! 1. `S_i = sum_{j != i} DTW(A_i, A_j)` for every `i` (the pairwise matrix is computed once, it
//!    is symmetric) and the threshold `T = beta * min(S)`;
//! 2. for each candidate `c` with global index `k`: draw `l` uniformly from `0..H`, compute
//!    `delta = sum_{i != l} DTW(c, A_i)` and accept `c` iff `delta <= T`.
//!
//! Sums run over `i` in ascending order, starting from `0.0`, so the numbers are reproducible
//! bit for bit; every DTW is the same number whichever kernel computes it (see
//! [`crate::dtw::batch`]).
//!
//! # The draw of `l`
//! `l` depends on `(seed, k)` only, through [`left_out_index`]: stream `k` of a `ChaCha8Rng` seeded
//! with `seed_from_u64(seed ^ LEFT_OUT_DOMAIN)`, one `random_range(0..H)` draw (as `u64`). The XOR
//! with a constant keeps this stream apart from the generator's own per-candidate stream (which
//! is derived from the same `(seed, k)`), so that `l` is not a function of the random numbers
//! that shaped the candidate. Decisions are therefore identical for any thread count, batch split
//! or kernel.
//!
//! # Early abandoning (exact)
//! Floating-point addition of a non-negative number never decreases a sum, so once the partial
//! sum of a candidate's completed DTWs exceeds `T`, its final `delta` does too: it is rejected
//! without computing the rest. Inside one DTW with partial sum `P` the kernel gets a squared-cost
//! budget `B'`, an upper bound (by a few ulps of `T` in the sum) of the largest `x` with
//! `fl(P + sqrt(x)) <= T` that accounts for the rounding of `sqrt` and `+` (see
//! `squared_budget`; in real numbers `B' ~ (T - P)^2`). Once a whole (tested) row of the cost
//! matrix has its minimum above `B'`, the final squared cost `x` is above it too,
//! `fl(P + sqrt(x)) > T`, and the candidate is rejected. The decision is always the one
//! of the full computation; only `delta` is then a lower bound (flagged `abandoned`).
//!
//! # Parallelism and batching
//! Candidates are processed in parallel with rayon, in the current thread pool (use
//! `ThreadPool::install` to choose one). With the batched kernel the candidates are sorted by
//! left-out index `l`, then length, and packed `L` to a batch; a parallel task takes up to
//! four consecutive batches, interleaves them into lanes once and runs them against
//! `A_0, A_1, ...` in turn (so each candidate's sum still runs over ascending `i`). A lane takes
//! no part in the round of its own `l` (sorting by `l` makes that rare: most batches share one
//! `l`) nor after its candidate was abandoned; once abandoning has closed enough lanes of a task
//! to save a whole batch, its open candidates are repacked. Packing never changes a lane's
//! numbers, so decisions do not depend on it, nor on the number of tasks (which follows the
//! pool's size). Results are in candidate order.
//!
//! Keeping the interleaved batches for all `H` rounds, rather than repacking the open
//! candidates for every accepted demonstration, removes the copy into lane order from all but
//! the first round (it was 13% of the kernel's time at length 100) and the barrier between
//! rounds.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::dtw::batch::{self, Lanes, Runner, SimdLevel, run_avx2, run_avx512, run_portable};
use crate::dtw::{Outcome, scalar};
use crate::error::{Error, Result, Which};
use crate::series::Series;

/// Most batches of `L` candidates one parallel task of the batched path keeps interleaved.
const MAX_TASK_BATCHES: usize = 4;

/// Constant XORed into the seed of the stream that draws `l` (ASCII "arcdtwlo").
pub const LEFT_OUT_DOMAIN: u64 = 0x6172_6364_7477_6c6f;

/// The index `l` in `0..accepted_count` left out of candidate `index`'s sum (see the module
/// docs). Returns 0 when `accepted_count` is 0.
pub fn left_out_index(seed: u64, index: u64, accepted_count: usize) -> usize {
    if accepted_count == 0 {
        return 0;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ LEFT_OUT_DOMAIN);
    rng.set_stream(index);
    let l = rng.random_range(0..accepted_count as u64);
    // l < accepted_count, which is a usize.
    usize::try_from(l).unwrap_or(0)
}

/// Which DTW kernel [`Validator::validate`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Kernel {
    /// The batched kernel at the best level this CPU supports.
    Auto,
    /// One pair at a time ([`crate::dtw::scalar`]).
    Scalar,
    /// The batched kernel at this level (must be supported by the CPU).
    Batch(SimdLevel),
}

/// Options of a [`Validator`]. None of them changes a decision, only the time taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ValidatorOptions {
    /// Stop a candidate as soon as its sum is known to exceed the threshold (default `true`).
    pub early_abandon: bool,
    /// The DTW kernel (default [`Kernel::Auto`]).
    pub kernel: Kernel,
}

impl Default for ValidatorOptions {
    fn default() -> Self {
        Self {
            early_abandon: true,
            kernel: Kernel::Auto,
        }
    }
}

/// The verdict on one candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Global index of the candidate (`first_index + position`).
    pub index: u64,
    /// Whether `delta <= threshold`.
    pub accepted: bool,
    /// The accepted demonstration `l` left out of the sum.
    pub left_out: usize,
    /// `sum_{i != l} DTW(candidate, accepted_i)`; a lower bound (`> threshold`) when `abandoned`.
    pub delta: f64,
    /// Whether early abandoning stopped this candidate before its sum was complete.
    pub abandoned: bool,
}

/// Algorithm 2, set up once for an accepted set and then applied to batches of candidates.
///
/// ```
/// use arcade_dtw::{Series, Validator};
/// let a0 = [0.0, 1.0, 2.0, 3.0];
/// let a1 = [0.0, 1.0, 1.0, 3.0];
/// let a2 = [0.0, 2.0, 2.0, 3.0];
/// let accepted: Vec<Series> = [&a0[..], &a1, &a2]
///     .iter()
///     .map(|d| Series::new(d, 1))
///     .collect::<Result<_, _>>()?;
/// let validator = Validator::new(&accepted, 1.0)?;
/// let good = [0.0, 1.0, 2.0, 3.0];
/// let bad = [5.0, 5.0, 5.0, 5.0];
/// let candidates = [Series::new(&good, 1)?, Series::new(&bad, 1)?];
/// let decisions = validator.validate(&candidates, 42, 0)?;
/// assert!(decisions[0].accepted);
/// assert!(!decisions[1].accepted);
/// # Ok::<(), arcade_dtw::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Validator {
    dims: usize,
    accepted: Vec<Vec<f64>>,
    /// `H x H` row-major pairwise DTW distances, zero diagonal.
    distances: Vec<f64>,
    s_values: Vec<f64>,
    min_s: f64,
    beta: f64,
    threshold: f64,
    options: ValidatorOptions,
}

/// Per-candidate running state, shared by the scalar and batched paths so that both apply the
/// same arithmetic in the same order.
#[derive(Debug, Clone, Copy, Default)]
struct Progress {
    partial: f64,
    /// `Some(lower bound)` once abandoned.
    lower_bound: Option<f64>,
}

impl Progress {
    fn is_open(&self) -> bool {
        self.lower_bound.is_none()
    }

    fn budget(&self, early_abandon: bool, threshold: f64) -> f64 {
        if early_abandon {
            squared_budget(self.partial, threshold)
        } else {
            f64::INFINITY
        }
    }

    /// Adds the outcome of one DTW; `more` says whether DTWs remain after it.
    fn record(&mut self, outcome: Outcome, more: bool, early_abandon: bool, threshold: f64) {
        match outcome {
            Outcome::Finished(sq) => {
                self.partial += sq.sqrt();
                if early_abandon && more && self.partial > threshold {
                    self.lower_bound = Some(self.partial);
                }
            }
            Outcome::Abandoned { row_min } => {
                self.lower_bound = Some(self.partial + row_min.sqrt());
            }
        }
    }

    fn decision(&self, index: u64, left_out: usize, threshold: f64) -> Decision {
        match self.lower_bound {
            Some(lb) => Decision {
                index,
                accepted: false,
                left_out,
                delta: lb,
                abandoned: true,
            },
            None => Decision {
                index,
                accepted: self.partial <= threshold,
                left_out,
                delta: self.partial,
                abandoned: false,
            },
        }
    }
}

/// Whether a DTW against accepted demo `i` is followed by another one for a candidate with
/// left-out index `l` among `h`.
fn more_after(i: usize, l: usize, h: usize) -> bool {
    let last = if l + 1 == h {
        h.saturating_sub(2)
    } else {
        h - 1
    };
    i < last
}

/// A squared-cost budget for a DTW that follows a partial sum `partial`: a number `B' >= B`,
/// where `B` is the largest squared cost `x >= 0` with `fl(partial + sqrt(x)) <= threshold`
/// (every `x > B'` is therefore rejected); `f64::INFINITY` if every `x` fits,
/// `f64::NEG_INFINITY` if none does. `sqrt(B')` exceeds `sqrt(B)` by a few ulps of `T` at most.
///
/// Derivation (round to nearest, `u = 2^-53`): if `fl(P + s) <= T` with `s = fl(sqrt(x))`, the
/// exact sum `P + s` is at most half an ulp above the rounded one, so `s <= D = T - P + u T`, and
/// `sqrt(x) <= s / (1 - u)`. The computed `d = fl(fl(T - P) + 2^-50 T) + MIN_POSITIVE` is at least
/// `D` (each of its two roundings is below `u T`, which the extra `2^-50 T = 8 u T` covers; `MIN_POSITIVE`
/// covers subnormal `T`), and `fl(d * d) * (1 + 2^-49)` is at least `D^2 / (1 - u)^2` (two more
/// roundings). The kernels only ever compare row minima against the budget, so an upper bound
/// is all that exactness needs: a candidate is abandoned only where its final sum would exceed
/// `T`, and its decision is taken from the sum itself otherwise. (An exact `B`, by bisection
/// on the bit pattern, costs about 63 dependent square roots and additions per candidate and
/// round: by estimate 10-20% of a lane's kernel work at length 100.)
pub(crate) fn squared_budget(partial: f64, threshold: f64) -> f64 {
    if !(partial <= threshold) {
        return f64::NEG_INFINITY;
    }
    if threshold == f64::INFINITY {
        return f64::INFINITY;
    }
    let d = ((threshold - partial) + threshold * (2.0f64).powi(-50)) + f64::MIN_POSITIVE;
    (d * d) * (1.0 + (2.0f64).powi(-49))
}

impl Validator {
    /// Sets Algorithm 2 up for `accepted` (copied) with acceptance factor `beta`: computes the
    /// pairwise DTW matrix (in parallel), `S` and the threshold `T = beta * min(S)`.
    ///
    /// Errors: fewer than two accepted demonstrations ([`Error::TooFewAccepted`]), `beta` not
    /// finite and positive, an empty or non-finite series, series of different dimensions.
    pub fn new(accepted: &[Series<'_>], beta: f64) -> Result<Self> {
        let h = accepted.len();
        if h < 2 {
            return Err(Error::TooFewAccepted { count: h });
        }
        if !(beta.is_finite() && beta > 0.0) {
            return Err(Error::InvalidBeta { beta });
        }
        let dims = accepted.first().map_or(1, Series::dims);
        for (i, a) in accepted.iter().enumerate() {
            a.check_dims(dims, Which::Accepted(i))?;
        }
        // Row i of the upper triangle in one call of the batched kernel (query `A_i`, candidates
        // `A_{i+1..}`), bit-identical to the scalar kernel's `DTW(A_i, A_j)`.
        let level = SimdLevel::detect();
        let rows: Vec<Vec<f64>> = (0..h - 1)
            .into_par_iter()
            .map(|i| batch::squared_costs(accepted[i], &accepted[i + 1..], level))
            .collect::<Result<_>>()?;
        let accepted: Vec<Vec<f64>> = accepted.iter().map(|a| a.data().to_vec()).collect();
        let mut distances = vec![0.0; h * h];
        for (i, row) in rows.iter().enumerate() {
            for (k, sq) in row.iter().enumerate() {
                let (j, d) = (i + 1 + k, sq.sqrt());
                distances[i * h + j] = d;
                distances[j * h + i] = d;
            }
        }
        let s_values: Vec<f64> = distances
            .chunks_exact(h)
            .enumerate()
            .map(|(i, row)| {
                let mut s = 0.0;
                for (j, d) in row.iter().enumerate() {
                    if j != i {
                        s += d;
                    }
                }
                s
            })
            .collect();
        let min_s = s_values.iter().copied().fold(f64::INFINITY, f64::min);
        Ok(Self {
            dims,
            accepted,
            distances,
            s_values,
            min_s,
            beta,
            threshold: beta * min_s,
            options: ValidatorOptions::default(),
        })
    }

    /// Replaces the options. Errors if a batched kernel level is not supported by this CPU.
    pub fn with_options(mut self, options: ValidatorOptions) -> Result<Self> {
        if let Kernel::Batch(level) = options.kernel {
            level.require()?;
        }
        self.options = options;
        Ok(self)
    }

    /// The current options.
    pub fn options(&self) -> ValidatorOptions {
        self.options
    }

    /// `S_i = sum_{j != i} DTW(A_i, A_j)`, one per accepted demonstration.
    pub fn s_values(&self) -> &[f64] {
        &self.s_values
    }

    /// `min(S)`.
    pub fn min_s(&self) -> f64 {
        self.min_s
    }

    /// The acceptance threshold `T = beta * min(S)`.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// The acceptance factor beta.
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// Values per point of the accepted set (candidates must match).
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// `H`, the number of accepted demonstrations.
    pub fn accepted_count(&self) -> usize {
        self.accepted.len()
    }

    /// `DTW(A_i, A_j)` (0 on the diagonal), or `None` out of range.
    pub fn accepted_distance(&self, i: usize, j: usize) -> Option<f64> {
        let h = self.accepted.len();
        if i < h && j < h {
            self.distances.get(i * h + j).copied()
        } else {
            None
        }
    }

    /// Validates `candidates`; candidate `j` has global index `first_index + j` (wrapping), which
    /// alone (with `seed`) determines its left-out index. Returns one [`Decision`] per candidate,
    /// in order; an empty list gives an empty result.
    ///
    /// Errors (checked before any work): a candidate that is empty, non-finite, or of another
    /// dimension than the accepted set.
    pub fn validate(
        &self,
        candidates: &[Series<'_>],
        seed: u64,
        first_index: u64,
    ) -> Result<Vec<Decision>> {
        let indices: Vec<u64> = (0..candidates.len())
            .map(|j| first_index.wrapping_add(j as u64))
            .collect();
        self.validate_indexed(candidates, seed, &indices)
    }

    /// Like [`validate`](Self::validate), with each candidate's global index given
    /// (`indices[j]` for `candidates[j]`; for candidates that are not contiguous, e.g.
    /// when some candidate indices failed to generate).
    ///
    /// Errors (checked before any work): as [`validate`](Self::validate), and a list of
    /// indices of another length than the candidates.
    pub fn validate_indexed(
        &self,
        candidates: &[Series<'_>],
        seed: u64,
        indices: &[u64],
    ) -> Result<Vec<Decision>> {
        if indices.len() != candidates.len() {
            return Err(Error::IndexCount {
                candidates: candidates.len(),
                indices: indices.len(),
            });
        }
        let index = |j: usize| indices[j];
        // In parallel (serial passes over the input and the draws of `l` are work that does not
        // scale with the threads, visible at two threads on short series); the error is the
        // one of the first bad candidate, as in a serial loop.
        let bad = candidates.par_iter().enumerate().find_first(|(j, c)| {
            c.check_dims(self.dims, Which::Candidate(index(*j)))
                .is_err()
        });
        if let Some((j, c)) = bad {
            c.check_dims(self.dims, Which::Candidate(index(j)))?;
        }
        let h = self.accepted.len();
        let left_out: Vec<usize> = indices
            .par_iter()
            .map(|&k| left_out_index(seed, k, h))
            .collect();
        let progress = match self.options.kernel {
            Kernel::Scalar => self.run_scalar(candidates, &left_out),
            Kernel::Auto => self.run_batch(SimdLevel::detect(), candidates, &left_out),
            Kernel::Batch(level) => self.run_batch(level.require()?, candidates, &left_out),
        };
        Ok(progress
            .iter()
            .zip(&left_out)
            .enumerate()
            .map(|(j, (p, &l))| p.decision(index(j), l, self.threshold))
            .collect())
    }

    fn run_scalar(&self, candidates: &[Series<'_>], left_out: &[usize]) -> Vec<Progress> {
        let (ea, t, h) = (
            self.options.early_abandon,
            self.threshold,
            self.accepted.len(),
        );
        candidates
            .par_iter()
            .zip(left_out)
            .map_init(Vec::new, |rows, (c, &l)| {
                let mut p = Progress::default();
                for (i, a) in self.accepted.iter().enumerate() {
                    if i == l {
                        continue;
                    }
                    if !p.is_open() {
                        break;
                    }
                    let budget = p.budget(ea, t);
                    let out = if ea {
                        scalar::squared_cost::<true>(c.data(), a, self.dims, None, budget, rows)
                    } else {
                        scalar::squared_cost::<false>(c.data(), a, self.dims, None, budget, rows)
                    };
                    p.record(out, more_after(i, l, h), ea, t);
                }
                p
            })
            .collect()
    }

    fn run_batch(
        &self,
        level: SimdLevel,
        candidates: &[Series<'_>],
        left_out: &[usize],
    ) -> Vec<Progress> {
        match level {
            SimdLevel::Avx512 => self.run_lanes(run_avx512, candidates, left_out),
            SimdLevel::Avx2 => self.run_lanes(run_avx2, candidates, left_out),
            SimdLevel::Portable => self.run_lanes(run_portable, candidates, left_out),
        }
    }

    fn run_lanes<const L: usize>(
        &self,
        runner: Runner<L>,
        candidates: &[Series<'_>],
        left_out: &[usize],
    ) -> Vec<Progress> {
        // Sorted by left-out index, then length (then index): most batches hold candidates of one
        // `l` (no lane idles in any round) and of similar lengths (little padding).
        let mut order: Vec<usize> = (0..candidates.len()).collect();
        order.sort_by_key(|&j| (left_out[j], candidates[j].len(), j));
        // Enough tasks for the pool to balance, up to `MAX_TASK_BATCHES` batches each.
        let batches = order.len().div_ceil(L);
        let per_task =
            (batches / (4 * rayon::current_num_threads()).max(1)).clamp(1, MAX_TASK_BATCHES);
        let per_task = per_task * L;
        let task_progress: Vec<Vec<Progress>> = order
            .par_chunks(per_task)
            .map_init(Vec::new, |lanes, task| {
                self.run_task(runner, candidates, left_out, task, lanes)
            })
            .collect();
        let mut progress = vec![Progress::default(); candidates.len()];
        for (&j, p) in order.iter().zip(task_progress.iter().flatten()) {
            progress[j] = *p;
        }
        progress
    }

    /// Algorithm 2 for the candidates `task` (indices into `candidates`): their batches are
    /// interleaved once and run against every accepted demonstration in turn; they are only
    /// repacked when abandoning has closed enough lanes to save a whole batch. Returns the
    /// progress of each candidate of `task`, in order.
    fn run_task<const L: usize>(
        &self,
        runner: Runner<L>,
        candidates: &[Series<'_>],
        left_out: &[usize],
        task: &[usize],
        lanes: &mut Vec<Lanes<L>>,
    ) -> Vec<Progress> {
        let (ea, t, h) = (
            self.options.early_abandon,
            self.threshold,
            self.accepted.len(),
        );
        let mut progress = vec![Progress::default(); task.len()];
        // Positions (in `task`) of the loaded candidates, `L` per batch in order.
        let mut packed: Vec<usize> = (0..task.len()).collect();
        let load = |lanes: &mut Vec<Lanes<L>>, packed: &[usize]| {
            for (b, chunk) in packed.chunks(L).enumerate() {
                if lanes.len() <= b {
                    lanes.push(Lanes::new());
                }
                lanes[b].load(chunk.iter().map(|&p| candidates[task[p]].data()), self.dims);
            }
        };
        load(lanes, &packed);
        for (i, a) in self.accepted.iter().enumerate() {
            for (chunk, batch) in packed.chunks(L).zip(lanes.iter_mut()) {
                // Lanes that take no part in this round (closed, or `l == i`) get a budget of
                // minus infinity (abandoned at their first row) and their outcome is dropped.
                let mut budgets = [f64::NEG_INFINITY; L];
                let mut used = [false; L];
                for ((b, u), &p) in budgets.iter_mut().zip(&mut used).zip(chunk) {
                    if progress[p].is_open() && left_out[task[p]] != i {
                        *b = progress[p].budget(ea, t);
                        *u = true;
                    }
                }
                if !used.contains(&true) {
                    continue;
                }
                let out = runner(batch, ea, a, self.dims, &budgets);
                for ((&p, &o), &u) in chunk.iter().zip(&out).zip(&used) {
                    if u {
                        let more = more_after(i, left_out[task[p]], h);
                        progress[p].record(o, more, ea, t);
                    }
                }
            }
            if ea {
                let open = packed.iter().filter(|&&p| progress[p].is_open()).count();
                if open == 0 {
                    break;
                }
                if open.div_ceil(L) < packed.len().div_ceil(L) {
                    packed.retain(|&p| progress[p].is_open());
                    load(lanes, &packed);
                }
            }
        }
        progress
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The exact boundary, by bisection on the bit pattern (`x -> fl(p + sqrt(x))` is
    /// non-decreasing and non-negative doubles are ordered like their bits).
    fn exact_budget(p: f64, t: f64) -> f64 {
        let fits = |x: f64| p + x.sqrt() <= t;
        if !fits(0.0) {
            return f64::NEG_INFINITY;
        }
        if fits(f64::INFINITY) {
            return f64::INFINITY;
        }
        let (mut lo, mut hi) = (0u64, f64::INFINITY.to_bits());
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if fits(f64::from_bits(mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        f64::from_bits(lo)
    }

    #[test]
    fn budget_bounds_the_exact_boundary_tightly() {
        let mut cases = vec![
            (0.0, 1.0),
            (999.99, 1000.0),
            (3.0, 10.0),
            (0.1, 0.3),
            (1e-300, 1e-290),
            (1.0, 1.0),
            (0.0, 0.0),
            (1e6, 1e6 + 1e-9),
            (0.0, 5e-324),
            (0.0, 1e-310),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..20_000 {
            let t: f64 = 10f64.powf(rng.random_range(-12.0..12.0));
            // Partial sums anywhere below T, many within a few ulps of it.
            let p = match rng.random_range(0..3) {
                0 => t * rng.random_range(0.0..1.0),
                1 => t * (1.0 - 1e-12 * rng.random_range(0.0..1.0)),
                _ => f64::from_bits(t.to_bits() - rng.random_range(0..64u64)),
            };
            cases.push((p, t));
        }
        for (p, t) in cases {
            let exact = exact_budget(p, t);
            let b = squared_budget(p, t);
            assert!(b >= exact, "{p} {t}: {b} < {exact}");
            // Tight: in the sum, a few ulps of T above the boundary.
            assert!(
                b.sqrt() - exact.sqrt() <= 1e-14 * t + 1e-150,
                "{p} {t}: {b} vs {exact}"
            );
            // Every x above the budget is rejected.
            assert!(!(p + b.next_up().sqrt() <= t), "{p} {t}");
        }
        assert_eq!(squared_budget(2.0, 1.0), f64::NEG_INFINITY);
        assert_eq!(squared_budget(2.0, f64::INFINITY), f64::INFINITY);
    }

    #[test]
    fn more_after_counts_remaining_sums() {
        // h = 3, l = 2: sums over i = 0, 1.
        assert!(more_after(0, 2, 3));
        assert!(!more_after(1, 2, 3));
        // h = 3, l = 0: sums over i = 1, 2.
        assert!(more_after(1, 0, 3));
        assert!(!more_after(2, 0, 3));
        // h = 2, l = 1: only i = 0.
        assert!(!more_after(0, 1, 2));
    }

    #[test]
    fn left_out_is_in_range_and_stable() {
        for k in 0..200 {
            let l = left_out_index(7, k, 5);
            assert!(l < 5);
            assert_eq!(l, left_out_index(7, k, 5));
        }
        let mut counts = [0usize; 4];
        for k in 0..4000 {
            counts[left_out_index(1, k, 4)] += 1;
        }
        assert!(
            counts.iter().all(|&c| (850..1150).contains(&c)),
            "{counts:?}"
        );
    }
}
