//! Bindings of demonstrations and datasets: `Demonstration`, `DatasetReader`, `DatasetWriter`,
//! `read_dataset`, `write_dataset`, `load_arrays` (the learning view as flat arrays),
//! `detect_key_poses` and `sample_waypoints`.
//!
//! Conversion only. Metadata (`DemoMeta`, `DatasetMeta`) cross as plain dicts through their serde
//! JSON form (the same keys as the `/arcade/episode` JSON and the `arcade` metadata record, see
//! docs/mcap_layout.md). Arrays are checked for shape while the GIL is held; file work runs in
//! `py.detach`. Library errors map through `crate::errors::core_error` (missing file: `FileError`,
//! malformed file: `DatasetError`, bad values: `InputError`).

use std::path::PathBuf;
use std::sync::Mutex;

use arcade_core::demo::{DatasetMeta, DemoMeta};
use arcade_core::key_poses::{KeyPoseParams, KeyPoseReason, detect_key_poses_raw};
use arcade_core::learning::{DatasetArrays, read_dataset_arrays};
use arcade_core::mcap_io;
use numpy::ndarray::{Array2, Array3, ArrayView2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyModule};
use rand::SeedableRng;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::errors::{DatasetError, InputError, core_error};
use crate::robot::{from_matrix, to_matrix};

/// A serde value as a Python object (dicts, lists, str, float, int, bool, None).
fn to_py<'py>(py: Python<'py>, value: &impl Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| DatasetError::new_err(format!("{e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A Python object (dict) as a serde value; `what` names it in the error.
fn from_py<T: DeserializeOwned>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<T> {
    let json = obj.py().import("json")?;
    let text: String = json
        .call_method1("dumps", (obj,))
        .map_err(|e| InputError::new_err(format!("{what} is not JSON-serialisable: {e}")))?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| InputError::new_err(format!("invalid {what}: {e}")))
}

/// `n x cols` row-major values as a 2-D array.
fn array2<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows = values.len().checked_div(cols).unwrap_or(0);
    Array2::from_shape_vec((rows, cols), values)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| DatasetError::new_err(format!("internal shape error: {e}")))
}

fn index_array<'py>(py: Python<'py>, values: &[usize]) -> Bound<'py, PyArray1<i64>> {
    // Offsets and indices count rows in memory: they fit in i64.
    values
        .iter()
        .map(|&v| i64::try_from(v).unwrap_or(i64::MAX))
        .collect::<Vec<_>>()
        .into_pyarray(py)
}

/// A float64 NumPy matrix.
type Matrix<'py> = Bound<'py, PyArray2<f64>>;

/// One demonstration tau = {(p_i, j_i, g_i)}: times, joints, end-effector poses, gripper states.
#[pyclass(module = "arcade._native", frozen)]
pub struct Demonstration {
    pub(crate) inner: arcade_core::demo::Demonstration,
}

#[pymethods]
impl Demonstration {
    /// Builds a demonstration from arrays: `times_s` (n,), `joints` (n, len(joint_names)),
    /// `ee_poses` (n, 4, 4), `gripper_closed` (n,) bool, `finger_opening_m` (n,) or None.
    /// `meta` is a dict with the `DemoMeta` keys (`id`, `source`, `robot`, `group` required).
    /// Raises `InputError` on wrong shapes, non-finite values, non-increasing times or bad meta.
    #[new]
    #[pyo3(signature = (meta, joint_names, times_s, joints, ee_poses, gripper_closed, finger_opening_m = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        meta: &Bound<'_, PyAny>,
        joint_names: Vec<String>,
        times_s: PyReadonlyArray1<'_, f64>,
        joints: PyReadonlyArray2<'_, f64>,
        ee_poses: PyReadonlyArray3<'_, f64>,
        gripper_closed: PyReadonlyArray1<'_, bool>,
        finger_opening_m: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Self> {
        let meta: DemoMeta = from_py(meta, "episode metadata")?;
        let n = times_s.len();
        let dof = joint_names.len();
        let check = |what: &str, shape: &[usize], expected: &[usize]| -> PyResult<()> {
            if shape == expected {
                Ok(())
            } else {
                Err(InputError::new_err(format!(
                    "demonstration '{}': {what} must have shape {expected:?}, got {shape:?}",
                    meta.id
                )))
            }
        };
        check("joints", joints.shape(), &[n, dof])?;
        check("ee_poses", ee_poses.shape(), &[n, 4, 4])?;
        check("gripper_closed", gripper_closed.shape(), &[n])?;
        if let Some(f) = &finger_opening_m {
            check("finger_opening_m", f.shape(), &[n])?;
        }
        let ee = ee_poses.as_array();
        let ee_poses = (0..n)
            .map(|i| {
                from_matrix(&ee.index_axis(numpy::ndarray::Axis(0), i)).map_err(|e| {
                    InputError::new_err(format!(
                        "demonstration '{}': ee_poses[{i}]: {}",
                        meta.id,
                        e.value(py)
                    ))
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        let inner = arcade_core::demo::Demonstration {
            joint_names,
            times_s: times_s.as_array().to_vec(),
            joints: rows(&joints.as_array()),
            ee_poses,
            gripper_closed: gripper_closed.as_array().to_vec(),
            finger_opening_m: finger_opening_m.map(|f| f.as_array().to_vec()),
            meta,
        };
        inner.validate().map_err(core_error)?;
        Ok(Self { inner })
    }

    /// The episode's metadata (`DemoMeta` as a dict).
    #[getter]
    fn meta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.inner.meta)
    }

    /// The group's joint names, in column order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner.joint_names.clone()
    }

    /// Step times (s) from the episode start, (n,).
    #[getter]
    fn times_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.times_s.clone().into_pyarray(py)
    }

