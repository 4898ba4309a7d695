//! The Key-Poses Detector (the paper's Algorithm 1).
//!
//! Key poses are the steps of a demonstration that every generated candidate
//! must keep: the grasp and release steps, and the corners where the hand
//! slowed down to change direction:
//!
//! `K = grasp ∪ release ∪ (sharp_turns ∩ dense_regions)`
//!
//! Definitions, on the end-effector positions `p_0 .. p_{n-1}` and a half
//! window `w` (steps):
//! - **ComputeAngle(i)**: the angle at `p_i` between `p_{i-w} - p_i` and
//!   `p_{i+w} - p_i` (pi on a straight line, small at a sharp turn). Step `i`
//!   is a *sharp turn* when that angle is below `sharp_turn_angle_rad`. Steps
//!   closer than `w` to either end have no full window and are never turns.
//!   When `p_{i-w}` or `p_{i+w}` lies within `min_arm_m` of `p_i` (the hand
//!   hardly moved over half a window, so the direction is noise) the angle is
//!   undefined and the step is not a turn. A corner is therefore found where
//!   the hand slows down but keeps moving for at least `min_arm_m` within `w`
//!   steps on either side; choose `w` longer than half the pauses to expect.
//! - **ComputeDensity(i)**: the mean pairwise distance between the positions
//!   `p_{i-w} .. p_{i+w}` (clipped to the demo). Small means the hand moved
//!   slowly there. Step `i` is in a *dense region* when it is below
//!   `dense_region_m`.
//! - A grasp is a step where the gripper state changes from open to closed,
//!   a release one where it changes from closed to open.
//!
//! Corner steps closer than `w` steps to each other form one corner (one
//! slow-down; tracking noise would otherwise split it into several): the
//! detector keeps the step of the group with the smallest density (where the
//! hand was slowest). Results are sorted; each carries why it was chosen.
//!
//! The defaults (w = 15 steps, 0.5 s at 30 Hz; turns sharper than 135
//! degrees; dense below 2 cm; arms of at least 5 mm) find one corner at each
//! pause of the built-in demonstrations, AR (2 mm tracking noise) and
//! kinesthetic alike.

use serde::Serialize;

use crate::demo::Demonstration;
use crate::error::{Error, Result};

/// Parameters of the detector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct KeyPoseParams {
    /// Half window `w`, in steps.
    pub half_window: usize,
    /// A step is a sharp turn when the angle at it is below this (rad).
    pub sharp_turn_angle_rad: f64,
    /// A step is in a dense region when the window's mean pairwise distance is below this (m).
    pub dense_region_m: f64,
    /// Window ends closer than this to the step leave the angle undefined (m).
    pub min_arm_m: f64,
}

impl Default for KeyPoseParams {
    /// Defaults tuned on the built-in demos (recorded at 30 Hz, pauses of about 0.5 s,
    /// a few mm of tracking noise): w = 10 steps (0.33 s), turn below 110 degrees,
    /// dense below 2 cm.
    fn default() -> Self {
        Self {
            half_window: 15,
            sharp_turn_angle_rad: 135f64.to_radians(),
            dense_region_m: 0.02,
            min_arm_m: 0.005,
        }
    }
}

/// Why a step is a key pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum KeyPoseReason {
    /// The gripper closes here.
    Grasp,
    /// The gripper opens here.
    Release,
    /// A sharp turn in a dense region.
    Corner {
        /// ComputeAngle at the step (rad).
        angle_rad: f64,
        /// ComputeDensity at the step (m).
        density_m: f64,
    },
}

/// A key pose: a step index and the reason.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct KeyPose {
    /// Step index.
    pub index: usize,
    /// Why.
    #[serde(flatten)]
    pub reason: KeyPoseReason,
}

/// ComputeAngle: the angle at `p[i]` between `p[i-w]` and `p[i+w]`; `None`
/// without a full window or when a window end coincides with `p[i]`.
pub fn compute_angle(p: &[[f64; 3]], i: usize, w: usize, min_arm_m: f64) -> Option<f64> {
    if w == 0 || i < w || i + w >= p.len() {
        return None;
    }
    let a = sub(p[i - w], p[i]);
    let b = sub(p[i + w], p[i]);
    let (na, nb) = (norm(a), norm(b));
    if na <= min_arm_m.max(1e-12) || nb <= min_arm_m.max(1e-12) {
        return None;
    }
    let c = (dot(a, b) / (na * nb)).clamp(-1.0, 1.0);
    Some(c.acos())
}

