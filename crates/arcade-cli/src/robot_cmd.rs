//! `arcade-cli robot`: inspect a robot model.

use std::path::PathBuf;

use anyhow::{Result, bail};
use arcade_core::group::{load_group, planning_groups};
use arcade_core::ik::{IkOptions, IkSolver, IkTarget};
use arcade_core::{LoadOptions, Robot, Transform};
use clap::Args;
use rand::SeedableRng;
use serde_json::{Value, json};

/// Arguments of `arcade-cli robot`.
#[derive(Args, Debug)]
pub struct RobotArgs {
    /// A URDF file (default: the embedded Fetch).
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// A directory that holds ROS packages, for `package://` mesh URIs (repeatable;
    /// ROS_PACKAGE_PATH is searched too). NAME=DIR maps one package.
    #[arg(long = "package-dir", value_name = "DIR|NAME=DIR")]
    pub package_dirs: Vec<String>,
    /// Planning group (default: the robot's first group, `arm` for Fetch).
    #[arg(long)]
    pub group: Option<String>,
    /// Tip link instead of the group's own (e.g. wrist_roll_link).
    #[arg(long)]
    pub tip: Option<String>,
    /// Hold a joint outside the group at a value: NAME=VALUE (repeatable), e.g. torso_lift_joint=0.2.
    #[arg(long = "hold", value_name = "NAME=VALUE")]
    pub hold: Vec<String>,
    /// A configuration of the group, comma separated (radians / metres): prints FK.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub q: Option<Vec<f64>>,
    /// With --q: print the poses of all links, not only the tip.
    #[arg(long)]
    pub all_links: bool,
    /// Solve IK for a target: x,y,z (position only) or x,y,z,qw,qx,qy,qz (pose), base frame.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub ik: Option<Vec<f64>>,
    /// Seed of the IK restarts.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

fn pose_json(t: &Transform) -> Value {
    let r = t.rot;
    json!({
        "xyz": [t.trans.x, t.trans.y, t.trans.z],
        "quat_wxyz": t.quat_wxyz(),
        "R": [[r[(0,0)], r[(0,1)], r[(0,2)]], [r[(1,0)], r[(1,1)], r[(1,2)]], [r[(2,0)], r[(2,1)], r[(2,2)]]],
    })
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// The load options of `--package-dir` values (`DIR` or `NAME=DIR`;
/// `ROS_PACKAGE_PATH` is searched after them).
pub fn load_options(package_dirs: &[String]) -> LoadOptions {
    LoadOptions::from_package_entries(package_dirs)
}

/// Loads the robot that `--urdf` and `--package-dir` name.
pub fn load_robot(urdf: Option<&PathBuf>, package_dirs: &[String]) -> Result<Robot> {
    Ok(arcade_core::fetch::load_robot(
        urdf.map(PathBuf::as_path),
        &load_options(package_dirs),
    )?)
}

/// Runs the subcommand.
pub fn run(args: &RobotArgs) -> Result<()> {
    let robot = load_robot(args.urdf.as_ref(), &args.package_dirs)?;
    let groups = planning_groups(&robot);
    let held = crate::common::parse_hold(&args.hold)?;
    let group_name = match (&args.group, groups.first()) {
        (Some(g), _) => g.clone(),
        (None, Some(g)) => g.name.clone(),
        (None, None) => bail!(
            "robot '{}' has no movable joints, in {}",
            robot.name,
            robot.origin
        ),
    };
    let chain = load_group(&robot, &group_name, args.tip.as_deref(), &held)?;
    let joints: Vec<Value> = robot
        .joints
        .iter()
        .map(|j| {
            json!({
                "name": j.name,
                "type": j.kind.as_str(),
                "parent": robot.links[j.parent].name,
                "child": robot.links[j.child].name,
                "axis": [j.axis.x, j.axis.y, j.axis.z],
                "origin": pose_json(&j.origin),
                "lower": finite_or_null(j.limits.lower),
                "upper": finite_or_null(j.limits.upper),
                "velocity": j.limits.velocity,
                "effort": j.limits.effort,
                "acceleration": j.limits.acceleration,
            })
        })
        .collect();
    let mut out = json!({
        "robot": robot.name,
        "source": robot.origin,
        "links": robot.links.len(),
        "joints": joints,
        "groups": groups.iter().map(|g| json!({
            "name": g.name, "base_link": g.base_link, "tip_link": g.tip_link, "joints": g.joints,
        })).collect::<Vec<_>>(),
        "group": {
            "name": chain.name,
            "base_link": chain.base_link,
            "tip_link": chain.tip_link,
            "joints": chain.joint_names(),
            "held": held,
        },
    });
    if let Some(q) = &args.q {
        chain.check_configuration(q)?;
        let tip = chain.fk(q)?;
        let mut fk = json!({ "q": q, "tip": pose_json(&tip) });
        if args.all_links {
            let mut full = vec![0.0; robot.joints.len()];
            let mut poses = vec![Transform::IDENTITY; robot.links.len()];
            chain.link_poses(&robot, q, &mut full, &mut poses)?;
            let links: serde_json::Map<String, Value> = robot
                .links
                .iter()
                .zip(&poses)
                .map(|(l, t)| (l.name.clone(), pose_json(t)))
                .collect();
            fk["links"] = Value::Object(links);
        }
        out["fk"] = fk;
    }
    if let Some(t) = &args.ik {
        let target = match t.as_slice() {
            [x, y, z] => IkTarget::Position(nalgebra::Vector3::new(*x, *y, *z)),
            [x, y, z, qw, qx, qy, qz] => {
                let quat = nalgebra::Quaternion::new(*qw, *qx, *qy, *qz);
                if !(quat.norm() > 1e-9) {
                    bail!("--ik: the quaternion ({qw}, {qx}, {qy}, {qz}) has zero length");
                }
                let iso = nalgebra::Isometry3::from_parts(
                    nalgebra::Translation3::new(*x, *y, *z),
                    nalgebra::UnitQuaternion::from_quaternion(quat),
                );
                IkTarget::Pose(Transform::from_isometry(&iso))
            }
            _ => bail!(
                "--ik expects 3 values (x,y,z) or 7 (x,y,z,qw,qx,qy,qz), got {}",
                t.len()
            ),
        };
        let mut solver = IkSolver::new(&chain);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
        let sol = solver.solve(&target, args.q.as_deref(), &IkOptions::default(), &mut rng)?;
        out["ik"] = json!({
            "q": sol.q,
            "position_error_m": sol.position_error_m,
            "rotation_error_rad": sol.rotation_error_rad,
            "attempts": sol.attempts,
            "tip": pose_json(&chain.fk(&sol.q)?),
        });
    }
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