    /// Joint values, (n, dof).
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        array2(
            py,
            self.inner.joints.iter().flatten().copied().collect(),
            self.inner.dof(),
        )
    }

    /// End-effector poses in the base frame, (n, 4, 4).
    #[getter]
    fn ee_poses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        let mut arr = Array3::<f64>::zeros((self.inner.len(), 4, 4));
        for (k, t) in self.inner.ee_poses.iter().enumerate() {
            arr.slice_mut(numpy::ndarray::s![k, .., ..])
                .assign(&to_matrix(t));
        }
        arr.into_pyarray(py)
    }

    /// Gripper state per step (True = closed), (n,).
    #[getter]
    fn gripper_closed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        self.inner.gripper_closed.clone().into_pyarray(py)
    }

    /// Finger opening (m) per step, (n,), or None where not recorded.
    #[getter]
    fn finger_opening_m<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .finger_opening_m
            .clone()
            .map(|f| f.into_pyarray(py))
    }

    /// The learning view: `(states, actions)`, each (n - 1, dof + 1): state = joints then the
    /// gripper state (0 open, 1 closed), action = next state - state.
    fn state_action<'py>(&self, py: Python<'py>) -> PyResult<(Matrix<'py>, Matrix<'py>)> {
        let (s, a) = self.inner.state_action();
        let width = self.inner.dof() + 1;
        Ok((
            array2(py, s.into_iter().flatten().collect(), width)?,
            array2(py, a.into_iter().flatten().collect(), width)?,
        ))
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Demonstration(id='{}', role='{}', steps={}, joints={})",
            self.inner.meta.id,
            serde_json::to_value(self.inner.meta.role)
                .ok()
                .and_then(|v| v.as_str().map(str::to_owned))
                .unwrap_or_default(),
            self.inner.len(),
            self.inner.dof()
        )
    }
}

fn rows(a: &ArrayView2<'_, f64>) -> Vec<Vec<f64>> {
    a.rows().into_iter().map(|r| r.to_vec()).collect()
}

/// Reads a dataset file one episode at a time (iterate it); the file is mapped, not loaded.
#[pyclass(module = "arcade._native", frozen)]
pub struct DatasetReader {
    inner: Mutex<mcap_io::DatasetReader>,
    meta: DatasetMeta,
    urdf: Option<String>,
    episode_count: usize,
    path: PathBuf,
}

