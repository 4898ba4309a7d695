//! The rule-based reviewer: an automatic stand-in for the user's review of
//! candidates (the paper's step 3), for runs without a person (`arcade-cli
//! review --auto`), tests, and the embedded default of `scale`.
//!
//! The paper's users rejected candidates for three reasons; each has a rule
//! here, with a stated, configurable threshold ([`ReviewRules`]), measured
//! against the demonstration the candidate was generated from:
//!
//! 1. **Unnatural motion**: the largest joint step between two samples is
//!    above `joint_step_ratio` times the demo's largest step (and above
//!    `joint_step_floor_rad`); the RMS joint jerk is above `jerk_ratio` times
//!    the demo's (and above `jerk_floor_rad_s3`); or the joint-space or
//!    end-effector path is longer than `path_ratio` times the demo's. Jerk
//!    and path lengths are measured after a centred moving average over
//!    `smoothing_steps` steps, on the demo and the candidate alike, so that
//!    the jitter of a hand-tracked demo does not count as motion.
//! 2. **Hazardous motion**: at some step the robot comes within
//!    `clearance_margin_m` of an obstacle (the table or any scene object the
//!    task does not move). Checked by the exact checker (parry3d) against
//!    the scene with every obstacle grown by the margin (boxes and cylinders
//!    grow by the margin on each side, spheres in radius; meshes are not
//!    grown), so "within the margin" is exact for faces and conservative by
//!    at most `margin * (sqrt(3) - 1)` at box corners. Where the task itself
//!    brings the gripper close to the table (grasping an object on it,
//!    pushing one along it) the demo comes as close, so two kinds of steps are
//!    exempt: those within `contact_window_s` of one of the candidate's key
//!    poses, and those whose end effector is within `contact_radius_m` of a
//!    place where the demo itself is within the margin.
//! 3. **Departure from the user's intent**: the end-effector path is far
//!    from the demo's: the DTW distance between the two position series
//!    divided by the square root of the longer one's length (about the RMS
//!    distance between matched points, in metres) is above
//!    `intent_distance_m`.
//!
//! Before these, the key-pose rule ([`KeyPoseRule`]) checks that the
//! candidate does the task's essential moves: it passes through every key
//! pose of the demo, grasps and releases as often, and ends where the demo
//! ends.
//!
//! [`Reviewer::review`] applies every rule and returns all reasons, so that
//! a rejection prints why.
//!
//! The defaults were chosen on the built-in demos of the four tasks (see
//! `docs/review.md`): they accept candidates that move like the demo and
//! reject ones that detour, jump or graze obstacles. They are rules, not a
//! person: say so wherever their verdicts are used.

use arcade_core::demo::Demonstration;
use arcade_core::scene::{Scene, SceneShape};
use arcade_core::{KinematicChain, Robot};
use arcade_dtw::{Series, dtw};
use serde::{Deserialize, Serialize};

use crate::collision::ExactChecker;
use crate::error::Result;
use crate::world::World;

/// The key-pose rule: the candidate passes through the demo's key poses,
/// grasps and releases as often, and ends where the demo ends.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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

/// The thresholds of the rule-based reviewer (see the module docs).
/// Its serde form (`{"path_ratio": 2.5, ...}`, missing fields at their
/// defaults) is how the Python package passes rules.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReviewRules {
    /// Key poses, grasps and the end.
    pub key_poses: KeyPoseRule,
    /// Largest joint step allowed, as a multiple of the demo's largest step.
    pub joint_step_ratio: f64,
    /// A joint step up to this is never a jump (rad).
    pub joint_step_floor_rad: f64,
    /// RMS joint jerk allowed, as a multiple of the demo's.
    pub jerk_ratio: f64,
    /// An RMS jerk up to this is never unnatural (rad/s^3).
    pub jerk_floor_rad_s3: f64,
    /// Joint-space and end-effector path length allowed, as a multiple of the demo's.
    pub path_ratio: f64,
    /// Clearance to obstacles required (m); 0 turns the rule off.
    pub clearance_margin_m: f64,
    /// Steps within this time of a key pose are exempt from the clearance rule (s).
    pub contact_window_s: f64,
    /// Steps whose end effector is within this distance of a place where the
    /// demo itself comes within the margin are exempt from the clearance rule (m).
    pub contact_radius_m: f64,
    /// Largest end-effector path distance from the demo's (DTW / sqrt(length), m).
    pub intent_distance_m: f64,
    /// Steps of the moving average applied before jerk and path lengths.
    pub smoothing_steps: usize,
}

