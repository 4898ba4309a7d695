//! Kinesthetic teaching: demonstrations from ROS 2 bags of `/joint_states`,
//! the paper's baseline (tau_ki), and simulated kinesthetic recordings of the
//! built-in tasks.
//!
//! # Import ([`import_joint_states`], [`import_bag`])
//! A robot publishes its whole joint list (a Fetch: wheels, torso, head, arm,
//! fingers), not always in the same order, sometimes split over several
//! messages (an arm driver and a gripper driver). The importer keeps the latest
//! value of every joint it has seen and emits one step per message once every
//! joint of the group has been seen; joints are picked by name, so the order
//! in the messages does not matter.
//!
//! - Gripper: the finger joints ([`BagImportOptions::finger_joints`], Fetch's
//!   `l/r_gripper_finger_joint` by default) give the finger opening (the sum of
//!   the joint values, m); the binary state closes when the opening falls below
//!   [`BagImportOptions::close_below_m`] and opens when it rises above
//!   [`BagImportOptions::open_above_m`] (hysteresis). A bag without finger
//!   joints gives an always-open gripper and no opening, reported.
//! - Trimming ([`BagImportOptions::trim_still`]): a teacher starts and stops the
//!   recording with the robot at rest. Leading (trailing) steps where no group
//!   or finger joint has moved more than [`BagImportOptions::still_threshold`]
//!   from the first (last) step are dropped, except the last (first) of them,
//!   so the demo starts and ends at rest.
//! - Resampling ([`BagImportOptions::resample_hz`]): joint values and the
//!   finger opening are interpolated linearly at `t0 + k / rate`; the gripper
//!   state is the one of the latest sample at or before each time.
//! - p_i is computed by FK of the group chain.
//!
//! Errors: no steps, missing group joints (the message lists what the bag
//! has), non-finite values, timestamps that go backwards or repeat (the index
//! is named), an implausible rate.
//!
//! # Simulated recordings ([`simulated_kinesthetic_recording`])
//! The built-in tasks' kinesthetic demos are produced as a real one would be:
//! the task's hand key frames are followed by the arm (through IK, without
//! tracking noise, the way a person guiding the arm by hand moves smoothly),
//! the fingers close and open over a fraction of a second and stop on the
//! object's width, the robot rests a second before and after, every joint of
//! the robot is published at 100 Hz in a shuffled (seeded) order with a
//! little encoder noise, and the result is written as a rosbag2 MCAP file that
//! goes through [`import_bag`].

use std::collections::HashMap;
use std::path::Path;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

use crate::chain::KinematicChain;
use crate::demo::{DemoMeta, DemoSource, Demonstration};
use crate::error::{Error, Result};
use crate::fetch::{FETCH_FINGER_JOINTS, FETCH_TORSO_JOINT};
use crate::mcap_io::{JointStateSample, read_joint_state_bag, write_joint_state_bag};
use crate::retarget::{RetargetOptions, retarget};
use crate::robot::Robot;
use crate::task::Task;

/// How a bag becomes a demonstration.
#[derive(Clone, Debug)]
pub struct BagImportOptions {
    /// Drop still periods at the start and end.
    pub trim_still: bool,
    /// Largest change (rad or m) from the first / last step that counts as still.
    pub still_threshold: f64,
    /// Resample at this rate (Hz); `None` keeps the bag's own steps.
    pub resample_hz: Option<f64>,
    /// Finger joints whose values add up to the finger opening.
    pub finger_joints: Vec<String>,
    /// The gripper closes when the opening falls below this (m).
    pub close_below_m: f64,
    /// The gripper opens when the opening rises above this (m).
    pub open_above_m: f64,
}

impl Default for BagImportOptions {
    fn default() -> Self {
        Self {
            trim_still: true,
            still_threshold: 2e-3,
            resample_hz: Some(30.0),
            finger_joints: FETCH_FINGER_JOINTS.iter().map(|s| s.to_string()).collect(),
            close_below_m: 0.07,
            open_above_m: 0.08,
        }
    }
}

/// What the import did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct BagImportReport {
    /// `/joint_states` messages read.
    pub messages: usize,
    /// Steps with every group joint known, before trimming.
    pub steps_in: usize,
    /// Median interval between those steps (s).
    pub median_interval_s: f64,
    /// Seconds trimmed at the start.
    pub trimmed_start_s: f64,
    /// Seconds trimmed at the end.
    pub trimmed_end_s: f64,
    /// Steps in the demonstration.
    pub steps_out: usize,
    /// Duration of the demonstration (s).
    pub duration_s: f64,
    /// Whether the finger joints were found.
    pub fingers_found: bool,
    /// Largest change of each joint the group holds fixed over the demo (name, range).
    pub held_joint_ranges: Vec<(String, f64)>,
}

