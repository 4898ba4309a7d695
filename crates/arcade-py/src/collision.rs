//! Bindings of the exact collision checker (for running other planners, such
//! as OMPL, on ARCADE's collision model).

use std::path::PathBuf;

use arcade_plan::collision::AllowedCollisionMatrix;
use arcade_plan::world::World;
use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::errors::{InputError, PlanningError, chain_message, core_error};
use crate::robot::{Group, Robot};

/// The exact (parry3d) collision checker of a group in a scene, the robot
/// itself included, with the allowed-collision matrix of an SRDF or the
/// default one (the embedded Fetch's, or computed by sampling).
#[pyclass(module = "arcade._native", frozen)]
pub struct CollisionChecker {
    world: World,
    dof: usize,
}

fn plan_error(e: arcade_plan::Error) -> PyErr {
    PlanningError::new_err(chain_message(&e))
}

fn q_slice<'a>(
    q: &'a PyReadonlyArray1<'_, f64>,
    dof: usize,
) -> PyResult<std::borrow::Cow<'a, [f64]>> {
    let v: std::borrow::Cow<'a, [f64]> = match q.as_slice() {
        Ok(s) => s.into(),
        Err(_) => q.as_array().to_vec().into(),
    };
    if v.len() != dof {
        return Err(InputError::new_err(format!(
            "a configuration needs {dof} values, got {}",
            v.len()
        )));
    }
    Ok(v)
}

#[pymethods]
impl CollisionChecker {
    /// `scene`: a scene file (ARCADE or MoveIt PlanningScene YAML), or the
    /// name of an embedded task scene (`reach`, `push`, `pick_and_place`,
    /// `pouring`). Task objects are left out, as when ARCADE plans.
    #[new]
    #[pyo3(signature = (robot, group, scene, srdf = None))]
    fn new(robot: &Robot, group: &Group, scene: PathBuf, srdf: Option<PathBuf>) -> PyResult<Self> {
        let scene = if scene.exists() {
            arcade_core::scene::Scene::from_file(&scene)
        } else {
            arcade_core::scene::Scene::embedded(&scene.to_string_lossy())
        }
        .map_err(core_error)?;
        let acm = match srdf {
            Some(f) => Some(AllowedCollisionMatrix::from_srdf_file(f).map_err(plan_error)?),
            None => None,
        };
        let world = World::new(&robot.inner, &group.chain, &scene, acm).map_err(plan_error)?;
        Ok(Self {
            dof: group.chain.dof(),
            world,
        })
    }

    /// Number of joints of the group.
    #[getter]
    fn dof(&self) -> usize {
        self.dof
    }

    /// Whether `q` is within the joint limits and collision-free (exact check).
    fn is_valid(&self, q: PyReadonlyArray1<'_, f64>) -> PyResult<bool> {
        let q = q_slice(&q, self.dof)?;
        Ok(self.world.exact.is_valid(&q))
    }

    /// The first pair in contact at `q` (link, link or object), or None.
    fn first_contact(&self, q: PyReadonlyArray1<'_, f64>) -> PyResult<Option<(String, String)>> {
        let q = q_slice(&q, self.dof)?;
        Ok(self.world.exact.first_contact(&q))
    }

    /// Whether the piecewise-linear path `path` (waypoints x dof) is valid,
    /// every segment checked at joint steps of at most `resolution` (rad).
    #[pyo3(signature = (path, resolution = 0.005))]
    fn check_path(
        &self,
        py: Python<'_>,
        path: PyReadonlyArray2<'_, f64>,
        resolution: f64,
    ) -> PyResult<bool> {
        let a = path.as_array();
        if a.ncols() != self.dof {
            return Err(InputError::new_err(format!(
                "a path needs {} columns, got {}",
                self.dof,
                a.ncols()
            )));
        }
        let rows: Vec<Vec<f64>> = a.rows().into_iter().map(|r| r.to_vec()).collect();
        Ok(py.detach(|| self.world.exact.check_path(&rows, resolution).is_ok()))
    }

    fn __repr__(&self) -> String {
        let (s, w) = self.world.exact.checked_pairs();
        format!(
            "CollisionChecker(dof={}, scene='{}', self_pairs={s}, world_pairs={w})",
            self.dof, self.world.planning_scene.name
        )
    }
}

/// Adds the collision classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CollisionChecker>()
}
