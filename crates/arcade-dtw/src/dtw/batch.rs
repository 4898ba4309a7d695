//! The batched DTW kernel: one query against `L` candidates at once, candidates in SIMD lanes.
//!
//! # Why our own kernel
//! Algorithm 2 computes `N x (H - 1)` DTWs per run (22,000 for the BENCHMARKS.md workload). The
//! peer tools do one pair at a time: dtaidistance's C `distance_matrix_fast` reaches about 2e8
//! cells/s per core and a plain two-row Rust loop 3-4.5e8, because the DTW recurrence is a
//! dependency chain along each row that a single pair cannot vectorise. Putting `L` *different
//! candidates* in the lanes of a vector makes every operation of the recurrence a full-width SIMD
//! operation with no shuffles at all, which is where the 10-19x of BENCHMARKS.md section 1 comes
//! from. No crate offers this layout, so we write it (and keep it bit-identical to the scalar
//! kernel so that the choice of kernel never changes a validation decision).
//!
//! # Speed
//! Per cell and lane vector the kernel issues `2 D + 3` floating-point instructions (`D`
//! subtractions, one multiplication, `D - 1` fused multiply-adds, two `min`, one addition; one
//! more `min` on the rows where abandoning is tested): 19 at `D = 8`, the arithmetic ceiling of BENCHMARKS.md section 1
//! (about 2.7e9 cells/s per core for AVX-512 on the project's 2-core machines: two 512-bit FP
//! ports). For `D = 1..=8` the dimension is a constant, the candidate's point is held in
//! registers for a whole row (16 registers for `D = 8` at 16 lanes), the query values are
//! broadcast from memory, and the inner loop has no bounds checks and nothing but those 19
//! instructions, two row loads and two row stores per 16 cells (checked in the disassembly).
//! `examples/dtw_throughput.rs` and `scripts/bench_dtw.py` measure it, ceiling included.
//!
//! # Layout
//! The candidates of one batch are interleaved lane by lane: value `d` of point `j` of the
//! candidate in lane `l` is `data[j * dims + d][l]` (a `[f64; L]` per (point, dimension)).
//! Candidates shorter than the longest one are padded by repeating their last point; their result
//! is read at *their own* final cell: lane `l` finishes at row `lens[l] - 1`. Since a cell only
//! depends on cells of earlier or equal rows and columns, padding rows after a lane's final row
//! cannot change it. Unused lanes get a one-point dummy candidate. Callers that care about speed
//! group candidates of similar lengths ([`crate::Validator`] sorts them by left-out index, then
//! length, and keeps each batch interleaved for all accepted demonstrations).
//!
//! The matrix is traversed with the *candidates* on the rows (outer loop) and the query on the
//! columns (inner loop), so that all lanes share the row length (`n`, the query's) and a lane's
//! result is complete at a row boundary. One row of `n` lane vectors is updated in place (the
//! up-neighbour is read just before it is overwritten, the diagonal is carried in a register).
//! That is the transpose of what [`super::scalar`] computes for `(query, candidate)`, which is the
//! same number bit for bit: the cost and the three-way `min` are symmetric.
//!
//! # Exactness across kernels
//! Each lane performs exactly the scalar kernel's operations: `t = c - q; s = t * t` for the first
//! dimension, `s = fma(t, t, s)` (`f64::mul_add`, rounded once) for the others in order,
//! `s + min(min(up, diag), left)`. A fused multiply-add is correctly rounded wherever it runs
//! (an instruction or the C library's `fma`), so every kernel gives bit-identical results; the
//! tests check that for every kernel this CPU supports, including inputs where the fused and the
//! unfused cost differ. (`(c - q)^2` and `(q - c)^2` are the same number.) The fused cost agrees
//! with separate multiply and add (dtaidistance's arithmetic) to a few ulps of each local cost.
//!
//! # Instruction sets
//! The kernel is plain Rust over fixed-size `[f64; L]` arrays, which LLVM turns into vector
//! instructions (no intrinsics needed: the disassembly is the instruction count above). It is
//! compiled once per level: inside `#[target_feature(enable = "avx512f,fma")]` and
//! `#[target_feature(enable = "avx2,fma")]` wrappers (x86-64 only; a level requires both
//! features) and for the build's baseline (SSE2 on x86-64, NEON on aarch64);
//! [`SimdLevel::detect`] picks the best one at run time with `is_x86_feature_detected!`, so a
//! portable build uses AVX-512 where the CPU has it. Each level is also compiled for `D = 1..=8`
//! as a constant (unrolled dimension loop) plus a generic `D`. The lane counts (16 for AVX-512:
//! two registers per lane vector; 4 for AVX2: one register, since AVX2 has only 16 registers and
//! 8 lanes ran slower than 4 in four paired runs; 4 for the portable level) are
//! [`SimdLevel::lanes`].
//!
//! The portable level on x86-64 runs a copy compiled with `fma` where the CPU has FMA (x86-64 CPUs
//! with FMA but without AVX2 exist, e.g. AMD Piledriver). On an x86-64 CPU without FMA (Intel
//! before Haswell, Atom/Pentium/Celeron lines without AVX) `f64::mul_add` is the C library's
//! software `fma`: the same numbers, but the portable and scalar kernels are then an order of
//! magnitude slower or worse. Measured here, back to back: the portable kernel calling the C
//! library's `fma` for every lane ran at 5.7e7 cells/s, the earlier unfused one at 5.9e8, and on
//! this CPU that library call is itself the hardware instruction behind a call; glibc's software
//! `fma` is slower still. We accept that: such CPUs are a decade old or low-end, and giving them
//! different arithmetic would make validation decisions depend on the machine. aarch64 has fused
//! multiply-add in its baseline (NEON), so its portable kernel is fast.
//!
//! # Early abandoning
//! With per-lane budgets the kernel computes each lane's row minimum on every
//! `ABANDON_EVERY`-th row (8) (the rows the scalar kernel tests); a lane whose row minimum
//! there exceeds its budget is finished as abandoned (exact, see [`super::scalar`]), and the
//! batch stops as soon as every lane is finished or abandoned. The other rows run the loop of
//! the full computation, without the extra `min`.