/// ComputeDensity: mean pairwise distance of `p[i-w ..= i+w]` (clipped to the demo).
pub fn compute_density(p: &[[f64; 3]], i: usize, w: usize) -> f64 {
    let lo = i.saturating_sub(w);
    let hi = (i + w).min(p.len().saturating_sub(1));
    let mut sum = 0.0;
    let mut count = 0usize;
    for a in lo..=hi {
        for b in (a + 1)..=hi {
            sum += norm(sub(p[a], p[b]));
            count += 1;
        }
    }
    if count == 0 { 0.0 } else { sum / count as f64 }
}

/// Runs the detector on end-effector positions and gripper states.
pub fn detect_key_poses_raw(
    positions: &[[f64; 3]],
    gripper_closed: &[bool],
    params: &KeyPoseParams,
) -> Result<Vec<KeyPose>> {
    if positions.len() != gripper_closed.len() {
        return Err(Error::DimensionMismatch {
            what: "gripper states (one per position)".into(),
            expected: positions.len(),
            found: gripper_closed.len(),
        });
    }
    if !(params.sharp_turn_angle_rad.is_finite() && params.dense_region_m.is_finite()) {
        return Err(Error::InvalidArgument {
            what: "key-pose parameters".into(),
            reason: "thresholds must be finite".into(),
        });
    }
    let mut out = Vec::new();
    for i in 1..gripper_closed.len() {
        if gripper_closed[i] != gripper_closed[i - 1] {
            out.push(KeyPose {
                index: i,
                reason: if gripper_closed[i] {
                    KeyPoseReason::Grasp
                } else {
                    KeyPoseReason::Release
                },
            });
        }
    }
    let w = params.half_window;
    // The current run of adjacent corner steps: its slowest step (index, angle,
    // density) and the index of its last step.
    let mut run: Option<((usize, f64, f64), usize)> = None;
    let corner_pose = |(index, angle_rad, density_m): (usize, f64, f64)| KeyPose {
        index,
        reason: KeyPoseReason::Corner {
            angle_rad,
            density_m,
        },
    };
    for i in 0..positions.len() {
        let corner = compute_angle(positions, i, w, params.min_arm_m)
            .filter(|&angle| angle < params.sharp_turn_angle_rad)
            .map(|angle| (i, angle, compute_density(positions, i, w)))
            .filter(|&(_, _, density)| density < params.dense_region_m);
        let Some(c) = corner else { continue };
        run = match run {
            Some((best, last)) if i - last < w.max(1) => {
                Some((if c.2 < best.2 { c } else { best }, i))
            }
            Some((best, _)) => {
                out.push(corner_pose(best));
                Some((c, i))
            }
            None => Some((c, i)),
        };
    }
    if let Some((best, _)) = run {
        out.push(corner_pose(best));
    }
    out.sort_by_key(|k| k.index);
    Ok(out)
}

