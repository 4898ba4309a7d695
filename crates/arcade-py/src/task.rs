//! Bindings of the paper's tasks for the simulator (`arcade.sim`): a task's
//! description (its embedded scene, goals, start configuration, held torso
//! height, the arm and finger joint names), a scene read from a file or
//! embedded, and the built-in demonstrations as `Demonstration` objects.
//!
//! Conversion only: descriptions cross as JSON text (the serde form of
//! `arcade_core::scene::Scene`, the format of docs/scene_format.md in JSON),
//! which the Python side parses.

use arcade_core::builtin::{BUILTIN_RATE_HZ, DemoKind, builtin_demo as core_builtin_demo};
use arcade_core::fetch::{FETCH_ARM_JOINTS, FETCH_FINGER_JOINTS, FETCH_TORSO_JOINT};
use arcade_core::task::{TABLE_TOP_Z_M, Task, TaskKind};
use arcade_plan::pipeline::fill_key_poses;
use pyo3::prelude::*;
use serde::Serialize;

use crate::dataset::Demonstration;
use crate::errors::{DatasetError, core_error};
use crate::plan::plan_error;
use crate::robot::Robot;

/// What the simulator needs to know about a task.
#[derive(Serialize)]
struct TaskDescription<'a> {
    /// CLI name (`reach`, `push`, `pick_and_place`, `pouring`).
    name: &'a str,
    /// The task's scene (objects and goals), as the planner sees it.
    scene: arcade_core::scene::Scene,
    /// Arm configuration the built-in demonstrations start from (rad).
    start_q: &'a [f64],
    /// Torso height held during the task (m).
    torso_height_m: f64,
    /// Height of the table top in the base frame (m).
    table_top_z_m: f64,
    /// The arm group's joints, in column order.
    arm_joints: Vec<&'a str>,
    /// The torso joint held at `torso_height_m`.
    torso_joint: &'a str,
    /// The gripper's finger joints.
    finger_joints: Vec<&'a str>,
    /// Rate of the built-in demonstrations (Hz).
    demo_rate_hz: f64,
}

fn to_json(value: &impl Serialize) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| DatasetError::new_err(format!("internal: {e}")))
}

/// The description of task `task` (`reach`, `push`, `pick_and_place`, `pouring`) as JSON.
/// Raises `InputError` for an unknown task name.
#[pyfunction]
fn task_json(task: &str) -> PyResult<String> {
    let kind = TaskKind::parse(task).map_err(core_error)?;
    let t = Task::new(kind);
    to_json(&TaskDescription {
        name: kind.name(),
        scene: t.scene(),
        start_q: &t.start_q,
        torso_height_m: t.torso_height_m,
        table_top_z_m: TABLE_TOP_Z_M,
        arm_joints: FETCH_ARM_JOINTS.to_vec(),
        torso_joint: FETCH_TORSO_JOINT,
        finger_joints: FETCH_FINGER_JOINTS.to_vec(),
        demo_rate_hz: BUILTIN_RATE_HZ,
    })
}

/// A scene as JSON: `scene` is a scene file (ARCADE or MoveIt YAML/JSON) or the name of an
/// embedded task scene. Raises `InputError` (unknown name, invalid scene), `FileError`.
#[pyfunction]
fn scene_json(py: Python<'_>, scene: &str) -> PyResult<String> {
    let (sc, _) = py
        .detach(|| arcade_plan::pipeline::load_scene(Some(scene), None))
        .map_err(plan_error)?;
    to_json(&sc)
}

/// The built-in demonstration of `task` recorded as `source` (`ar`: simulated hand tracking
/// retargeted by IK; `kinesthetic`: a simulated ROS 2 bag imported), seeded; on `robot`
/// (default: the embedded Fetch), with its key poses (Algorithm 1, default parameters): the same
/// episode as `arcade-cli demo` writes.
#[pyfunction]
#[pyo3(signature = (task, source = "ar", seed = 0, robot = None))]
fn builtin_demo(
    py: Python<'_>,
    task: &str,
    source: &str,
    seed: u64,
    robot: Option<PyRef<'_, Robot>>,
) -> PyResult<Demonstration> {
    let kind = TaskKind::parse(task).map_err(core_error)?;
    let source = DemoKind::parse(source).map_err(core_error)?;
    let robot = match robot {
        Some(r) => r.inner.clone(),
        None => std::sync::Arc::new(arcade_core::fetch::fetch().map_err(core_error)?),
    };
    let inner = py
        .detach(|| -> arcade_plan::Result<_> {
            let mut demo = core_builtin_demo(&robot, kind, source, seed, None)?;
            fill_key_poses(&mut demo)?;
            Ok(demo)
        })
        .map_err(plan_error)?;
    Ok(Demonstration { inner })
}

/// Adds the functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(task_json, m)?)?;
    m.add_function(wrap_pyfunction!(scene_json, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_demo, m)?)?;
    Ok(())
}