#[pymethods]
impl DatasetReader {
    /// Opens and checks `path`. Raises `FileError` (cannot read) or `DatasetError` (not an
    /// ARCADE dataset, truncated, corrupt).
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let reader = py
            .detach(|| mcap_io::DatasetReader::open(&path))
            .map_err(core_error)?;
        Ok(Self {
            meta: reader.meta().clone(),
            urdf: reader.urdf().map(str::to_owned),
            episode_count: reader.episode_count(),
            path,
            inner: Mutex::new(reader),
        })
    }

    /// The dataset facts (`DatasetMeta` as a dict).
    #[getter]
    fn meta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.meta)
    }

    /// The URDF from `/robot_description`, or None.
    #[getter]
    fn urdf(&self) -> Option<String> {
        self.urdf.clone()
    }

    /// Number of episodes in the file.
    #[getter]
    fn episode_count(&self) -> usize {
        self.episode_count
    }

    /// The file.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&self, py: Python<'_>) -> PyResult<Option<Demonstration>> {
        let next = py.detach(|| {
            let mut reader = self.inner.lock().unwrap_or_else(|e| e.into_inner());
            reader.next()
        });
        match next {
            None => Ok(None),
            Some(Ok(inner)) => Ok(Some(Demonstration { inner })),
            Some(Err(e)) => Err(core_error(e)),
        }
    }

    fn __len__(&self) -> usize {
        self.episode_count
    }

    fn __repr__(&self) -> String {
        format!(
            "DatasetReader(path='{}', episodes={}, robot='{}', task='{}')",
            self.path.display(),
            self.episode_count,
            self.meta.robot,
            self.meta.task.as_deref().unwrap_or("")
        )
    }
}

/// Streams episodes into a dataset file, atomically: nothing appears at `path` until `finish`.
#[pyclass(module = "arcade._native", frozen)]
pub struct DatasetWriter {
    inner: Mutex<Option<mcap_io::DatasetWriter>>,
}

impl DatasetWriter {
    fn with<R>(
        &self,
        f: impl FnOnce(&mut mcap_io::DatasetWriter) -> arcade_core::Result<R>,
    ) -> PyResult<R> {
        let mut slot = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        match slot.as_mut() {
            Some(w) => f(w).map_err(core_error),
            None => Err(DatasetError::new_err(
                "the dataset writer is already finished",
            )),
        }
    }
}

#[pymethods]
impl DatasetWriter {
    /// Starts a dataset at `path` with dataset facts `meta` (`DatasetMeta` keys: `robot`, `group`,
    /// `joint_names` required). `urdf` goes on `/robot_description`; `base_frame` is the poses'
    /// frame (default: the URDF's root link, else `base_link`).
    #[new]
    #[pyo3(signature = (path, meta, urdf = None, base_frame = None))]
    fn new(
        py: Python<'_>,
        path: PathBuf,
        meta: &Bound<'_, PyAny>,
        urdf: Option<String>,
        base_frame: Option<String>,
    ) -> PyResult<Self> {
        let meta: DatasetMeta = from_py(meta, "dataset metadata")?;
        let writer = py
            .detach(|| match &base_frame {
                Some(frame) => mcap_io::DatasetWriter::create_with_base_frame(
                    &path,
                    &meta,
                    urdf.as_deref(),
                    frame,
                ),
                None => mcap_io::DatasetWriter::create(&path, &meta, urdf.as_deref()),
            })
            .map_err(core_error)?;
        Ok(Self {
            inner: Mutex::new(Some(writer)),
        })
    }

    /// Appends one episode. A rejected episode (`InputError`) leaves the writer usable.
    fn write_episode(&self, py: Python<'_>, demo: &Demonstration) -> PyResult<()> {
        py.detach(|| self.with(|w| w.write_episode(&demo.inner)))
    }

    /// Episodes written so far.
    #[getter]
    fn episode_count(&self) -> PyResult<usize> {
        self.with(|w| Ok(w.episode_count()))
    }

    /// The frame id of the end-effector poses.
    #[getter]
    fn base_frame(&self) -> PyResult<String> {
        self.with(|w| Ok(w.base_frame().to_owned()))
    }

    /// Writes the metadata and summary and renames the file into place.
    fn finish(&self, py: Python<'_>) -> PyResult<()> {
        let writer = self
            .inner
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take()
            .ok_or_else(|| DatasetError::new_err("the dataset writer is already finished"))?;
        py.detach(|| writer.finish()).map_err(core_error)
    }

    /// Drops the unfinished file (nothing appears at the destination).
    fn abort(&self) {
        drop(self.inner.lock().unwrap_or_else(|e| e.into_inner()).take());
    }
}

/// Reads a whole dataset: a dict with `meta` (dict), `urdf` (str or None) and `episodes`
/// (list of `Demonstration`).
#[pyfunction]
fn read_dataset(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let dataset = py
        .detach(|| mcap_io::read_dataset(&path))
        .map_err(core_error)?;
    let out = PyDict::new(py);
    out.set_item("meta", to_py(py, &dataset.meta)?)?;
    out.set_item("urdf", dataset.urdf)?;
    let episodes = dataset
        .episodes
        .into_iter()
        .map(|inner| Bound::new(py, Demonstration { inner }))
        .collect::<PyResult<Vec<_>>>()?;
    out.set_item("episodes", episodes)?;
    Ok(out)
}

