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
    /// (both end points included).
    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool;
}