impl Default for ReviewRules {
    fn default() -> Self {
        Self::from(KeyPoseRule::default())
    }
}

impl From<KeyPoseRule> for ReviewRules {
    fn from(key_poses: KeyPoseRule) -> Self {
        Self {
            key_poses,
            joint_step_ratio: 3.0,
            joint_step_floor_rad: 0.05,
            jerk_ratio: 10.0,
            jerk_floor_rad_s3: 50.0,
            path_ratio: 2.0,
            clearance_margin_m: 0.02,
            contact_window_s: 0.5,
            contact_radius_m: 0.05,
            intent_distance_m: 0.05,
            smoothing_steps: 9,
        }
    }
}

impl ReviewRules {
    /// One line naming the rules, for output.
    pub fn describe(&self) -> String {
        format!(
            "rule-based reviewer: key poses within {} m / {} rad, same grasps and releases; \
             joint steps <= {}x the demo's, RMS jerk <= {}x, paths <= {}x as long; \
             clearance >= {} m to obstacles (except near key poses and where the demo is as close); end-effector path within {} m of the demo's (DTW)",
            self.key_poses.position_tolerance_m,
            self.key_poses.rotation_tolerance_rad,
            self.joint_step_ratio,
            self.jerk_ratio,
            self.path_ratio,
            self.clearance_margin_m,
            self.intent_distance_m,
        )
    }

    fn check(&self) -> Result<()> {
        let fields = [
            ("joint_step_ratio", self.joint_step_ratio),
            ("joint_step_floor_rad", self.joint_step_floor_rad),
            ("jerk_ratio", self.jerk_ratio),
            ("jerk_floor_rad_s3", self.jerk_floor_rad_s3),
            ("path_ratio", self.path_ratio),
            ("clearance_margin_m", self.clearance_margin_m),
            ("contact_window_s", self.contact_window_s),
            ("contact_radius_m", self.contact_radius_m),
            ("intent_distance_m", self.intent_distance_m),
            ("position_tolerance_m", self.key_poses.position_tolerance_m),
            (
                "rotation_tolerance_rad",
                self.key_poses.rotation_tolerance_rad,
            ),
        ];
        for (name, v) in fields {
            if !(v.is_finite() && v >= 0.0) {
                return Err(crate::Error::Core(arcade_core::Error::InvalidArgument {
                    what: format!("review rule {name}"),
                    reason: format!("{v} must be a finite number >= 0"),
                }));
            }
        }
        Ok(())
    }
}

/// What the reviewer measured on one trajectory.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MotionMetrics {
    /// Largest change of one joint between two consecutive steps (rad).
    pub max_joint_step_rad: f64,
    /// RMS over steps of the norm of the joint jerk (rad/s^3).
    pub rms_jerk_rad_s3: f64,
    /// Joint-space path length (sum of step norms, rad).
    pub joint_path_rad: f64,
    /// End-effector path length (m).
    pub ee_path_m: f64,
}

/// Centred moving average over `window` steps (shorter at the ends).
fn smooth(rows: &[Vec<f64>], window: usize) -> Vec<Vec<f64>> {
    let half = window / 2;
    if half == 0 || rows.is_empty() {
        return rows.to_vec();
    }
    let n = rows.len();
    let dims = rows[0].len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(half), (i + half).min(n - 1));
            let k = (b - a + 1) as f64;
            (0..dims)
                .map(|d| rows[a..=b].iter().map(|r| r[d]).sum::<f64>() / k)
                .collect()
        })
        .collect()
}