use std::fmt;

use super::{ABANDON_EVERY, Outcome, min2};
use crate::error::{Error, Result, Which};
use crate::series::Series;

/// An instruction-set level of the batched kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum SimdLevel {
    /// x86-64 AVX-512F with FMA (512-bit vectors, 8 f64 per register).
    Avx512,
    /// x86-64 AVX2 with FMA (256-bit vectors).
    Avx2,
    /// The build's baseline instruction set (SSE2 on x86-64, NEON on aarch64, scalar elsewhere).
    Portable,
}

/// Lanes (candidates per batch) of the AVX-512 kernel: two 512-bit registers per lane vector.
pub(crate) const AVX512_LANES: usize = 16;
/// Lanes of the AVX2 kernel: one 256-bit register per lane vector.
pub(crate) const AVX2_LANES: usize = 4;
/// Lanes of the portable kernel.
pub(crate) const PORTABLE_LANES: usize = 4;

impl SimdLevel {
    /// The best level this CPU supports.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if SimdLevel::Avx512.is_supported() {
                return SimdLevel::Avx512;
            }
            if SimdLevel::Avx2.is_supported() {
                return SimdLevel::Avx2;
            }
        }
        SimdLevel::Portable
    }

    /// Whether this CPU can run this level.
    pub fn is_supported(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            SimdLevel::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            SimdLevel::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            SimdLevel::Portable => true,
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Every level this CPU supports, best first (always ends with [`SimdLevel::Portable`]).
    pub fn supported() -> Vec<SimdLevel> {
        [SimdLevel::Avx512, SimdLevel::Avx2, SimdLevel::Portable]
            .into_iter()
            .filter(|l| l.is_supported())
            .collect()
    }

    /// Number of candidates the kernel of this level processes at once.
    pub fn lanes(self) -> usize {
        match self {
            SimdLevel::Avx512 => AVX512_LANES,
            SimdLevel::Avx2 => AVX2_LANES,
            SimdLevel::Portable => PORTABLE_LANES,
        }
    }

    /// A short name ("avx512", "avx2", "portable").
    pub fn name(self) -> &'static str {
        match self {
            SimdLevel::Avx512 => "avx512",
            SimdLevel::Avx2 => "avx2",
            SimdLevel::Portable => "portable",
        }
    }

    pub(crate) fn require(self) -> Result<Self> {
        if self.is_supported() {
            Ok(self)
        } else {
            Err(Error::UnsupportedSimd { level: self })
        }
    }
}

