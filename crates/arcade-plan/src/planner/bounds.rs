//! Joint-space bounds of the planner.

use std::f64::consts::PI;

use arcade_core::robot::JointLimits;

use super::{InvalidState, PlanError};

/// The box of joint space the planner samples in: one `[lower, upper]`
/// interval per joint (radians or metres).
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Bounds {
    /// Bounds from per-joint lower and upper values.
    ///
    /// Errors: [`PlanError::DimensionMismatch`] if the lengths differ or are
    /// zero, [`PlanError::InvalidBounds`] if a bound is not finite or
    /// `lower > upper`.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self, PlanError> {
        if lower.len() != upper.len() || lower.is_empty() {
            return Err(PlanError::DimensionMismatch {
                what: "the upper bounds",
                expected: lower.len().max(1),
                found: upper.len(),
            });
        }
        for (joint, (&lo, &hi)) in lower.iter().zip(&upper).enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(PlanError::InvalidBounds {
                    joint,
                    lower: lo,
                    upper: hi,
                });
            }
        }
        Ok(Self { lower, upper })
    }

    /// Bounds from joint limits, in order. A joint whose limits are not both
    /// finite (a continuous joint, see
    /// [`JointLimits::is_bounded`]) gets `[-pi, pi]`: the planner bounds
    /// continuous joints instead of wrapping them (see the
    /// [module docs](super)).
    ///
    /// ```
    /// use arcade_core::robot::JointLimits;
    /// use arcade_plan::planner::Bounds;
    ///
    /// let continuous = JointLimits {
    ///     lower: f64::NEG_INFINITY,
    ///     upper: f64::INFINITY,
    ///     velocity: 1.0,
    ///     effort: 1.0,
    ///     acceleration: None,
    /// };
    /// let bounds = Bounds::from_joint_limits([&continuous]).unwrap();
    /// assert_eq!(bounds.lower(), &[-std::f64::consts::PI]);
    /// ```
    pub fn from_joint_limits<'a>(
        limits: impl IntoIterator<Item = &'a JointLimits>,
    ) -> Result<Self, PlanError> {
        let (lower, upper) = limits
            .into_iter()
            .map(|l| {
                if l.is_bounded() {
                    (l.lower, l.upper)
                } else {
                    (-PI, PI)
                }
            })
            .unzip();
        Self::new(lower, upper)
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.lower.len()
    }

    /// Lower bounds.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// Upper bounds.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// Whether `q` (of length [`dof`](Self::dof)) lies within the bounds
    /// widened by `tolerance`.
    pub fn contains(&self, q: &[f64], tolerance: f64) -> bool {
        q.len() == self.dof() && self.violation(q, tolerance).is_none()
    }

    /// The first joint of `q` outside the bounds widened by `tolerance`
    /// (extra or missing values are ignored: callers check the length).
    pub(crate) fn violation(&self, q: &[f64], tolerance: f64) -> Option<InvalidState> {
        let bounds = self.lower.iter().zip(&self.upper);
        for (joint, (&value, (&lower, &upper))) in q.iter().zip(bounds).enumerate() {
            if !(value >= lower - tolerance && value <= upper + tolerance) {
                return Some(InvalidState::OutOfBounds {
                    joint,
                    value,
                    lower,
                    upper,
                });
            }
        }
        None
    }
}