/// `rows` sampled at `times` (increasing), linearly interpolated every `dt`.
fn resample(times: &[f64], rows: &[Vec<f64>], dt: f64) -> Vec<Vec<f64>> {
    let (Some(&t0), Some(&t1)) = (times.first(), times.last()) else {
        return Vec::new();
    };
    let steps = ((t1 - t0) / dt).floor() as usize;
    let mut out = Vec::with_capacity(steps + 1);
    let mut k = 0;
    for s in 0..=steps {
        let t = t0 + s as f64 * dt;
        while k + 2 < times.len() && times[k + 1] < t {
            k += 1;
        }
        let (ta, tb) = (times[k], times[(k + 1).min(times.len() - 1)]);
        let f = if tb > ta {
            ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (&rows[k], &rows[(k + 1).min(rows.len() - 1)]);
        out.push(a.iter().zip(b).map(|(x, y)| x + f * (y - x)).collect());
    }
    out
}

fn path_length(rows: &[Vec<f64>]) -> f64 {
    rows.windows(2)
        .map(|w| {
            w[0].iter()
                .zip(&w[1])
                .map(|(a, b)| (b - a) * (b - a))
                .sum::<f64>()
                .sqrt()
        })
        .sum()
}

impl MotionMetrics {
    /// The metrics of `demo`: the largest joint step on the raw samples;
    /// jerk and path lengths after a centred moving average over
    /// `smoothing_steps` steps (so that the jitter of a hand-tracked demo
    /// does not count as motion).
    pub fn of(demo: &Demonstration, smoothing_steps: usize) -> Self {
        let raw = &demo.joints;
        let t = &demo.times_s;
        let mut m = Self::default();
        for w in raw.windows(2) {
            for (a, b) in w[0].iter().zip(&w[1]) {
                m.max_joint_step_rad = m.max_joint_step_rad.max((b - a).abs());
            }
        }
        let q = &smooth(raw, smoothing_steps);
        m.joint_path_rad = path_length(q);
        let ee: Vec<Vec<f64>> = demo.ee_positions().iter().map(|p| p.to_vec()).collect();
        m.ee_path_m = path_length(&smooth(&ee, smoothing_steps));
        // Jerk by finite differences, on the smoothed joints resampled at
        // the median step (generated trajectories can have a short last
        // step before a waypoint, which would blow up a finite difference).
        let mut dts: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        dts.sort_by(f64::total_cmp);
        let dt = dts.get(dts.len() / 2).copied().unwrap_or(0.0);
        if dt > 0.0 && q.len() >= 4 {
            let u = resample(t, q, dt);
            let n = u.len();
            let mut sum = 0.0;
            for i in 0..n.saturating_sub(3) {
                let sq: f64 = (0..u[i].len())
                    .map(|k| {
                        let j = (u[i + 3][k] - 3.0 * u[i + 2][k] + 3.0 * u[i + 1][k] - u[i][k])
                            / (dt * dt * dt);
                        j * j
                    })
                    .sum();
                sum += sq;
            }
            if n > 3 {
                m.rms_jerk_rad_s3 = (sum / (n - 3) as f64).sqrt();
            }
        }
        m
    }
}

/// The reviewer's verdict on one candidate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// Whether every rule passed.
    pub accepted: bool,
    /// Why not: one line per failed rule, each naming the rule.
    pub reasons: Vec<String>,
    /// The candidate's motion metrics.
    pub metrics: MotionMetrics,
    /// End-effector path distance from the demo's (m; see the module docs).
    pub intent_distance_m: f64,
}

/// The rule-based reviewer of candidates generated from one demonstration.
pub struct Reviewer {
    rules: ReviewRules,
    demo: Demonstration,
    demo_metrics: MotionMetrics,
    demo_ee: Vec<f64>,
    /// End-effector positions of the demo's steps within the clearance margin.
    demo_close: Vec<nalgebra::Vector3<f64>>,
    hazard: Option<ExactChecker>,
}