impl fmt::Display for SimdLevel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Interleaved candidates of one batch plus the kernel's row buffer, reused between batches.
pub(crate) struct Lanes<const L: usize> {
    /// `data[j * dims + d][l]`: value `d` of point `j` of lane `l`, `max_len * dims` entries.
    data: Vec<[f64; L]>,
    /// Points per lane (`>= 1`); unused lanes hold a one-point dummy.
    lens: [usize; L],
    /// `max(lens)`.
    max_len: usize,
    /// The in-place DP row, one lane vector per query point.
    row: Vec<[f64; L]>,
}

impl<const L: usize> Lanes<L> {
    pub(crate) fn new() -> Self {
        Self {
            data: Vec::new(),
            lens: [1; L],
            max_len: 1,
            row: Vec::new(),
        }
    }

    /// Interleaves up to `L` candidates (row-major, `dims` values per point, each non-empty);
    /// lanes past the last candidate get a dummy. Extra candidates are ignored.
    pub(crate) fn load<'c>(
        &mut self,
        candidates: impl IntoIterator<Item = &'c [f64]>,
        dims: usize,
    ) {
        let mut slices: [&[f64]; L] = [&[]; L];
        let mut count = 0;
        for (slot, c) in slices.iter_mut().zip(candidates) {
            *slot = c;
            count += 1;
        }
        let dims = dims.max(1);
        let mut points = [0usize; L];
        for (lane, s) in slices.iter().enumerate() {
            points[lane] = s.len() / dims;
            self.lens[lane] = if lane < count { points[lane].max(1) } else { 1 };
        }
        self.max_len = points.iter().copied().max().unwrap_or(1).max(1);
        // Point by point (each lane vector written once, whole): point j of a lane is point
        // min(j, len - 1) of its candidate; dummy lanes hold zeros.
        self.data.clear();
        self.data.reserve(self.max_len * dims);
        for j in 0..self.max_len {
            let mut starts = [0usize; L];
            for lane in 0..L {
                starts[lane] = j.min(points[lane].saturating_sub(1)) * dims;
            }
            for d in 0..dims {
                let mut v = [0.0; L];
                for lane in 0..L {
                    // `None` only for a dummy (empty) lane.
                    if let Some(x) = slices[lane].get(starts[lane] + d) {
                        v[lane] = *x;
                    }
                }
                self.data.push(v);
            }
        }
    }

    /// Runs `kernel` for `query` (row-major, `dims` values per point, non-empty) against the
    /// loaded lanes and returns one outcome per lane.
    fn run_with(
        &mut self,
        query: &[f64],
        dims: usize,
        budgets: &[f64; L],
        kernel: impl FnOnce(&Args<'_, L>, &mut Vec<[f64; L]>, &mut [Outcome; L]),
    ) -> [Outcome; L] {
        let mut out = [Outcome::Finished(f64::INFINITY); L];
        let args = Args {
            query,
            dims: dims.max(1),
            data: &self.data,
            lens: &self.lens,
            max_len: self.max_len,
            budgets,
        };
        kernel(&args, &mut self.row, &mut out);
        out
    }
}