/// Writes `episodes` (list of `Demonstration`) to a dataset file, atomically.
#[pyfunction]
#[pyo3(signature = (path, meta, episodes, urdf = None))]
fn write_dataset(
    py: Python<'_>,
    path: PathBuf,
    meta: &Bound<'_, PyAny>,
    episodes: Vec<PyRef<'_, Demonstration>>,
    urdf: Option<String>,
) -> PyResult<()> {
    let meta: DatasetMeta = from_py(meta, "dataset metadata")?;
    let episodes: Vec<&arcade_core::demo::Demonstration> =
        episodes.iter().map(|d| &d.inner).collect();
    py.detach(|| -> arcade_core::Result<()> {
        let mut writer = mcap_io::DatasetWriter::create(&path, &meta, urdf.as_deref())?;
        for demo in episodes {
            writer.write_episode(demo)?;
        }
        writer.finish()
    })
    .map_err(core_error)
}

/// Puts the flat arrays of a `DatasetArrays` into `out`.
fn arrays_into_dict<'py>(
    py: Python<'py>,
    a: DatasetArrays,
    out: &Bound<'py, PyDict>,
) -> PyResult<()> {
    let dof = a.dof();
    let width = a.state_dim();
    let episodes = a
        .episodes
        .iter()
        .map(|e| {
            let d = to_py(py, &e.meta)?;
            d.set_item("length", e.length)?;
            d.set_item("has_finger_opening", e.has_finger_opening)?;
            Ok(d)
        })
        .collect::<PyResult<Vec<_>>>()?;
    out.set_item("episodes", episodes)?;
    out.set_item("joint_names", a.joint_names)?;
    out.set_item("step_offsets", index_array(py, &a.step_offsets))?;
    out.set_item("times_s", a.times_s.into_pyarray(py))?;
    out.set_item("joints", array2(py, a.joints, dof)?)?;
    let steps = a.gripper_closed.len();
    let poses = Array3::from_shape_vec((steps, 4, 4), a.ee_poses)
        .map_err(|e| DatasetError::new_err(format!("internal shape error: {e}")))?;
    out.set_item("ee_poses", poses.into_pyarray(py))?;
    out.set_item("gripper_closed", a.gripper_closed.into_pyarray(py))?;
    out.set_item("finger_opening_m", a.finger_opening_m.into_pyarray(py))?;
    out.set_item("sample_offsets", index_array(py, &a.sample_offsets))?;
    out.set_item("states", array2(py, a.states, width)?)?;
    out.set_item("actions", array2(py, a.actions, width)?)?;
    out.set_item("sample_episode", index_array(py, &a.sample_episode))?;
    out.set_item("sample_step", index_array(py, &a.sample_step))?;
    Ok(())
}

/// Reads a dataset file into flat arrays in one call (the learning path), GIL released.
///
/// Returns a dict: `meta` (dict), `urdf` (str or None), `joint_names` (list), `episodes` (list of
/// dicts: the `DemoMeta` keys plus `length` and `has_finger_opening`); per step (T rows, episodes
/// one after another): `step_offsets` (E + 1,) int64, `times_s` (T,), `joints` (T, dof),
/// `ee_poses` (T, 4, 4), `gripper_closed` (T,) bool, `finger_opening_m` (T,) NaN where unknown;
/// per sample (N = T - E rows): `sample_offsets` (E + 1,), `states` (N, dof + 1), `actions`
/// (N, dof + 1), `sample_episode` (N,), `sample_step` (N,). All episodes must share joint names.
#[pyfunction]
fn load_arrays(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let loaded = py
        .detach(|| read_dataset_arrays(&path))
        .map_err(core_error)?;
    let out = PyDict::new(py);
    out.set_item("meta", to_py(py, &loaded.meta)?)?;
    out.set_item("urdf", loaded.urdf)?;
    arrays_into_dict(py, loaded.arrays, &out)?;
    Ok(out)
}

