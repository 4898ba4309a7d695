//! Datasets as flat arrays, for learning and for exporters.
//!
//! Learning code wants one table of `(state, action)` rows, not a list of
//! episodes: [`DatasetArrays`] concatenates the episodes of a dataset, in
//! order, into row-major buffers that the Python bindings hand to NumPy
//! without a copy per step, with the offsets that say where each episode
//! starts. Two views are kept side by side:
//!
//! - **steps** (`T` rows, every recorded step): times, joints, end-effector
//!   poses, gripper state, finger opening;
//! - **samples** (`N = T - E` rows, one per step that has a successor): the
//!   learning view of [`Demonstration::state_action`], state = joints then the
//!   gripper state (0 open, 1 closed), action = next state - state.
//!
//! All episodes of one array set must have the same joint names (in the same
//! order), so that the columns mean the same thing in every row.
//!
//! ```
//! # use arcade_core::demo::*;
//! # use arcade_core::learning::DatasetArrays;
//! # use arcade_core::Transform;
//! let demo = Demonstration {
//!     meta: DemoMeta {
//!         id: "d".into(), source: DemoSource::Scripted, role: EpisodeRole::Demo,
//!         parent: None, seed: None, candidate_index: None, task: None,
//!         robot: "r".into(), group: "g".into(), accepted: None,
//!         waypoint_indices: vec![], key_pose_indices: vec![],
//!     },
//!     joint_names: vec!["j".into()],
//!     times_s: vec![0.0, 0.1, 0.2],
//!     joints: vec![vec![0.0], vec![0.5], vec![1.5]],
//!     ee_poses: vec![Transform::IDENTITY; 3],
//!     gripper_closed: vec![false, true, true],
//!     finger_opening_m: None,
//! };
//! let arrays = DatasetArrays::from_episodes(&[demo]).unwrap();
//! assert_eq!(arrays.states, vec![0.0, 0.0, 0.5, 1.0]);
//! assert_eq!(arrays.actions, vec![0.5, 1.0, 1.0, 0.0]);
//! assert_eq!(arrays.sample_offsets, vec![0, 2]);
//! ```

use std::path::Path;

use crate::demo::{DatasetMeta, DemoMeta, Demonstration};
use crate::error::{Error, Result};
use crate::mcap_io::DatasetReader;

/// The facts of one episode that are not per-step arrays.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeSummary {
    /// The episode's metadata.
    pub meta: DemoMeta,
    /// Number of steps.
    pub length: usize,
    /// Whether the finger opening is recorded.
    pub has_finger_opening: bool,
}

/// The episodes of a dataset concatenated into flat, row-major buffers.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DatasetArrays {
    /// The joint names shared by all episodes (the joint columns).
    pub joint_names: Vec<String>,
    /// Per episode: metadata and length.
    pub episodes: Vec<EpisodeSummary>,
    /// `E + 1` offsets into the step rows: episode `e` is rows
    /// `step_offsets[e] .. step_offsets[e + 1]`.
    pub step_offsets: Vec<usize>,
    /// Time of each step (s) from its episode's start, `T` values.
    pub times_s: Vec<f64>,
    /// Joint values, `T x dof`, row-major.
    pub joints: Vec<f64>,
    /// End-effector poses as 4x4 homogeneous matrices, `T x 16`, row-major.
    pub ee_poses: Vec<f64>,
    /// Binary gripper state per step (true = closed), `T` values.
    pub gripper_closed: Vec<bool>,
    /// Finger opening (m) per step, NaN where the episode does not record it.
    pub finger_opening_m: Vec<f64>,
    /// `E + 1` offsets into the sample rows: episode `e` is samples
    /// `sample_offsets[e] .. sample_offsets[e + 1]` (its length minus one).
    pub sample_offsets: Vec<usize>,
    /// States, `N x (dof + 1)`, row-major (joints, then gripper 0/1).
    pub states: Vec<f64>,
    /// Actions, `N x (dof + 1)`, row-major (next state - state).
    pub actions: Vec<f64>,
    /// The episode of each sample, `N` values.
    pub sample_episode: Vec<usize>,
    /// The step index (within its episode) of each sample, `N` values.
    pub sample_step: Vec<usize>,
}