/// The distinct step indices of `keys`, sorted (a grasp can also be a
/// corner: one step, two reasons).
pub fn unique_indices(keys: &[KeyPose]) -> Vec<usize> {
    let mut v: Vec<usize> = keys.iter().map(|k| k.index).collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// Runs the detector on a demonstration.
pub fn detect_key_poses(demo: &Demonstration, params: &KeyPoseParams) -> Result<Vec<KeyPose>> {
    detect_key_poses_raw(&demo.ee_positions(), &demo.gripper_closed, params)
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An L-shaped path: 0.3 m along x at constant speed, a pause of `pause`
    /// steps at the corner, then 0.3 m along y. Returns (positions, corner index range).
    fn l_path(pause: usize) -> (Vec<[f64; 3]>, std::ops::Range<usize>) {
        let mut p = Vec::new();
        for k in 0..30 {
            p.push([0.01 * k as f64, 0.0, 0.0]);
        }
        let start = p.len();
        for _ in 0..pause {
            p.push([0.3, 0.0, 0.0]);
        }
        let end = p.len();
        for k in 1..30 {
            p.push([0.3, 0.01 * k as f64, 0.0]);
        }
        (p, start..end)
    }

    #[test]
    fn angle_is_pi_on_a_line_and_a_right_angle_at_an_l_corner() {
        let line: Vec<[f64; 3]> = (0..20).map(|k| [k as f64, 0.0, 0.0]).collect();
        let a = compute_angle(&line, 10, 3, 0.0).unwrap_or(0.0);
        assert!((a - std::f64::consts::PI).abs() < 1e-12);
        assert_eq!(compute_angle(&line, 2, 3, 0.0), None);
        let p = [
            [0.0, 0.0, 0.0],
            [0.1, 0.0, 0.0],
            [0.2, 0.0, 0.0],
            [0.2, 0.1, 0.0],
            [0.2, 0.2, 0.0],
        ];
        let a = compute_angle(&p, 2, 2, 0.0).unwrap_or(0.0);
        assert!((a - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "{a}");
        // A window end within min_arm_m leaves the angle undefined.
        assert_eq!(compute_angle(&p, 2, 2, 0.25), None);
    }

    #[test]
    fn density_is_the_mean_pairwise_distance() {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0]];
        // Pairs: 1, 3, 2 -> mean 2.
        assert!((compute_density(&p, 1, 1) - 2.0).abs() < 1e-12);
        // Clipped at the start: indices 0..=1 -> 1.
        assert!((compute_density(&p, 0, 1) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_paused_corner_is_one_key_pose_and_a_fast_one_is_not() {
        let params = KeyPoseParams {
            half_window: 5,
            sharp_turn_angle_rad: 2.0,
            dense_region_m: 0.03,
            min_arm_m: 0.005,
        };
        let (p, corner) = l_path(8);
        let g = vec![false; p.len()];
        let k = detect_key_poses_raw(&p, &g, &params).unwrap_or_default();
        assert_eq!(k.len(), 1, "{k:?}");
        assert!(corner.contains(&k[0].index), "{k:?} not in {corner:?}");
        assert!(matches!(k[0].reason, KeyPoseReason::Corner { .. }));
        // Same corner without a pause: sharp but not dense (1 cm steps, w = 5 -> > 3 cm mean).
        let (p, _) = l_path(0);
        let g = vec![false; p.len()];
        assert!(
            detect_key_poses_raw(&p, &g, &params)
                .unwrap_or_default()
                .is_empty()
        );
        // A pause on a straight line is dense but not sharp.
        let mut p: Vec<[f64; 3]> = (0..30).map(|k| [0.01 * k as f64, 0.0, 0.0]).collect();
        p.extend((0..15).map(|_| [0.3, 0.0, 0.0]));
        p.extend((1..30).map(|k| [0.3 + 0.01 * k as f64, 0.0, 0.0]));
        let g = vec![false; p.len()];
        assert!(
            detect_key_poses_raw(&p, &g, &params)
                .unwrap_or_default()
                .is_empty()
        );
    }

    #[test]
    fn tracking_noise_does_not_split_one_paused_corner() {
        // The L corner with a pause, plus a deterministic +-3 mm jitter on every
        // step: still one corner, inside the pause.
        let (mut p, corner) = l_path(10);
        for (k, q) in p.iter_mut().enumerate() {
            let j = ((k * 7919) % 13) as f64 / 12.0 - 0.5; // in [-0.5, 0.5]
            let h = ((k * 104_729) % 11) as f64 / 10.0 - 0.5;
            q[0] += 0.006 * j;
            q[1] += 0.006 * h;
        }
        let g = vec![false; p.len()];
        let params = KeyPoseParams {
            half_window: 8,
            ..KeyPoseParams::default()
        };
        let k = detect_key_poses_raw(&p, &g, &params).unwrap_or_default();
        assert_eq!(k.len(), 1, "{k:?}");
        let slack = params.half_window;
        assert!(
            k[0].index + slack >= corner.start && k[0].index < corner.end + slack,
            "{k:?} not near {corner:?}"
        );
    }

    #[test]
    fn grasp_and_release_are_found_where_the_gripper_switches() {
        let p: Vec<[f64; 3]> = (0..50).map(|k| [0.01 * k as f64, 0.0, 0.0]).collect();
        let g: Vec<bool> = (0..50).map(|k| (12..40).contains(&k)).collect();
        let k = detect_key_poses_raw(&p, &g, &KeyPoseParams::default()).unwrap_or_default();
        assert_eq!(k.iter().map(|k| k.index).collect::<Vec<_>>(), vec![12, 40]);
        assert_eq!(k[0].reason, KeyPoseReason::Grasp);
        assert_eq!(k[1].reason, KeyPoseReason::Release);
        assert!(detect_key_poses_raw(&p, &g[..10], &KeyPoseParams::default()).is_err());
    }
}
