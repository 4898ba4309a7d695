//! Bindings of the robot model and kinematics.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use arcade_core::group::{load_group, planning_groups};
use arcade_core::ik::{IkOptions, IkSolver, IkTarget};
use arcade_core::package::PackageResolver;
use arcade_core::{KinematicChain, LoadOptions, Transform};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::SeedableRng;

use crate::errors::{InputError, core_error};

pub(crate) fn to_matrix(t: &Transform) -> Array2<f64> {
    let mut m = Array2::<f64>::eye(4);
    for r in 0..3 {
        for c in 0..3 {
            m[[r, c]] = t.rot[(r, c)];
        }
        m[[r, 3]] = t.trans[r];
    }
    m
}

pub(crate) fn from_matrix(m: &numpy::ndarray::ArrayView2<'_, f64>) -> PyResult<Transform> {
    if m.shape() != [4, 4] {
        return Err(InputError::new_err(format!(
            "a pose must be a 4x4 homogeneous matrix, got shape {:?}",
            m.shape()
        )));
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(InputError::new_err("the pose contains a non-finite value"));
    }
    let mut t = Transform::IDENTITY;
    for r in 0..3 {
        for c in 0..3 {
            t.rot[(r, c)] = m[[r, c]];
        }
        t.trans[r] = m[[r, 3]];
    }
    let err = (t.rot.transpose() * t.rot - nalgebra::Matrix3::identity())
        .abs()
        .max();
    if err > 1e-6 {
        return Err(InputError::new_err(format!(
            "the pose's rotation is not orthonormal (|R^T R - I| = {err:.2e})"
        )));
    }
    Ok(t)
}

/// A robot model (URDF), with its kinematic tree.
#[pyclass(module = "arcade._native", frozen)]
pub struct Robot {
    pub(crate) inner: Arc<arcade_core::Robot>,
}

#[pymethods]
impl Robot {
    /// The embedded Fetch.
    #[staticmethod]
    fn fetch() -> PyResult<Self> {
        Ok(Self {
            inner: Arc::new(arcade_core::fetch::fetch().map_err(core_error)?),
        })
    }

    /// Loads a URDF file; `package_dirs` are searched for `package://` URIs
    /// (ROS_PACKAGE_PATH too).
    #[staticmethod]
    #[pyo3(signature = (path, package_dirs = None))]
    fn from_urdf(path: PathBuf, package_dirs: Option<Vec<PathBuf>>) -> PyResult<Self> {
        let mut packages = PackageResolver::new();
        for d in package_dirs.unwrap_or_default() {
            packages = packages.with_search_dir(d);
        }
        let robot = arcade_core::fetch::load_robot(Some(&path), &LoadOptions { packages })
            .map_err(core_error)?;
        Ok(Self {
            inner: Arc::new(robot),
        })
    }

    /// Parses URDF text.
    #[staticmethod]
    fn from_urdf_string(text: &str) -> PyResult<Self> {
        let robot =
            arcade_core::Robot::from_urdf_str(text, "URDF string", None, &LoadOptions::default())
                .map_err(core_error)?;
        Ok(Self {
            inner: Arc::new(robot),
        })
    }

    /// Robot name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Link names, in topological order.
    #[getter]
    fn link_names(&self) -> Vec<String> {
        self.inner.links.iter().map(|l| l.name.clone()).collect()
    }

    /// Joint names, in topological order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// The URDF text.
    #[getter]
    fn urdf(&self) -> String {
        self.inner.urdf.clone()
    }