impl DatasetArrays {
    /// An empty set of arrays.
    pub fn new() -> Self {
        Self {
            step_offsets: vec![0],
            sample_offsets: vec![0],
            ..Self::default()
        }
    }

    /// Concatenates `episodes` (see [`push`](Self::push)).
    pub fn from_episodes(episodes: &[Demonstration]) -> Result<Self> {
        let mut arrays = Self::new();
        for demo in episodes {
            arrays.push(demo)?;
        }
        Ok(arrays)
    }

    /// Number of joints (the width of [`joints`](Self::joints)).
    pub fn dof(&self) -> usize {
        self.joint_names.len()
    }

    /// Width of a state or action row (`dof + 1`).
    pub fn state_dim(&self) -> usize {
        self.dof() + 1
    }

    /// Number of step rows `T`.
    pub fn step_count(&self) -> usize {
        self.times_s.len()
    }

    /// Number of sample rows `N`.
    pub fn sample_count(&self) -> usize {
        self.sample_episode.len()
    }

    /// Appends one episode. It must pass [`Demonstration::validate`] and, after
    /// the first episode, have the same joint names as the first.
    pub fn push(&mut self, demo: &Demonstration) -> Result<()> {
        demo.validate()?;
        if self.step_offsets.is_empty() {
            // Built with `Default` rather than `new`.
            self.step_offsets.push(0);
            self.sample_offsets.push(0);
        }
        let index = self.episodes.len();
        if index == 0 {
            self.joint_names = demo.joint_names.clone();
        } else if demo.joint_names != self.joint_names {
            return Err(Error::InvalidArgument {
                what: format!("episode {index} ('{}')", demo.meta.id),
                reason: format!(
                    "its joints [{}] differ from the first episode's [{}]",
                    demo.joint_names.join(", "),
                    self.joint_names.join(", ")
                ),
            });
        }
        let n = demo.len();
        self.times_s.extend_from_slice(&demo.times_s);
        for row in &demo.joints {
            self.joints.extend_from_slice(row);
        }
        for pose in &demo.ee_poses {
            for r in 0..3 {
                for c in 0..3 {
                    self.ee_poses.push(pose.rot[(r, c)]);
                }
                self.ee_poses.push(pose.trans[r]);
            }
            self.ee_poses.extend_from_slice(&[0.0, 0.0, 0.0, 1.0]);
        }
        self.gripper_closed.extend_from_slice(&demo.gripper_closed);
        match &demo.finger_opening_m {
            Some(f) => self.finger_opening_m.extend_from_slice(f),
            None => self
                .finger_opening_m
                .extend(std::iter::repeat_n(f64::NAN, n)),
        }
        let (states, actions) = demo.state_action();
        for (i, (s, a)) in states.iter().zip(&actions).enumerate() {
            self.states.extend_from_slice(s);
            self.actions.extend_from_slice(a);
            self.sample_episode.push(index);
            self.sample_step.push(i);
        }
        self.step_offsets.push(self.times_s.len());
        self.sample_offsets.push(self.sample_episode.len());
        self.episodes.push(EpisodeSummary {
            meta: demo.meta.clone(),
            length: n,
            has_finger_opening: demo.finger_opening_m.is_some(),
        });
        Ok(())
    }
}

/// A dataset file read into [`DatasetArrays`].
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedArrays {
    /// Dataset facts.
    pub meta: DatasetMeta,
    /// The URDF, where the file has one.
    pub urdf: Option<String>,
    /// The episodes, concatenated.
    pub arrays: DatasetArrays,
}

