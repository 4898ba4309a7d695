//! The rule-based reviewer: an automatic stand-in for the user's review of
//! candidates (the paper's step 3), for runs without a person, tests and
//! the embedded default of `scale`.
//!
//! The rule ([`KeyPoseRule`]): a candidate is accepted when
//! 1. it passes through every key pose of the demo: at each of its key-pose
//!    steps the end effector is within `position_tolerance_m` of the demo's
//!    key pose (and within `rotation_tolerance_rad` in orientation);
//! 2. its gripper closes and opens as often as the demo's does;
//! 3. it ends within `position_tolerance_m` of the demo's final position.
//!
//! This checks what a person checks first (does it do the task's essential
//! moves), nothing about style; say so wherever its verdicts are used.

use arcade_core::demo::Demonstration;
use serde::Serialize;

/// The key-pose rule (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct KeyPoseRule {
    /// Position tolerance at key poses and at the end (m).
    pub position_tolerance_m: f64,
    /// Orientation tolerance at key poses (rad).
    pub rotation_tolerance_rad: f64,
}

impl Default for KeyPoseRule {
    fn default() -> Self {
        Self {
            position_tolerance_m: 0.01,
            rotation_tolerance_rad: 0.05,
        }
    }
}

impl KeyPoseRule {
    /// One line naming the rule, for output.
    pub fn describe(&self) -> String {
        format!(
            "rule-based reviewer: key poses within {} m / {} rad, same grasps and releases, end within {} m",
            self.position_tolerance_m, self.rotation_tolerance_rad, self.position_tolerance_m
        )
    }

    /// The verdict on `candidate` generated from `demo`: `Ok(())` or why not.
    pub fn review(&self, demo: &Demonstration, candidate: &Demonstration) -> Result<(), String> {
        let mut demo_keys = demo.meta.key_pose_indices.clone();
        demo_keys.sort_unstable();
        demo_keys.dedup();
        let demo_keys = &demo_keys;
        let cand_keys = &candidate.meta.key_pose_indices;
        if demo_keys.len() != cand_keys.len() {
            return Err(format!(
                "{} key poses, the demo has {}",
                cand_keys.len(),
                demo_keys.len()
            ));
        }
        for (&d, &c) in demo_keys.iter().zip(cand_keys) {
            let (Some(a), Some(b)) = (demo.ee_poses.get(d), candidate.ee_poses.get(c)) else {
                return Err(format!("key pose step {c} is out of range"));
            };
            let dp = (a.trans - b.trans).norm();
            if dp > self.position_tolerance_m {
                return Err(format!("misses the key pose at demo step {d} by {dp:.4} m"));
            }
            let dr = arcade_core::transform::rotation_error(&a.rot, &b.rot).norm();
            if dr > self.rotation_tolerance_rad {
                return Err(format!(
                    "misses the key pose at demo step {d} by {dr:.3} rad"
                ));
            }
        }
        if candidate.grasp_indices().len() != demo.grasp_indices().len()
            || candidate.release_indices().len() != demo.release_indices().len()
        {
            return Err("grasps or releases differ from the demo".into());
        }
        let (Some(a), Some(b)) = (demo.ee_poses.last(), candidate.ee_poses.last()) else {
            return Err("empty trajectory".into());
        };
        let de = (a.trans - b.trans).norm();
        if de > self.position_tolerance_m {
            return Err(format!("ends {de:.4} m from the demo's end"));
        }
        Ok(())
    }
}
