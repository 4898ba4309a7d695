//! The interface between the planner and the collision model.

/// Answers whether configurations and straight joint-space motions are valid
/// (inside the joint limits and free of collisions).
///
/// Implementations are shared across rayon threads (`Sync`) and take `&self`:
/// any scratch space lives on the stack or in thread-local storage, so the
/// planner's inner loop does not allocate.
pub trait StateValidator: Sync {
    /// Number of joint-space dimensions.
    fn dof(&self) -> usize;

    /// Whether configuration `q` (length [`dof`](Self::dof)) is collision-free.
    fn is_valid(&self, q: &[f64]) -> bool;

    /// Whether the straight joint-space segment from `a` to `b` is
    /// collision-free, checked at the implementation's stated resolution
    /// (both end points included). The collision checkers of this crate test
    /// the same configurations for `a -> b` and `b -> a`
    /// ([`crate::collision::EdgePoints`]), so the answer does not depend on
    /// the direction.
    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool;

    /// The joint-space resolution of [`is_motion_valid`](Self::is_motion_valid)
    /// (the largest joint step between checked configurations; rad, or m for
    /// prismatic joints), or `None` when the implementation does not sample
    /// motions at a fixed step (e.g. an analytic check). Default `None`.
    fn motion_resolution(&self) -> Option<f64> {
        None
    }

    /// Whether each configuration of `qs` (`out.len()` of them, [`dof`](Self::dof)
    /// values each) is valid, into `out`: [`is_valid`](Self::is_valid)'s
    /// answers. The default asks one at a time; implementations may test
    /// them together ([`batches`](Self::batches)).
    fn are_valid(&self, qs: &[f64], out: &mut [bool]) {
        let dof = self.dof().max(1);
        for (o, q) in out.iter_mut().zip(qs.chunks_exact(dof)) {
            *o = self.is_valid(q);
        }
    }

    /// Whether [`are_valid`](Self::are_valid) tests configurations together,
    /// faster than one at a time (the planner then batches extensions,
    /// [`crate::planner::PlannerOptions::batch_extensions`]). Default false.
    fn batches(&self) -> bool {
        false
    }

    /// [`is_motion_valid`](Self::is_motion_valid) for a `b` that
    /// [`is_valid`](Self::is_valid) passed: the same answer, and
    /// implementations may skip testing `b` again. The default tests the
    /// whole motion.
    fn is_motion_valid_to_valid(&self, a: &[f64], b: &[f64]) -> bool {
        self.is_motion_valid(a, b)
    }
}