/// Reads a dataset file episode by episode straight into [`DatasetArrays`]
/// (one episode in memory at a time besides the arrays).
///
/// Fails like [`DatasetReader`], and with [`Error::Dataset`] when episodes
/// have different joint names. A dataset without episodes gives empty arrays
/// whose joint names are the dataset's.
pub fn read_dataset_arrays(path: impl AsRef<Path>) -> Result<LoadedArrays> {
    let path = path.as_ref();
    let mut reader = DatasetReader::open(path)?;
    let meta = reader.meta().clone();
    let urdf = reader.urdf().map(str::to_owned);
    let mut arrays = DatasetArrays::new();
    for episode in &mut reader {
        arrays.push(&episode?).map_err(|e| match e {
            Error::InvalidArgument { what, reason } => Error::Dataset {
                reason: format!("{what}: {reason}"),
                path: path.to_path_buf(),
            },
            other => other,
        })?;
    }
    if arrays.episodes.is_empty() {
        arrays.joint_names = meta.joint_names.clone();
    }
    Ok(LoadedArrays { meta, urdf, arrays })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::demo::{DemoSource, EpisodeRole};
    use crate::transform::Transform;

    fn demo(id: &str, joints: &[&str], n: usize) -> Demonstration {
        let dof = joints.len();
        Demonstration {
            meta: DemoMeta {
                id: id.into(),
                source: DemoSource::Generated,
                role: EpisodeRole::Scaled,
                parent: None,
                seed: Some(1),
                candidate_index: None,
                task: Some("push".into()),
                robot: "fetch".into(),
                group: "arm".into(),
                accepted: None,
                waypoint_indices: vec![],
                key_pose_indices: vec![],
            },
            joint_names: joints.iter().map(|s| (*s).to_owned()).collect(),
            times_s: (0..n).map(|i| i as f64 * 0.1).collect(),
            joints: (0..n)
                .map(|i| (0..dof).map(|k| (i * 10 + k) as f64).collect())
                .collect(),
            ee_poses: (0..n)
                .map(|i| {
                    let mut t = Transform::IDENTITY;
                    t.trans.x = i as f64;
                    t
                })
                .collect(),
            gripper_closed: (0..n).map(|i| i >= n / 2).collect(),
            finger_opening_m: None,
        }
    }

    #[test]
    fn concatenates_episodes_with_offsets_and_the_state_action_view() {
        let a = demo("a", &["j1", "j2"], 4);
        let b = demo("b", &["j1", "j2"], 3);
        let arrays = DatasetArrays::from_episodes(&[a.clone(), b.clone()]).unwrap();
        assert_eq!(arrays.step_offsets, vec![0, 4, 7]);
        assert_eq!(arrays.sample_offsets, vec![0, 3, 5]);
        assert_eq!(arrays.sample_episode, vec![0, 0, 0, 1, 1]);
        assert_eq!(arrays.sample_step, vec![0, 1, 2, 0, 1]);
        let (sa, aa) = a.state_action();
        let (sb, ab) = b.state_action();
        let flat = |v: Vec<Vec<f64>>| v.into_iter().flatten().collect::<Vec<_>>();
        let mut states = flat(sa);
        states.extend(flat(sb));
        let mut actions = flat(aa);
        actions.extend(flat(ab));
        assert_eq!(arrays.states, states);
        assert_eq!(arrays.actions, actions);
        assert_eq!(arrays.ee_poses.len(), 7 * 16);
        assert_eq!(arrays.ee_poses[16 + 3], 1.0); // step 1: x = 1
        assert_eq!(arrays.ee_poses[15], 1.0);
        assert!(arrays.finger_opening_m.iter().all(|v| v.is_nan()));
        assert_eq!(arrays.state_dim(), 3);
    }

    #[test]
    fn rejects_episodes_with_other_joints() {
        let a = demo("a", &["j1", "j2"], 4);
        let b = demo("b", &["j1", "j3"], 4);
        let err = DatasetArrays::from_episodes(&[a, b]).unwrap_err();
        assert!(err.to_string().contains("differ"), "{err}");
    }

    #[test]
    fn rejects_invalid_episodes() {
        let mut a = demo("a", &["j1"], 3);
        a.joints[1][0] = f64::NAN;
        assert!(DatasetArrays::from_episodes(&[a]).is_err());
    }
}