/// One batch with the kernel of one instruction-set level: `(lanes, abandon, query, dims,
/// budgets) -> outcomes`. With `abandon`, lane `l` stops once a row minimum exceeds `budgets[l]`;
/// otherwise `budgets` is ignored.
pub(crate) type Runner<const L: usize> =
    fn(&mut Lanes<L>, bool, &[f64], usize, &[f64; L]) -> [Outcome; L];

/// Calls `$kernel::<ABANDON, DIMS>($args)` with the dimension as a constant for 1..=8 (so that the
/// per-dimension loop is unrolled and the index arithmetic folds away) and `DIMS = 0` (read from
/// the arguments) otherwise.
macro_rules! by_dims {
    ($kernel:ident, $abandon:expr, $dims:expr, $($arg:expr),*) => {
        match ($abandon, $dims) {
            (false, 1) => $kernel::<false, 1>($($arg),*),
            (false, 2) => $kernel::<false, 2>($($arg),*),
            (false, 3) => $kernel::<false, 3>($($arg),*),
            (false, 4) => $kernel::<false, 4>($($arg),*),
            (false, 5) => $kernel::<false, 5>($($arg),*),
            (false, 6) => $kernel::<false, 6>($($arg),*),
            (false, 7) => $kernel::<false, 7>($($arg),*),
            (false, 8) => $kernel::<false, 8>($($arg),*),
            (false, _) => $kernel::<false, 0>($($arg),*),
            (true, 1) => $kernel::<true, 1>($($arg),*),
            (true, 2) => $kernel::<true, 2>($($arg),*),
            (true, 3) => $kernel::<true, 3>($($arg),*),
            (true, 4) => $kernel::<true, 4>($($arg),*),
            (true, 5) => $kernel::<true, 5>($($arg),*),
            (true, 6) => $kernel::<true, 6>($($arg),*),
            (true, 7) => $kernel::<true, 7>($($arg),*),
            (true, 8) => $kernel::<true, 8>($($arg),*),
            (true, _) => $kernel::<true, 0>($($arg),*),
        }
    };
}