/// The same flat arrays as `load_arrays`, from in-memory episodes (list of `Demonstration`).
#[pyfunction]
fn episodes_to_arrays<'py>(
    py: Python<'py>,
    episodes: Vec<PyRef<'py, Demonstration>>,
) -> PyResult<Bound<'py, PyDict>> {
    let episodes: Vec<&arcade_core::demo::Demonstration> =
        episodes.iter().map(|d| &d.inner).collect();
    let arrays = py
        .detach(|| -> arcade_core::Result<DatasetArrays> {
            let mut arrays = DatasetArrays::new();
            for demo in episodes {
                arrays.push(demo)?;
            }
            Ok(arrays)
        })
        .map_err(core_error)?;
    let out = PyDict::new(py);
    arrays_into_dict(py, arrays, &out)?;
    Ok(out)
}

/// The Key-Poses Detector (Algorithm 1) on end-effector `positions` (n, 3) and `gripper_closed`
/// (n,) bool. Parameters left as None take the library defaults (`KeyPoseParams::default`).
/// Returns a list of dicts: `index`, `reason` (`grasp` / `release` / `corner`) and, for corners,
/// `angle_rad` and `density_m`; sorted by index.
#[pyfunction]
#[pyo3(signature = (positions, gripper_closed, half_window = None, sharp_turn_angle_rad = None, dense_region_m = None, min_arm_m = None))]
fn detect_key_poses<'py>(
    py: Python<'py>,
    positions: PyReadonlyArray2<'py, f64>,
    gripper_closed: PyReadonlyArray1<'py, bool>,
    half_window: Option<usize>,
    sharp_turn_angle_rad: Option<f64>,
    dense_region_m: Option<f64>,
    min_arm_m: Option<f64>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let shape = positions.shape();
    if shape.len() != 2 || shape[1] != 3 || gripper_closed.len() != shape[0] {
        return Err(InputError::new_err(format!(
            "positions must have shape (n, 3) and gripper_closed (n,), got {:?} and {:?}",
            positions.shape(),
            gripper_closed.shape()
        )));
    }
    let p: Vec<[f64; 3]> = positions
        .as_array()
        .rows()
        .into_iter()
        .map(|r| [r[0], r[1], r[2]])
        .collect();
    if p.iter().flatten().any(|v| !v.is_finite()) {
        return Err(InputError::new_err("positions contain a non-finite value"));
    }
    let g = gripper_closed.as_array().to_vec();
    let d = KeyPoseParams::default();
    let params = KeyPoseParams {
        half_window: half_window.unwrap_or(d.half_window),
        sharp_turn_angle_rad: sharp_turn_angle_rad.unwrap_or(d.sharp_turn_angle_rad),
        dense_region_m: dense_region_m.unwrap_or(d.dense_region_m),
        min_arm_m: min_arm_m.unwrap_or(d.min_arm_m),
    };
    let keys = py
        .detach(|| detect_key_poses_raw(&p, &g, &params))
        .map_err(core_error)?;
    keys.iter()
        .map(|k| {
            let out = PyDict::new(py);
            out.set_item("index", k.index)?;
            match k.reason {
                KeyPoseReason::Grasp => out.set_item("reason", "grasp")?,
                KeyPoseReason::Release => out.set_item("reason", "release")?,
                KeyPoseReason::Corner {
                    angle_rad,
                    density_m,
                } => {
                    out.set_item("reason", "corner")?;
                    out.set_item("angle_rad", angle_rad)?;
                    out.set_item("density_m", density_m)?;
                }
            }
            Ok(out)
        })
        .collect()
}

/// The waypoint sampler: indices into a demo of `length` steps, one every `t` steps with `t`
/// uniform in `[min_gap, max_gap]` (ChaCha8 seeded with `seed`), plus 0, `length - 1` and every
/// key pose; sorted, unique. Returns an int64 array.
#[pyfunction]
#[pyo3(signature = (length, key_poses, min_gap, max_gap, seed = 0))]
fn sample_waypoints(
    py: Python<'_>,
    length: usize,
    key_poses: Vec<usize>,
    min_gap: usize,
    max_gap: usize,
    seed: u64,
) -> PyResult<Bound<'_, PyArray1<i64>>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let out =
        arcade_core::waypoints::sample_waypoints(length, &key_poses, min_gap, max_gap, &mut rng)
            .map_err(core_error)?;
    Ok(index_array(py, &out))
}

/// Adds the dataset classes and functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Demonstration>()?;
    m.add_class::<DatasetReader>()?;
    m.add_class::<DatasetWriter>()?;
    m.add_function(wrap_pyfunction!(read_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(write_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(load_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(episodes_to_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(detect_key_poses, m)?)?;
    m.add_function(wrap_pyfunction!(sample_waypoints, m)?)?;
    Ok(())
}