    /// Joints as a list of dicts (name, type, parent, child, axis, lower, upper, velocity, effort, acceleration).
    fn joints<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.inner
            .joints
            .iter()
            .map(|j| {
                let d = PyDict::new(py);
                d.set_item("name", &j.name)?;
                d.set_item("type", j.kind.as_str())?;
                d.set_item("parent", &self.inner.links[j.parent].name)?;
                d.set_item("child", &self.inner.links[j.child].name)?;
                d.set_item("axis", [j.axis.x, j.axis.y, j.axis.z])?;
                d.set_item("lower", j.limits.lower)?;
                d.set_item("upper", j.limits.upper)?;
                d.set_item("velocity", j.limits.velocity)?;
                d.set_item("effort", j.limits.effort)?;
                d.set_item("acceleration", j.limits.acceleration)?;
                Ok(d)
            })
            .collect()
    }

    /// Names of the planning groups.
    fn group_names(&self) -> Vec<String> {
        planning_groups(&self.inner)
            .into_iter()
            .map(|g| g.name)
            .collect()
    }

    /// A planning group as a kinematic chain; joints outside it are held at `held[name]` (default 0).
    #[pyo3(signature = (name, tip = None, held = None))]
    fn group(
        &self,
        name: &str,
        tip: Option<&str>,
        held: Option<HashMap<String, f64>>,
    ) -> PyResult<Group> {
        let chain =
            load_group(&self.inner, name, tip, &held.unwrap_or_default()).map_err(core_error)?;
        Ok(Group {
            robot: Arc::clone(&self.inner),
            chain,
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot(name='{}', links={}, joints={}, source='{}')",
            self.inner.name,
            self.inner.links.len(),
            self.inner.joints.len(),
            self.inner.origin
        )
    }
}

/// A planning group: a chain from a base link to a tip link.
#[pyclass(module = "arcade._native", frozen)]
pub struct Group {
    robot: Arc<arcade_core::Robot>,
    pub(crate) chain: KinematicChain,
}

impl Group {
    fn q_vec(&self, q: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
        let v = q
            .as_slice()
            .map(<[f64]>::to_vec)
            .unwrap_or_else(|_| q.as_array().to_vec());
        arcade_core::error::check_len(
            &format!("configuration of group '{}'", self.chain.name),
            self.chain.dof(),
            v.len(),
        )
        .map_err(core_error)?;
        arcade_core::error::check_finite(
            &format!("configuration of group '{}'", self.chain.name),
            &v,
        )
        .map_err(core_error)?;
        Ok(v)
    }
}

#[pymethods]
impl Group {
    /// Group name.
    #[getter]
    fn name(&self) -> String {
        self.chain.name.clone()
    }

    /// Number of variables.
    #[getter]
    fn dof(&self) -> usize {
        self.chain.dof()
    }