/// The generic kernel with runtime dimensions, for a level this CPU lacks (never selected by
/// the public API, which checks support first).
fn fallback<const L: usize>(
    abandon: bool,
    args: &Args<'_, L>,
    row: &mut Vec<[f64; L]>,
    out: &mut [Outcome; L],
) {
    if abandon {
        kernel::<L, true, 0>(args, row, out);
    } else {
        kernel::<L, false, 0>(args, row, out);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn kernel_avx512<const ABANDON: bool, const DIMS: usize>(
    args: &Args<'_, AVX512_LANES>,
    row: &mut Vec<[f64; AVX512_LANES]>,
    out: &mut [Outcome; AVX512_LANES],
) {
    kernel::<AVX512_LANES, ABANDON, DIMS>(args, row, out);
}

/// The AVX-512 [`Runner`].
pub(crate) fn run_avx512(
    lanes: &mut Lanes<AVX512_LANES>,
    abandon: bool,
    query: &[f64],
    dims: usize,
    budgets: &[f64; AVX512_LANES],
) -> [Outcome; AVX512_LANES] {
    lanes.run_with(query, dims, budgets, |args, row, out| {
        #[cfg(target_arch = "x86_64")]
        if SimdLevel::Avx512.is_supported() {
            // SAFETY: the CPU supports AVX-512F and FMA (checked on the line above).
            unsafe { by_dims!(kernel_avx512, abandon, args.dims, args, row, out) };
            return;
        }
        fallback(abandon, args, row, out);
    })
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn kernel_avx2<const ABANDON: bool, const DIMS: usize>(
    args: &Args<'_, AVX2_LANES>,
    row: &mut Vec<[f64; AVX2_LANES]>,
    out: &mut [Outcome; AVX2_LANES],
) {
    kernel::<AVX2_LANES, ABANDON, DIMS>(args, row, out);
}

/// The AVX2 [`Runner`].
pub(crate) fn run_avx2(
    lanes: &mut Lanes<AVX2_LANES>,
    abandon: bool,
    query: &[f64],
    dims: usize,
    budgets: &[f64; AVX2_LANES],
) -> [Outcome; AVX2_LANES] {
    lanes.run_with(query, dims, budgets, |args, row, out| {
        #[cfg(target_arch = "x86_64")]
        if SimdLevel::Avx2.is_supported() {
            // SAFETY: the CPU supports AVX2 and FMA (checked on the line above).
            unsafe { by_dims!(kernel_avx2, abandon, args.dims, args, row, out) };
            return;
        }
        fallback(abandon, args, row, out);
    })
}

fn kernel_portable<const ABANDON: bool, const DIMS: usize>(
    args: &Args<'_, PORTABLE_LANES>,
    row: &mut Vec<[f64; PORTABLE_LANES]>,
    out: &mut [Outcome; PORTABLE_LANES],
) {
    kernel::<PORTABLE_LANES, ABANDON, DIMS>(args, row, out);
}

/// The portable [`Runner`].
pub(crate) fn run_portable(
    lanes: &mut Lanes<PORTABLE_LANES>,
    abandon: bool,
    query: &[f64],
    dims: usize,
    budgets: &[f64; PORTABLE_LANES],
) -> [Outcome; PORTABLE_LANES] {
    lanes.run_with(query, dims, budgets, |args, row, out| {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports FMA (checked on the line above).
            unsafe { by_dims!(kernel_portable_fma, abandon, args.dims, args, row, out) };
            return;
        }
        by_dims!(kernel_portable, abandon, args.dims, args, row, out);
    })
}

/// The portable kernel with hardware fused multiply-adds (x86-64 CPUs with FMA but without the
/// AVX2 level, and the portable level when it is chosen explicitly); the same numbers as
/// [`kernel_portable`], whose `f64::mul_add` is a C library call on x86-64.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
fn kernel_portable_fma<const ABANDON: bool, const DIMS: usize>(
    args: &Args<'_, PORTABLE_LANES>,
    row: &mut Vec<[f64; PORTABLE_LANES]>,
    out: &mut [Outcome; PORTABLE_LANES],
) {
    kernel::<PORTABLE_LANES, ABANDON, DIMS>(args, row, out);
}

/// The inputs of one kernel call.
struct Args<'a, const L: usize> {
    query: &'a [f64],
    dims: usize,
    data: &'a [[f64; L]],
    lens: &'a [usize; L],
    max_len: usize,
    budgets: &'a [f64; L],
}

/// The batched recurrence; see the module docs. Inlined into each instruction-set wrapper.
/// `DIMS > 0` is the (constant) dimension, which must equal `args.dims`; `DIMS = 0` reads it
/// from `args`.
#[inline(always)]
fn kernel<const L: usize, const ABANDON: bool, const DIMS: usize>(
    args: &Args<'_, L>,
    row: &mut Vec<[f64; L]>,
    out: &mut [Outcome; L],
) {
    let dims = if DIMS == 0 { args.dims } else { DIMS };
    let n = args.query.len() / dims;
    // Before the first row the row holds the virtual row -1: all infinite (its column -1, the
    // zero, is the initial diagonal below).
    row.clear();
    row.resize(n, [f64::INFINITY; L]);
    let row = row.as_mut_slice();
    let mut done = [false; L];
    // The next row at which an open lane ends: lanes are only looked at on such rows and on
    // tested rows (at length 100 a lane loop after every row cost a few percent).
    let next_end = |done: &[bool; L]| {
        (0..L)
            .filter(|&l| !done[l])
            .map(|l| args.lens[l])
            .min()
            .unwrap_or(0)
    };
    let mut end = next_end(&done);
    for (j, cand) in args.data.chunks_exact(dims).take(args.max_len).enumerate() {
        let diag0 = if j == 0 { 0.0 } else { f64::INFINITY };
        // Row minima are computed and tested on every `ABANDON_EVERY`-th row only (the rows
        // the scalar kernel tests; a lane's own last row is never tested, below).
        let test = ABANDON && (j + 1).is_multiple_of(ABANDON_EVERY);
        let (left, row_min) = if DIMS == 0 {
            if test {
                row_generic::<L, true>(cand, args.query, dims, row, diag0)
            } else {
                row_generic::<L, false>(cand, args.query, dims, row, diag0)
            }
        } else {
            let (points, _) = args.query.as_chunks::<DIMS>();
            let Ok(c) = <&[[f64; L]; DIMS]>::try_from(cand) else {
                return; // unreachable: chunks of DIMS
            };
            if test {
                row_fixed::<L, true, DIMS>(c, points, row, diag0)
            } else {
                row_fixed::<L, false, DIMS>(c, points, row, diag0)
            }
        };
        // `left` is now column n - 1 of row j.
        if j + 1 != end && !test {
            continue;
        }
        let mut all_done = true;
        for l in 0..L {
            if done[l] {
                continue;
            }
            if args.lens[l] == j + 1 {
                // A lane's last row is never checked for abandoning (like the scalar kernel).
                out[l] = Outcome::Finished(left[l]);
                done[l] = true;
            } else if test && row_min[l] > args.budgets[l] {
                out[l] = Outcome::Abandoned {
                    row_min: row_min[l],
                };
                done[l] = true;
            } else {
                all_done = false;
            }
        }
        if all_done {
            return;
        }
        end = next_end(&done);
    }
}

/// One row of the recurrence for a constant dimension: candidate point `c` (one lane vector
/// per dimension, copied into locals so that it can stay in registers) against every query
/// point, updating `row` in place. Returns the row's last cell and (with `ABANDON`) its minimum.
#[inline(always)]
fn row_fixed<const L: usize, const ABANDON: bool, const D: usize>(
    c: &[[f64; L]; D],
    query: &[[f64; D]],
    row: &mut [[f64; L]],
    diag0: f64,
) -> ([f64; L], [f64; L]) {
    let c: [[f64; L]; D] = *c;
    let mut diag = [diag0; L];
    let mut left = [f64::INFINITY; L];
    let mut row_min = [f64::INFINITY; L];
    for (q, cell) in query.iter().zip(row.iter_mut()) {
        let mut cost = [0.0; L];
        for l in 0..L {
            let t = c[0][l] - q[0];
            cost[l] = t * t;
        }
        for d in 1..D {
            for l in 0..L {
                let t = c[d][l] - q[d];
                cost[l] = t.mul_add(t, cost[l]);
            }
        }
        let up = *cell;
        let mut v = [0.0; L];
        for l in 0..L {
            v[l] = cost[l] + min2(min2(up[l], diag[l]), left[l]);
        }
        *cell = v;
        diag = up;
        left = v;
        if ABANDON {
            for l in 0..L {
                row_min[l] = min2(row_min[l], v[l]);
            }
        }
    }
    (left, row_min)
}

/// [`row_fixed`] with the dimension read at run time (`cand` has `dims` lane vectors, `query`
/// `dims` values per point).
#[inline(always)]
fn row_generic<const L: usize, const ABANDON: bool>(
    cand: &[[f64; L]],
    query: &[f64],
    dims: usize,
    row: &mut [[f64; L]],
    diag0: f64,
) -> ([f64; L], [f64; L]) {
    let mut diag = [diag0; L];
    let mut left = [f64::INFINITY; L];
    let mut row_min = [f64::INFINITY; L];
    let Some((c0, c_rest)) = cand.split_first() else {
        return (left, row_min);
    };
    for (q, cell) in query.chunks_exact(dims).zip(row.iter_mut()) {
        let Some((q0, q_rest)) = q.split_first() else {
            break;
        };
        let mut cost = [0.0; L];
        for l in 0..L {
            let t = c0[l] - q0;
            cost[l] = t * t;
        }
        for (qd, cd) in q_rest.iter().zip(c_rest) {
            for l in 0..L {
                let t = cd[l] - qd;
                cost[l] = t.mul_add(t, cost[l]);
            }
        }
        let up = *cell;
        let mut v = [0.0; L];
        for l in 0..L {
            v[l] = cost[l] + min2(min2(up[l], diag[l]), left[l]);
        }
        *cell = v;
        diag = up;
        left = v;
        if ABANDON {
            for l in 0..L {
                row_min[l] = min2(row_min[l], v[l]);
            }
        }
    }
    (left, row_min)
}

/// Runs `query` against `candidates` in batches of `L`, in the given order.
fn costs_impl<const L: usize>(
    runner: Runner<L>,
    query: Series<'_>,
    candidates: &[Series<'_>],
    budgets: Option<&[f64]>,
) -> Vec<Outcome> {
    let mut lanes = Lanes::<L>::new();
    let mut out = Vec::with_capacity(candidates.len());
    for (k, chunk) in candidates.chunks(L).enumerate() {
        lanes.load(chunk.iter().map(|s| s.data()), query.dims());
        let mut lane_budgets = [f64::INFINITY; L];
        if let Some(b) = budgets {
            for (dst, src) in lane_budgets.iter_mut().zip(b.iter().skip(k * L)) {
                *dst = *src;
            }
        }
        let res = runner(
            &mut lanes,
            budgets.is_some(),
            query.data(),
            query.dims(),
            &lane_budgets,
        );
        out.extend_from_slice(&res[..chunk.len()]);
    }
    out
}

fn costs(
    level: SimdLevel,
    query: Series<'_>,
    candidates: &[Series<'_>],
    budgets: Option<&[f64]>,
) -> Result<Vec<Outcome>> {
    let level = level.require()?;
    query.check(Which::Query)?;
    for (k, c) in candidates.iter().enumerate() {
        c.check_dims(query.dims(), Which::Candidate(k as u64))?;
    }
    if let Some(b) = budgets
        && b.len() != candidates.len()
    {
        return Err(Error::BudgetCount {
            candidates: candidates.len(),
            budgets: b.len(),
        });
    }
    Ok(match level {
        SimdLevel::Avx512 => costs_impl(run_avx512, query, candidates, budgets),
        SimdLevel::Avx2 => costs_impl(run_avx2, query, candidates, budgets),
        SimdLevel::Portable => costs_impl(run_portable, query, candidates, budgets),
    })
}

/// Squared DTW costs of `query` against every candidate with the kernel of `level`, in candidate
/// order. Bit-identical to [`super::squared_cost`]`(query, candidate, None)`.
///
/// Candidates are batched in the order given; group candidates of similar lengths for speed.
/// Errors: `level` not supported by this CPU, an empty or non-finite series, a dimension mismatch
/// (candidates are named by position).
pub fn squared_costs(
    query: Series<'_>,
    candidates: &[Series<'_>],
    level: SimdLevel,
) -> Result<Vec<f64>> {
    Ok(costs(level, query, candidates, None)?
        .into_iter()
        .map(|o| match o {
            Outcome::Finished(x) | Outcome::Abandoned { row_min: x } => x,
        })
        .collect())
}

/// Like [`squared_costs`], with early abandoning: candidate `k` gives `None` once a row minimum
/// of its cost matrix exceeds `max_squared_costs[k]`. Rows are candidate points, so the results
/// are exactly those of [`super::squared_cost_or_abandon`]`(candidate, query, None, budget)`
/// (note the order: the other orientation checks other rows).
pub fn squared_costs_or_abandon(
    query: Series<'_>,
    candidates: &[Series<'_>],
    max_squared_costs: &[f64],
    level: SimdLevel,
) -> Result<Vec<Option<f64>>> {
    Ok(costs(level, query, candidates, Some(max_squared_costs))?
        .into_iter()
        .map(|o| match o {
            Outcome::Finished(x) => Some(x),
            Outcome::Abandoned { .. } => None,
        })
        .collect())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn detected_level_is_supported() {
        let best = SimdLevel::detect();
        assert!(best.is_supported());
        assert_eq!(SimdLevel::supported().first(), Some(&best));
        assert_eq!(SimdLevel::supported().last(), Some(&SimdLevel::Portable));
    }

    #[test]
    fn padding_and_dummy_lanes() {
        // Lengths 1, 2, 3 in one batch (and dummy lanes): each result read at its own row.
        let q = [0.0, 1.0, 2.0];
        let c1 = [5.0];
        let c2 = [0.0, 2.0];
        let c3 = [0.0, 1.0, 2.0];
        let mut lanes = Lanes::<PORTABLE_LANES>::new();
        lanes.load([&c1[..], &c2[..], &c3[..]], 1);
        let out = run_portable(&mut lanes, false, &q, 1, &[f64::INFINITY; PORTABLE_LANES]);
        assert_eq!(out[0], Outcome::Finished(25.0 + 16.0 + 9.0));
        assert_eq!(out[1], Outcome::Finished(1.0));
        assert_eq!(out[2], Outcome::Finished(0.0));
    }

    #[test]
    fn portable_without_hardware_fma_is_identical() {
        // The copy that x86-64 CPUs without FMA run (`f64::mul_add` through the C library) gives
        // the same numbers as the one this CPU selects.
        let mut x = 0.37_f64;
        let mut next = || {
            x = (x * 3.9 * (1.0 - x)).clamp(0.01, 0.99);
            x * 10.0 - 5.0
        };
        for dims in [1, 3, 8, 9] {
            let q: Vec<f64> = (0..23 * dims).map(|_| next()).collect();
            let cands: Vec<Vec<f64>> = (1..=PORTABLE_LANES)
                .map(|k| (0..(5 * k + 3) * dims).map(|_| next()).collect())
                .collect();
            let mut lanes = Lanes::<PORTABLE_LANES>::new();
            lanes.load(cands.iter().map(Vec::as_slice), dims);
            let budgets = [f64::INFINITY; PORTABLE_LANES];
            let selected = run_portable(&mut lanes, false, &q, dims, &budgets);
            let library = lanes.run_with(&q, dims, &budgets, |args, row, out| {
                by_dims!(kernel_portable, false, args.dims, args, row, out);
            });
            assert_eq!(selected, library, "dims {dims}");
        }
    }

    #[test]
    fn abandoning_lanes_stop() {
        // The scalar kernel's test case: 20 candidate rows of 0 against a query of two 10s; the
        // minimum of row i is 100 (i + 1), rows 7 and 15 are tested, the final cost is 2000.
        let q = [10.0, 10.0];
        let c = [0.0; 20];
        let mut lanes = Lanes::<PORTABLE_LANES>::new();
        lanes.load([&c[..], &c[..], &c[..], &c[..]], 1);
        let budgets = [f64::INFINITY, 750.0, 850.0, 1999.0];
        let out = run_portable(&mut lanes, true, &q, 1, &budgets);
        assert_eq!(out[0], Outcome::Finished(2000.0));
        assert_eq!(out[1], Outcome::Abandoned { row_min: 800.0 });
        assert_eq!(out[2], Outcome::Abandoned { row_min: 1600.0 });
        assert_eq!(out[3], Outcome::Finished(2000.0));
        let query = Series::new(&q, 1).unwrap();
        let cands = vec![Series::new(&c, 1).unwrap(); 4];
        for level in SimdLevel::supported() {
            let got = squared_costs_or_abandon(query, &cands, &budgets, level).unwrap();
            assert_eq!(got, [Some(2000.0), None, None, Some(2000.0)], "{level}");
        }
    }
}
