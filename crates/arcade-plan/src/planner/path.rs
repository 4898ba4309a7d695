//! Piecewise-linear joint-space paths.

use super::{PlanError, check_finite, distance_squared};

/// A piecewise-linear path in joint space: waypoints stored flat, one after
/// another (`dof` values each). Consecutive waypoints are joined by straight
/// segments.
#[derive(Clone, Debug, PartialEq)]
pub struct JointPath {
    dof: usize,
    flat: Vec<f64>,
}

impl JointPath {
    /// An empty path with room for `capacity` waypoints of `dof` joints.
    /// `dof` must be at least 1 (a `dof` of 0 is treated as 1).
    pub fn with_capacity(dof: usize, capacity: usize) -> Self {
        let dof = dof.max(1);
        Self {
            dof,
            flat: Vec::with_capacity(dof * capacity),
        }
    }

    /// A path from waypoints stored flat.
    ///
    /// Errors: [`PlanError::DimensionMismatch`] if `dof` is 0 or does not
    /// divide the length, [`PlanError::NonFinite`] for a NaN or infinity.
    pub fn from_flat(dof: usize, flat: Vec<f64>) -> Result<Self, PlanError> {
        if dof == 0 || !flat.len().is_multiple_of(dof) {
            return Err(PlanError::DimensionMismatch {
                what: "the flat path",
                expected: dof,
                found: flat.len(),
            });
        }
        check_finite(&flat, "the path")?;
        Ok(Self { dof, flat })
    }

    /// A path from a list of waypoints of `dof` joints each.
    ///
    /// Errors as [`from_flat`](Self::from_flat).
    pub fn from_waypoints<W: AsRef<[f64]>>(
        dof: usize,
        waypoints: impl IntoIterator<Item = W>,
    ) -> Result<Self, PlanError> {
        let mut flat = Vec::new();
        for w in waypoints {
            let w = w.as_ref();
            if w.len() != dof {
                return Err(PlanError::DimensionMismatch {
                    what: "a waypoint",
                    expected: dof,
                    found: w.len(),
                });
            }
            flat.extend_from_slice(w);
        }
        Self::from_flat(dof, flat)
    }

    /// Number of joints per waypoint.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Number of waypoints.
    pub fn len(&self) -> usize {
        self.flat.len() / self.dof
    }

    /// Whether the path has no waypoints.
    pub fn is_empty(&self) -> bool {
        self.flat.is_empty()
    }

    /// Waypoint `i`, if there is one.
    pub fn waypoint(&self, i: usize) -> Option<&[f64]> {
        self.flat.get(i * self.dof..(i + 1) * self.dof)
    }

    /// The first waypoint.
    pub fn first(&self) -> Option<&[f64]> {
        self.waypoint(0)
    }

    /// The last waypoint.
    pub fn last(&self) -> Option<&[f64]> {
        self.len().checked_sub(1).and_then(|i| self.waypoint(i))
    }

    /// The waypoints in order.
    pub fn waypoints(&self) -> std::slice::ChunksExact<'_, f64> {
        self.flat.chunks_exact(self.dof)
    }

    /// The waypoints stored flat.
    pub fn as_flat(&self) -> &[f64] {
        &self.flat
    }

    /// Consumes the path and returns its flat waypoints.
    pub fn into_flat(self) -> Vec<f64> {
        self.flat
    }

    /// Euclidean length in joint space (sum of segment lengths).
    pub fn length(&self) -> f64 {
        self.waypoints()
            .zip(self.waypoints().skip(1))
            .map(|(a, b)| distance_squared(a, b).sqrt())
            .sum()
    }

    /// Removes every waypoint, keeping the capacity, and sets the number of
    /// joints.
    pub(crate) fn reset(&mut self, dof: usize) {
        self.dof = dof.max(1);
        self.flat.clear();
    }

    /// Appends a waypoint (the caller guarantees its length).
    pub(crate) fn push(&mut self, q: &[f64]) {
        self.flat.extend_from_slice(q);
    }

    /// Mutable access to the flat storage (the caller keeps it a multiple of
    /// `dof`).
    pub(crate) fn flat_mut(&mut self) -> &mut Vec<f64> {
        &mut self.flat
    }

    /// Removes consecutive waypoints closer than `epsilon` to the previous
    /// kept one (the last waypoint is always kept exactly).
    pub(crate) fn dedup(&mut self, epsilon: f64) {
        let dof = self.dof;
        let n = self.len();
        if n < 2 {
            return;
        }
        let eps2 = epsilon * epsilon;
        let mut kept = 1;
        for i in 1..n {
            let src = i * dof;
            let prev = (kept - 1) * dof;
            let close =
                distance_squared(&self.flat[prev..prev + dof], &self.flat[src..src + dof]) <= eps2;
            if close {
                if i == n - 1 {
                    // Keep the exact end point in place of the near duplicate,
                    // unless that would drop the start.
                    if kept == 1 {
                        kept += 1;
                    }
                    self.flat.copy_within(src..src + dof, (kept - 1) * dof);
                }
                continue;
            }
            self.flat.copy_within(src..src + dof, kept * dof);
            kept += 1;
        }
        self.flat.truncate(kept * dof);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn dedup_keeps_the_end_points() {
        let mut p = JointPath::from_flat(1, vec![0.0, 0.0, 1.0, 1.0, 2.0, 2.0 + 1e-15]).unwrap();
        p.dedup(1e-12);
        assert_eq!(p.as_flat(), &[0.0, 1.0, 2.0 + 1e-15]);
        let mut p = JointPath::from_flat(1, vec![0.0, 1e-15]).unwrap();
        p.dedup(1e-12);
        assert_eq!(p.as_flat(), &[0.0, 1e-15]);
    }

    #[test]
    fn length_and_accessors() {
        let p = JointPath::from_waypoints(2, [[0.0, 0.0], [3.0, 4.0]]).unwrap();
        assert_eq!(p.len(), 2);
        assert!((p.length() - 5.0).abs() < 1e-12);
        assert_eq!(p.last(), Some(&[3.0, 4.0][..]));
        assert!(p.waypoint(2).is_none());
        assert!(JointPath::from_flat(2, vec![0.0; 3]).is_err());
        assert!(JointPath::from_flat(1, vec![f64::NAN]).is_err());
    }
}
