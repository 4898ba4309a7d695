//! `arcade-dtw`: the automatic validation step of ARCADE.
//!
//! ARCADE generates hundreds of candidate demonstrations from one recorded demonstration; the
//! user accepts a handful, and the paper's Algorithm 2 then accepts or rejects every further
//! candidate by comparing it with the accepted ones under dynamic time warping (DTW). This crate
//! holds
//!
//! - [`dtw`]: exact multivariate DTW (squared Euclidean local cost, three-neighbour recurrence,
//!   square root of the total; the definition of dtaidistance's `dtw_ndim.distance`), with an
//!   optional Sakoe-Chiba band and exact early abandoning ([`dtw::scalar`]), and a batched kernel
//!   that runs one query against 4-16 candidates in SIMD lanes, selected at run time for
//!   AVX-512, AVX2 or a portable build ([`dtw::batch`]); all kernels agree bit for bit;
//! - [`Validator`]: Algorithm 2 itself, set up once per accepted set and applied to batches of
//!   candidates in parallel (rayon), with exact early abandoning on the sum and per-candidate
//!   random streams so that decisions never depend on the thread count.
//!
//! Series are borrowed row-major slices with a dimension count ([`Series`]).
//!
//! ```
//! use arcade_dtw::{Series, dtw};
//! // Two 2-D trajectories of different lengths.
//! let a = [0.0, 0.0, 1.0, 1.0, 2.0, 2.0];
//! let b = [0.0, 0.0, 2.0, 2.0];
//! let d = dtw::distance(Series::new(&a, 2)?, Series::new(&b, 2)?)?;
//! assert_eq!(d, 2.0_f64.sqrt()); // (1,1) is matched to (0,0) or (2,2) at cost 2
//! # Ok::<(), arcade_dtw::Error>(())
//! ```

pub mod dtw;
mod error;
mod series;
mod validate;

pub use dtw::batch::SimdLevel;
pub use error::{Error, Result, Which};
pub use series::Series;
pub use validate::{
    Decision, Kernel, LEFT_OUT_DOMAIN, Validator, ValidatorOptions, left_out_index,
};