    /// Variable names, in order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.chain.joint_names()
    }

    /// Base link.
    #[getter]
    fn base_link(&self) -> String {
        self.chain.base_link.clone()
    }

    /// Tip link.
    #[getter]
    fn tip_link(&self) -> String {
        self.chain.tip_link.clone()
    }

    /// Lower position limits (-inf for continuous joints).
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.chain
            .joints()
            .iter()
            .map(|j| j.limits.lower)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Upper position limits (+inf for continuous joints).
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.chain
            .joints()
            .iter()
            .map(|j| j.limits.upper)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Velocity limits.
    #[getter]
    fn velocity_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.chain
            .joints()
            .iter()
            .map(|j| j.limits.velocity)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    }

    /// Tip pose (4x4) for configuration `q`.
    fn fk<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.q_vec(&q)?;
        let t = self.chain.fk(&q).map_err(core_error)?;
        Ok(to_matrix(&t).into_pyarray(py))
    }

    /// Tip poses (n, 4, 4) for configurations (n, dof). Releases the GIL.
    fn fk_batch<'py>(
        &self,
        py: Python<'py>,
        qs: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let shape = qs.as_array().shape().to_vec();
        if shape[1] != self.chain.dof() {
            return Err(InputError::new_err(format!(
                "configurations must have shape (n, {}), got ({}, {})",
                self.chain.dof(),
                shape[0],
                shape[1]
            )));
        }
        let n = shape[0];
        let flat: Vec<f64> = qs.as_array().iter().copied().collect();
        let chain = &self.chain;
        let out = py
            .detach(|| {
                let mut poses = vec![Transform::IDENTITY; n];
                chain.fk_batch(&flat, &mut poses).map(|()| poses)
            })
            .map_err(core_error)?;
        let mut arr = Array3::<f64>::zeros((n, 4, 4));
        for (k, t) in out.iter().enumerate() {
            arr.slice_mut(numpy::ndarray::s![k, .., ..])
                .assign(&to_matrix(t));
        }
        Ok(arr.into_pyarray(py))
    }

    /// Geometric Jacobian (6, dof): rows vx, vy, vz, wx, wy, wz in the base frame.
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.q_vec(&q)?;
        let jac = self.chain.jacobian(&q).map_err(core_error)?;
        let mut arr = Array2::<f64>::zeros((6, self.chain.dof()));
        for (c, col) in jac.iter().enumerate() {
            for r in 0..6 {
                arr[[r, c]] = col[r];
            }
        }
        Ok(arr.into_pyarray(py))
    }

    /// Poses (n_links, 4, 4) of all robot links, in `Robot.link_names` order.
    fn link_poses<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let q = self.q_vec(&q)?;
        let mut full = vec![0.0; self.robot.joints.len()];
        let mut poses = vec![Transform::IDENTITY; self.robot.links.len()];
        self.chain
            .link_poses(&self.robot, &q, &mut full, &mut poses)
            .map_err(core_error)?;
        let mut arr = Array3::<f64>::zeros((poses.len(), 4, 4));
        for (k, t) in poses.iter().enumerate() {
            arr.slice_mut(numpy::ndarray::s![k, .., ..])
                .assign(&to_matrix(t));
        }
        Ok(arr.into_pyarray(py))
    }

    /// Inverse kinematics. `target` is a 4x4 pose or a 3-vector position. Returns
    /// `(q, position_error_m, rotation_error_rad)`; raises `IkError` with the residual on failure.
    #[pyo3(signature = (target, seed = None, position_tolerance_m = 1e-3, rotation_tolerance_rad = 1e-2, max_attempts = 40, rng_seed = 0))]
    #[allow(clippy::too_many_arguments)]
    fn ik<'py>(
        &self,
        py: Python<'py>,
        target: &Bound<'py, PyAny>,
        seed: Option<PyReadonlyArray1<'py, f64>>,
        position_tolerance_m: f64,
        rotation_tolerance_rad: f64,
        max_attempts: usize,
        rng_seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, f64)> {
        let target = if let Ok(m) = target.extract::<PyReadonlyArray2<'py, f64>>() {
            IkTarget::Pose(from_matrix(&m.as_array())?)
        } else if let Ok(p) = target.extract::<PyReadonlyArray1<'py, f64>>() {
            let p = p.as_array();
            if p.len() != 3 {
                return Err(InputError::new_err(format!(
                    "a position target needs 3 values, got {}",
                    p.len()
                )));
            }
            IkTarget::Position(nalgebra::Vector3::new(p[0], p[1], p[2]))
        } else {
            return Err(InputError::new_err(
                "target must be a float64 4x4 pose or a 3-vector",
            ));
        };
        let seed = seed.map(|s| self.q_vec(&s)).transpose()?;
        let options = IkOptions {
            position_tolerance_m,
            rotation_tolerance_rad,
            max_attempts,
            ..IkOptions::default()
        };
        let chain = &self.chain;
        let sol = py
            .detach(|| {
                let mut solver = IkSolver::new(chain);
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(rng_seed);
                solver.solve(&target, seed.as_deref(), &options, &mut rng)
            })
            .map_err(core_error)?;
        Ok((
            sol.q.into_pyarray(py),
            sol.position_error_m,
            sol.rotation_error_rad,
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "Group(name='{}', base='{}', tip='{}', joints={:?})",
            self.chain.name,
            self.chain.base_link,
            self.chain.tip_link,
            self.chain.joint_names()
        )
    }
}