/// Values of `names` in the first sample that carries each of them, for holding
/// the joints a group does not control at their recorded values.
pub fn first_values(samples: &[JointStateSample], names: &[String]) -> HashMap<String, f64> {
    let mut out = HashMap::new();
    for s in samples {
        for (n, &v) in s.names.iter().zip(&s.position) {
            if names.contains(n) && v.is_finite() && !out.contains_key(n) {
                out.insert(n.clone(), v);
            }
        }
        if out.len() == names.len() {
            break;
        }
    }
    out
}

fn bad(origin: &str, reason: String) -> Error {
    Error::InvalidArgument {
        what: "joint-state recording".into(),
        reason: format!("{reason}, in {origin}"),
    }
}

/// Turns `/joint_states` messages into a demonstration of `chain` (see the
/// module docs). `origin` names the input in error messages.
pub fn import_joint_states(
    samples: &[JointStateSample],
    chain: &KinematicChain,
    options: &BagImportOptions,
    meta: DemoMeta,
    origin: &str,
) -> Result<(Demonstration, BagImportReport)> {
    if !(options.still_threshold.is_finite() && options.still_threshold >= 0.0) {
        return Err(bad(origin, "the still threshold must be >= 0".into()));
    }
    if !(options.close_below_m < options.open_above_m) {
        return Err(bad(
            origin,
            format!(
                "close_below_m {} must be below open_above_m {}",
                options.close_below_m, options.open_above_m
            ),
        ));
    }
    if let Some(r) = options.resample_hz
        && !(r.is_finite() && r > 0.0 && r <= 10_000.0)
    {
        {
            return Err(bad(
                origin,
                format!("resample rate {r} Hz must be in (0, 10000]"),
            ));
        }
    }
    if samples.is_empty() {
        return Err(bad(origin, "there are no /joint_states messages".into()));
    }
    let names = chain.joint_names();
    let dof = names.len();
    let held: Vec<String> = {
        let mut v: Vec<String> = samples
            .iter()
            .flat_map(|s| s.names.iter())
            .filter(|n| !names.contains(n) && !options.finger_joints.contains(n))
            .cloned()
            .collect();
        v.sort();
        v.dedup();
        v
    };
    // Column of every tracked joint: group joints, then fingers, then the rest.
    let mut column: HashMap<&str, usize> = HashMap::new();
    for (i, n) in names.iter().enumerate() {
        column.insert(n, i);
    }
    for (i, n) in options.finger_joints.iter().enumerate() {
        column.entry(n).or_insert(dof + i);
    }
    let nf = options.finger_joints.len();
    for (i, n) in held.iter().enumerate() {
        column.entry(n).or_insert(dof + nf + i);
    }
    let width = dof + nf + held.len();
    let mut latest = vec![f64::NAN; width];
    let mut times: Vec<f64> = Vec::new();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut t_prev: Option<(u64, usize)> = None;
    let t0 = samples[0].time_ns;
    for (m, s) in samples.iter().enumerate() {
        if let Some((tp, mp)) = t_prev
            && s.time_ns <= tp
        {
            {
                return Err(bad(
                    origin,
                    format!(
                        "timestamps do not increase: message {m} is stamped {} ns, message {mp} {} ns",
                        s.time_ns, tp
                    ),
                ));
            }
        }
        t_prev = Some((s.time_ns, m));
        let mut touches_group = false;
        for (n, &v) in s.names.iter().zip(&s.position) {
            if let Some(&c) = column.get(n.as_str()) {
                if !v.is_finite() {
                    return Err(bad(origin, format!("joint '{n}' is {v} in message {m}")));
                }
                latest[c] = v;
                touches_group |= c < dof + nf;
            }
        }
        if touches_group && latest[..dof].iter().all(|v| v.is_finite()) {
            times.push((s.time_ns - t0) as f64 * 1e-9);
            rows.push(latest.clone());
        }
    }
    if rows.is_empty() {
        let seen: Vec<&str> = {
            let mut v: Vec<&str> = samples
                .iter()
                .flat_map(|s| s.names.iter().map(String::as_str))
                .collect();
            v.sort();
            v.dedup();
            v
        };
        let missing: Vec<&str> = names
            .iter()
            .map(String::as_str)
            .filter(|n| !seen.contains(n))
            .collect();
        return Err(bad(
            origin,
            format!(
                "the messages lack the group's joints {} (they carry: {})",
                missing.join(", "),
                seen.join(", ")
            ),
        ));
    }
    let fingers_found = nf > 0
        && rows
            .iter()
            .any(|r| r[dof..dof + nf].iter().all(|v| v.is_finite()));
    let mut report = BagImportReport {
        messages: samples.len(),
        steps_in: rows.len(),
        fingers_found,
        ..Default::default()
    };
    let mut intervals: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    intervals.sort_by(f64::total_cmp);
    report.median_interval_s = intervals.get(intervals.len() / 2).copied().unwrap_or(0.0);

    // Trim still periods (group and finger joints only).
    let moved = |a: &[f64], b: &[f64]| {
        a[..dof + nf]
            .iter()
            .zip(&b[..dof + nf])
            .any(|(x, y)| x.is_finite() && y.is_finite() && (x - y).abs() > options.still_threshold)
    };
    let (mut lo, mut hi) = (0, rows.len() - 1);
    if options.trim_still {
        let first_move = rows.iter().position(|r| moved(r, &rows[0]));
        let last_move = rows.iter().rposition(|r| moved(r, &rows[rows.len() - 1]));
        if let (Some(f), Some(l)) = (first_move, last_move) {
            lo = f.saturating_sub(1);
            hi = (l + 1).min(rows.len() - 1);
        }
        report.trimmed_start_s = times[lo] - times[0];
        report.trimmed_end_s = times[rows.len() - 1] - times[hi];
    }
    let times = &times[lo..=hi];
    let rows = &rows[lo..=hi];

    // Finger opening and gripper state per step, before resampling.
    let opening: Option<Vec<f64>> = fingers_found.then(|| {
        let mut last = 0.0;
        rows.iter()
            .map(|r| {
                let f = &r[dof..dof + nf];
                if f.iter().all(|v| v.is_finite()) {
                    last = f.iter().sum();
                }
                last
            })
            .collect()
    });
    let closed: Vec<bool> = match &opening {
        Some(o) => {
            let mut c = false;
            o.iter()
                .map(|&w| {
                    if c && w > options.open_above_m {
                        c = false;
                    } else if !c && w < options.close_below_m {
                        c = true;
                    }
                    c
                })
                .collect()
        }
        None => vec![false; rows.len()],
    };
    for (i, n) in held.iter().enumerate() {
        let c = dof + nf + i;
        let vals = rows.iter().map(|r| r[c]).filter(|v| v.is_finite());
        let (mn, mx) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        if mn.is_finite() {
            report.held_joint_ranges.push((n.clone(), mx - mn));
        }
    }

    let t_start = times[0];
    let (out_t, out_q, out_open, out_closed): Resampled = match options.resample_hz {
        None => (
            times.iter().map(|t| t - t_start).collect(),
            rows.iter().map(|r| r[..dof].to_vec()).collect(),
            opening.clone(),
            closed.clone(),
        ),
        Some(rate) => {
            let duration = times[times.len() - 1] - t_start;
            let n = (duration * rate).floor() as usize + 1;
            let mut ot = Vec::with_capacity(n);
            let mut oq = Vec::with_capacity(n);
            let mut oo = Vec::with_capacity(n);
            let mut oc = Vec::with_capacity(n);
            let mut j = 0;
            for k in 0..n {
                let t = t_start + k as f64 / rate;
                while j + 1 < times.len() - 1 && times[j + 1] <= t {
                    j += 1;
                }
                let (ta, tb) = (times[j], times[(j + 1).min(times.len() - 1)]);
                let s = if tb > ta {
                    ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let b = (j + 1).min(times.len() - 1);
                oq.push(
                    (0..dof)
                        .map(|c| rows[j][c] + s * (rows[b][c] - rows[j][c]))
                        .collect(),
                );
                if let Some(o) = &opening {
                    oo.push(o[j] + s * (o[b] - o[j]));
                }
                // The state of the latest sample at or before t.
                oc.push(if s >= 1.0 { closed[b] } else { closed[j] });
                ot.push(t - t_start);
            }
            (ot, oq, opening.as_ref().map(|_| oo), oc)
        }
    };
    let ee_poses = out_q.iter().map(|q| chain.fk_unchecked(q)).collect();
    let demo = Demonstration {
        meta,
        joint_names: names,
        times_s: out_t,
        joints: out_q,
        ee_poses,
        gripper_closed: out_closed,
        finger_opening_m: out_open,
    };
    demo.validate()?;
    report.steps_out = demo.len();
    report.duration_s = demo.times_s.last().copied().unwrap_or(0.0);
    Ok((demo, report))
}

/// Times, joint rows, finger openings and gripper states of the output.
type Resampled = (Vec<f64>, Vec<Vec<f64>>, Option<Vec<f64>>, Vec<bool>);

/// Reads a rosbag2 MCAP file and imports it (see [`import_joint_states`]).
pub fn import_bag(
    path: &Path,
    chain: &KinematicChain,
    options: &BagImportOptions,
    meta: DemoMeta,
) -> Result<(Demonstration, BagImportReport)> {
    let samples = read_joint_state_bag(path)?;
    import_joint_states(
        samples.as_slice(),
        chain,
        options,
        meta,
        &path.display().to_string(),
    )
}

/// Metadata of an imported kinesthetic demonstration.
pub fn kinesthetic_meta(id: &str, robot: &str, group: &str, task: Option<&str>) -> DemoMeta {
    DemoMeta {
        source: DemoSource::Kinesthetic,
        ..crate::retarget::ar_meta(id, robot, group, task)
    }
}

/// Width of an object between the fingers (m): a box's y side (the fingers
/// close along the gripper's y axis), a cylinder's or sphere's diameter.
fn grip_width_m(shape: &crate::task::ObjectShape) -> f64 {
    use crate::task::ObjectShape;
    match *shape {
        ObjectShape::Box { size } => size[1],
        ObjectShape::Cylinder { radius, .. } | ObjectShape::Sphere { radius } => 2.0 * radius,
    }
}

/// Publishing rate of the simulated recording (Hz).
pub const SIMULATED_BAG_RATE_HZ: f64 = 100.0;

/// A simulated kinesthetic recording of `task` on the Fetch `robot`: every
/// joint of the robot per message, shuffled order, encoder noise, rest at both
/// ends (see the module docs). `chain` is the arm group with the torso held at
/// the task's height.
pub fn simulated_kinesthetic_recording(
    task: &Task,
    robot: &Robot,
    chain: &KinematicChain,
    seed: u64,
) -> Result<Vec<JointStateSample>> {
    // The teacher's hand path: the task's key frames without tracking noise.
    let frames = task.scripted_hand_recording(SIMULATED_BAG_RATE_HZ, 0.0, seed)?;
    let options = RetargetOptions {
        initial_q: Some(task.start_q.clone()),
        ..RetargetOptions::default()
    };
    let (arm, _) = retarget(
        &frames,
        chain,
        &options,
        kinesthetic_meta("teacher", &robot.name, &chain.name, Some(task.kind.name())),
        "simulated kinesthetic recording",
    )?;
    // Finger opening per step: open 0.1 m; closed on the task object's width.
    let grip_width = task
        .objects
        .iter()
        .find(|o| o.task_object)
        .map(|o| grip_width_m(&o.shape))
        .unwrap_or(0.0);
    let open = 0.10;
    let closing_s = 0.3;
    let dt = 1.0 / SIMULATED_BAG_RATE_HZ;
    let mut opening = Vec::with_capacity(arm.len());
    let mut w: f64 = if arm.gripper_closed[0] {
        grip_width
    } else {
        open
    };
    let rate = (open - grip_width).max(0.0) / closing_s;
    for &c in &arm.gripper_closed {
        w = if c {
            (w - rate * dt).max(grip_width)
        } else {
            (w + rate * dt).min(open)
        };
        opening.push(w);
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x6b69_6e65);
    let noise = Normal::new(0.0, 1e-4).map_err(|e| Error::InvalidArgument {
        what: "encoder noise".into(),
        reason: e.to_string(),
    })?;
    let rest = (SIMULATED_BAG_RATE_HZ * 1.0) as usize;
    let steps = arm.len() + 2 * rest;
    let t0_ns: u64 = 1_700_000_000_000_000_000;
    let mut out = Vec::with_capacity(steps);
    let mut order: Vec<usize> = (0..robot.joints.len())
        .filter(|&j| robot.joints[j].kind.is_movable())
        .collect();
    let arm_names = chain.joint_names();
    for k in 0..steps {
        let i = k.saturating_sub(rest).min(arm.len() - 1);
        order.shuffle(&mut rng);
        let mut names = Vec::with_capacity(order.len());
        let mut position = Vec::with_capacity(order.len());
        for &j in &order {
            let name = &robot.joints[j].name;
            let exact = if let Some(a) = arm_names.iter().position(|n| n == name) {
                arm.joints[i][a]
            } else if FETCH_FINGER_JOINTS.contains(&name.as_str()) {
                opening[i] / 2.0
            } else if name == FETCH_TORSO_JOINT {
                task.torso_height_m
            } else {
                0.0
            };
            names.push(name.clone());
            position.push(exact + noise.sample(&mut rng));
        }
        out.push(JointStateSample {
            time_ns: t0_ns + (k as f64 * dt * 1e9).round() as u64,
            names,
            position,
        });
    }
    Ok(out)
}

/// Writes [`simulated_kinesthetic_recording`] as a rosbag2 MCAP file.
pub fn write_simulated_kinesthetic_bag(
    path: &Path,
    task: &Task,
    robot: &Robot,
    chain: &KinematicChain,
    seed: u64,
) -> Result<()> {
    let samples = simulated_kinesthetic_recording(task, robot, chain, seed)?;
    write_joint_state_bag(path, &samples, &[])
}