impl std::fmt::Debug for Reviewer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reviewer")
            .field("rules", &self.rules)
            .field("demo", &self.demo.meta.id)
            .field("demo_metrics", &self.demo_metrics)
            .field("clearance_checked", &self.hazard.is_some())
            .finish()
    }
}

/// `scene` with every object the task does not move grown by `margin_m`.
pub fn inflated_scene(scene: &Scene, margin_m: f64) -> Scene {
    let mut out = scene.clone();
    for o in out.objects.iter_mut().filter(|o| !o.task_object) {
        match &mut o.shape {
            SceneShape::Box { size } => {
                for s in size.iter_mut() {
                    *s += 2.0 * margin_m;
                }
            }
            SceneShape::Cylinder { radius, length } => {
                *radius += margin_m;
                *length += 2.0 * margin_m;
            }
            SceneShape::Sphere { radius } => *radius += margin_m,
            SceneShape::Mesh { .. } => {}
        }
    }
    out
}

impl Reviewer {
    /// A reviewer of candidates of `demo` (group `chain` of `robot`) in
    /// `scene`. The demo should have its key poses.
    pub fn new(
        rules: ReviewRules,
        demo: &Demonstration,
        robot: &Robot,
        chain: &KinematicChain,
        scene: &Scene,
    ) -> Result<Self> {
        rules.check()?;
        let hazard = if rules.clearance_margin_m > 0.0 {
            let mut grown = inflated_scene(scene, rules.clearance_margin_m);
            // A fixed link (the base) within the margin of an obstacle would
            // make every configuration "hazardous": that pair is not the
            // motion's doing, so it is allowed.
            let mut checker = None;
            for _ in 0..=grown.objects.len() * 4 {
                let world = World::new(robot, chain, &grown, None)?;
                match world.exact.static_contact().cloned() {
                    Some((a, b)) => {
                        tracing::debug!(link = %a, object = %b, "fixed link within the clearance margin: pair allowed");
                        grown.allowed_collisions.push([a, b]);
                    }
                    None => {
                        checker = Some(world.exact);
                        break;
                    }
                }
            }
            checker
        } else {
            None
        };
        let demo_close = match &hazard {
            Some(c) => demo
                .joints
                .iter()
                .zip(&demo.ee_poses)
                .filter(|(q, _)| c.first_contact(q).is_some())
                .map(|(_, p)| p.trans)
                .collect(),
            None => Vec::new(),
        };
        Ok(Self {
            rules,
            demo: demo.clone(),
            demo_metrics: MotionMetrics::of(demo, rules.smoothing_steps),
            demo_ee: demo.ee_positions().into_iter().flatten().collect(),
            demo_close,
            hazard,
        })
    }

    /// The rules.
    pub fn rules(&self) -> &ReviewRules {
        &self.rules
    }

    /// The demo's motion metrics (the reference of the ratios).
    pub fn demo_metrics(&self) -> &MotionMetrics {
        &self.demo_metrics
    }

    /// One line naming the rules, for output.
    pub fn describe(&self) -> String {
        self.rules.describe()
    }

    /// The verdict on `candidate`, with every reason it fails.
    pub fn review(&self, candidate: &Demonstration) -> Verdict {
        let r = &self.rules;
        let d = &self.demo_metrics;
        let m = MotionMetrics::of(candidate, r.smoothing_steps);
        let mut reasons = Vec::new();
        if let Err(why) = r.key_poses.review(&self.demo, candidate) {
            reasons.push(format!("task: {why}"));
        }
        // Unnatural motion.
        let step_limit = (r.joint_step_ratio * d.max_joint_step_rad).max(r.joint_step_floor_rad);
        if m.max_joint_step_rad > step_limit {
            reasons.push(format!(
                "unnatural motion: a joint jumps {:.3} rad in one step (limit {:.3} = {}x the demo's {:.3}, at least {})",
                m.max_joint_step_rad,
                step_limit,
                r.joint_step_ratio,
                d.max_joint_step_rad,
                r.joint_step_floor_rad
            ));
        }
        let jerk_limit = (r.jerk_ratio * d.rms_jerk_rad_s3).max(r.jerk_floor_rad_s3);
        if m.rms_jerk_rad_s3 > jerk_limit {
            reasons.push(format!(
                "unnatural motion: RMS joint jerk {:.1} rad/s^3 (limit {:.1} = {}x the demo's {:.1}, at least {})",
                m.rms_jerk_rad_s3, jerk_limit, r.jerk_ratio, d.rms_jerk_rad_s3, r.jerk_floor_rad_s3
            ));
        }
        if m.joint_path_rad > r.path_ratio * d.joint_path_rad {
            reasons.push(format!(
                "unnatural motion: joint path {:.2} rad is {:.1}x the demo's {:.2} (limit {}x)",
                m.joint_path_rad,
                m.joint_path_rad / d.joint_path_rad.max(1e-12),
                d.joint_path_rad,
                r.path_ratio
            ));
        }
        if m.ee_path_m > r.path_ratio * d.ee_path_m {
            reasons.push(format!(
                "unnatural motion: end-effector path {:.3} m is {:.1}x the demo's {:.3} m (limit {}x)",
                m.ee_path_m,
                m.ee_path_m / d.ee_path_m.max(1e-12),
                d.ee_path_m,
                r.path_ratio
            ));
        }
        // Hazardous motion.
        if let Some(checker) = &self.hazard {
            let keys: Vec<f64> = candidate
                .meta
                .key_pose_indices
                .iter()
                .filter_map(|&k| candidate.times_s.get(k).copied())
                .collect();
            let r2 = r.contact_radius_m * r.contact_radius_m;
            for (i, q) in candidate.joints.iter().enumerate() {
                let t = candidate.times_s.get(i).copied().unwrap_or(0.0);
                if keys.iter().any(|k| (k - t).abs() <= r.contact_window_s) {
                    continue;
                }
                if r.contact_radius_m > 0.0
                    && let Some(p) = candidate.ee_poses.get(i)
                    && self
                        .demo_close
                        .iter()
                        .any(|c| (c - p.trans).norm_squared() <= r2)
                {
                    continue;
                }
                if let Some((a, b)) = checker.first_contact(q) {
                    reasons.push(format!(
                        "hazardous motion: '{a}' comes within {} m of '{b}' at step {i} (t = {t:.2} s)",
                        r.clearance_margin_m
                    ));
                    break;
                }
            }
        }
        // Departure from intent.
        let cand_ee: Vec<f64> = candidate.ee_positions().into_iter().flatten().collect();
        let intent = match (Series::new(&self.demo_ee, 3), Series::new(&cand_ee, 3)) {
            (Ok(a), Ok(b)) => dtw::distance(a, b)
                .map(|x| x / (a.len().max(b.len()) as f64).sqrt())
                .unwrap_or(f64::INFINITY),
            _ => f64::INFINITY,
        };
        if !(intent <= r.intent_distance_m) {
            reasons.push(format!(
                "departs from the demo: end-effector path {intent:.3} m from the demo's (DTW, limit {} m)",
                r.intent_distance_m
            ));
        }
        Verdict {
            accepted: reasons.is_empty(),
            reasons,
            metrics: m,
            intent_distance_m: intent,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::generate::{GenerateOptions, Generator};
    use crate::pipeline::{DemoContext, load_scene};

    struct Setup {
        ctx: DemoContext,
        scene: Scene,
        candidate: Demonstration,
    }

    fn setup(task: &str) -> Setup {
        let ctx = DemoContext::builtin(task, "ar", 0).unwrap();
        let (scene, _) = load_scene(None, Some(task)).unwrap();
        let world = World::new(&ctx.robot, &ctx.chain, &scene, None).unwrap();
        let planning = world.planning_validator();
        let generator = Generator::new(
            &ctx.chain,
            &ctx.demo,
            &planning,
            &world.exact,
            GenerateOptions::default(),
        )
        .unwrap();
        let candidate = generator.candidate(0, 0).unwrap();
        Setup {
            ctx,
            scene,
            candidate,
        }
    }

    fn reviewer(s: &Setup, demo: &Demonstration, rules: ReviewRules) -> Reviewer {
        Reviewer::new(rules, demo, &s.ctx.robot, &s.ctx.chain, &s.scene).unwrap()
    }

    fn has(v: &Verdict, what: &str) -> bool {
        v.reasons.iter().any(|r| r.contains(what))
    }

    #[test]
    fn a_generated_candidate_and_the_demo_itself_pass() {
        let s = setup("push");
        let r = reviewer(&s, &s.ctx.demo, ReviewRules::default());
        let v = r.review(&s.candidate);
        assert!(v.accepted, "{:?}", v.reasons);
        let v = r.review(&s.ctx.demo);
        assert!(v.accepted, "{:?}", v.reasons);
        assert!(v.intent_distance_m < 1e-12);
    }

    #[test]
    fn a_joint_jump_is_unnatural() {
        let s = setup("reach");
        let r = reviewer(&s, &s.ctx.demo, ReviewRules::default());
        let mut c = s.candidate.clone();
        let mid = c.len() / 2;
        c.joints[mid][0] += 0.4;
        let v = r.review(&c);
        assert!(
            has(&v, "unnatural motion: a joint jumps"),
            "{:?}",
            v.reasons
        );
        assert!(v.metrics.max_joint_step_rad > 0.39);
    }

    #[test]
    fn vibration_is_unnatural_by_jerk() {
        let s = setup("reach");
        // The smooth candidate as the reference, no smoothing: a 3 Hz, 0.05 rad
        // tremor has an RMS jerk of about 0.05 * (2 pi 3)^3 * sqrt(7 / 2) = 630 rad/s^3.
        let rules = ReviewRules {
            smoothing_steps: 1,
            ..ReviewRules::default()
        };
        let r = reviewer(&s, &s.candidate, rules);
        let mut c = s.candidate.clone();
        for (row, t) in c.joints.iter_mut().zip(&s.candidate.times_s) {
            for q in row.iter_mut() {
                *q += 0.05 * (2.0 * std::f64::consts::PI * 3.0 * t).sin();
            }
        }
        let v = r.review(&c);
        assert!(has(&v, "RMS joint jerk"), "{:?}", v.reasons);
        assert!(v.metrics.rms_jerk_rad_s3 > 400.0, "{:?}", v.metrics);
        // The same tremor is accepted when the limit is raised above it.
        let loose = ReviewRules {
            jerk_ratio: 1e6,
            joint_step_ratio: 1e6,
            path_ratio: 1e6,
            ..rules
        };
        let v = reviewer(&s, &s.candidate, loose).review(&c);
        assert!(!has(&v, "jerk"), "{:?}", v.reasons);
    }

    #[test]
    fn going_back_and_forth_is_unnatural_by_path_length() {
        let s = setup("reach");
        let d = &s.ctx.demo;
        let r = reviewer(&s, d, ReviewRules::default());
        // The demo forwards, backwards and forwards again (3x the path, same places).
        let mut c = d.clone();
        let n = d.len();
        let dt = d.times_s[n - 1] - d.times_s[n - 2];
        let order: Vec<usize> = (0..n).chain((0..n - 1).rev()).chain(1..n).collect();
        c.times_s = (0..order.len()).map(|i| i as f64 * dt).collect();
        c.joints = order.iter().map(|&i| d.joints[i].clone()).collect();
        c.ee_poses = order.iter().map(|&i| d.ee_poses[i]).collect();
        c.gripper_closed = order.iter().map(|&i| d.gripper_closed[i]).collect();
        c.finger_opening_m = d
            .finger_opening_m
            .as_ref()
            .map(|f| order.iter().map(|&i| f[i]).collect());
        let v = r.review(&c);
        assert!(has(&v, "unnatural motion: joint path"), "{:?}", v.reasons);
        assert!(
            has(&v, "unnatural motion: end-effector path"),
            "{:?}",
            v.reasons
        );
        // With the path limit raised, the same motion passes that rule.
        let loose = ReviewRules {
            path_ratio: 3.5,
            ..ReviewRules::default()
        };
        let v = reviewer(&s, d, loose).review(&c);
        assert!(!has(&v, "unnatural motion"), "{:?}", v.reasons);
    }

    #[test]
    fn a_detour_departs_from_the_demo() {
        let s = setup("reach");
        let r = reviewer(&s, &s.ctx.demo, ReviewRules::default());
        let mut c = s.candidate.clone();
        let n = c.len();
        for p in &mut c.ee_poses[n / 4..3 * n / 4] {
            p.trans.z += 0.25;
        }
        let v = r.review(&c);
        assert!(has(&v, "departs from the demo"), "{:?}", v.reasons);
        assert!(v.intent_distance_m > 0.1, "{}", v.intent_distance_m);
    }

    #[test]
    fn grazing_the_table_is_hazardous_where_the_demo_does_not() {
        // Pushing along the table, the demo's gripper is within 2 cm of it:
        // with the exemptions off the demo itself is hazardous there.
        let s = setup("push");
        let strict = ReviewRules {
            contact_window_s: 0.0,
            contact_radius_m: 0.0,
            ..ReviewRules::default()
        };
        let v = reviewer(&s, &s.ctx.demo, strict).review(&s.ctx.demo);
        assert!(has(&v, "hazardous motion"), "{:?}", v.reasons);
        assert!(has(&v, "'table'"), "{:?}", v.reasons);
        // A margin of 0 turns the rule off.
        let off = ReviewRules {
            clearance_margin_m: 0.0,
            ..strict
        };
        let v = reviewer(&s, &s.ctx.demo, off).review(&s.ctx.demo);
        assert!(!has(&v, "hazardous"), "{:?}", v.reasons);
        // An obstacle the candidate passes close to, away from where the demo goes.
        let c = &s.candidate;
        let mut scene = s.scene.clone();
        let i = c.len() / 3;
        let p = c.ee_poses[i].trans;
        scene.objects.push(arcade_core::scene::SceneObject {
            name: "post".into(),
            shape: SceneShape::Sphere { radius: 0.01 },
            position: [p.x, p.y + 0.15, p.z],
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            task_object: false,
        });
        let rules = ReviewRules {
            clearance_margin_m: 0.2,
            contact_window_s: 0.0,
            contact_radius_m: 0.0,
            ..ReviewRules::default()
        };
        let r = Reviewer::new(rules, &s.ctx.demo, &s.ctx.robot, &s.ctx.chain, &scene).unwrap();
        let v = r.review(c);
        assert!(has(&v, "'post'"), "{:?}", v.reasons);
    }

    #[test]
    fn bad_thresholds_are_refused() {
        let s = setup("reach");
        for bad in [f64::NAN, -1.0, f64::INFINITY] {
            let rules = ReviewRules {
                path_ratio: bad,
                ..ReviewRules::default()
            };
            let e = Reviewer::new(rules, &s.ctx.demo, &s.ctx.robot, &s.ctx.chain, &s.scene)
                .unwrap_err()
                .to_string();
            assert!(e.contains("path_ratio"), "{e}");
        }
    }

    #[test]
    fn rules_read_from_json_with_defaults() {
        let r: ReviewRules = serde_json::from_str(r#"{"path_ratio": 3.5}"#).unwrap();
        assert_eq!(r.path_ratio, 3.5);
        assert_eq!(
            r.intent_distance_m,
            ReviewRules::default().intent_distance_m
        );
        assert!(serde_json::from_str::<ReviewRules>(r#"{"path_ration": 3.5}"#).is_err());
    }
}
