//! Scenes: the objects around the robot, which of them the task moves, and
//! the task's goals. One scene feeds both the planner (collision checking)
//! and the simulator.
//!
//! All poses are in the robot's base frame (metres, quaternions w, x, y, z).
//!
//! Two file formats are read, told apart by their content (see
//! [`SceneFormat::detect`]); `docs/scene_format.md` documents both:
//! - ARCADE's own scene format, YAML (or the same structure as JSON): the
//!   serde form of [`Scene`]; [`Scene::to_yaml_string`] and
//!   [`Scene::write_file`] write it;
//! - MoveIt `PlanningScene` YAML, the format of the MotionBenchMaker problems:
//!   `world.collision_objects` with `primitives`/`primitive_poses` (BOX,
//!   SPHERE, CYLINDER of `shape_msgs/SolidPrimitive`) and
//!   `meshes`/`mesh_poses`, plus the `allowed_collision_matrix`.
//!
//! Mesh objects of an ARCADE scene may name an STL file (binary or ASCII,
//! [`TriangleMesh::from_stl_file`]) relative to the scene file.
//!
//! ```
//! let scene = arcade_core::scene::Scene::embedded("push").unwrap();
//! assert_eq!(scene.objects[0].name, "table");
//! let text = scene.to_yaml_string().unwrap();
//! let again = arcade_core::scene::Scene::from_str(&text, "example", None).unwrap();
//! assert_eq!(again, scene);
//! ```

use std::collections::{HashMap, HashSet};
use std::path::Path;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use serde_norway::Value;

use crate::error::{Error, Result};

/// A primitive or mesh shape, centred on its object's pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum SceneShape {
    /// Box with full side lengths (m).
    Box {
        /// Side lengths along x, y, z (m).
        size: [f64; 3],
    },
    /// Cylinder along the object's z axis, centred.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length (m).
        length: f64,
    },
    /// Sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// Triangle mesh in the object's frame (vertices in metres after `scale`).
    ///
    /// In a scene file either `vertices` and `triangles` are given inline, or
    /// they are left out and `source` names an STL file (relative to the scene
    /// file), read and multiplied by `scale` when the scene is loaded.
    Mesh {
        /// Where the mesh came from (file path as written in the scene).
        #[serde(default)]
        source: String,
        /// Vertices (m).
        #[serde(default)]
        vertices: Vec<[f64; 3]>,
        /// Triangles (indices into `vertices`).
        #[serde(default)]
        triangles: Vec<[u32; 3]>,
        /// Per-axis scale applied to the vertices of `source` when it is read
        /// (inline vertices are used as they are).
        #[serde(default = "unit_scale", skip_serializing_if = "is_unit_scale")]
        scale: [f64; 3],
    },
}

fn unit_scale() -> [f64; 3] {
    [1.0; 3]
}

fn is_unit_scale(s: &[f64; 3]) -> bool {
    *s == [1.0; 3]
}

fn identity_wxyz() -> [f64; 4] {
    [1.0, 0.0, 0.0, 0.0]
}

/// One object of a scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneObject {
    /// Unique name.
    pub name: String,
    /// Shape.
    pub shape: SceneShape,
    /// Position of the shape's centre in the base frame (m).
    pub position: [f64; 3],
    /// Orientation (w, x, y, z); identity when left out.
    #[serde(default = "identity_wxyz")]
    pub orientation_wxyz: [f64; 4],
    /// Whether the task moves the object (otherwise it is a fixed obstacle).
    #[serde(default)]
    pub task_object: bool,
}

impl SceneObject {
    /// `base_from_object` as an nalgebra isometry (the quaternion normalised).
    pub fn pose(&self) -> Isometry3<f64> {
        let [w, x, y, z] = self.orientation_wxyz;
        Isometry3::from_parts(
            Translation3::new(self.position[0], self.position[1], self.position[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        )
    }
}

/// A scene: obstacles and task objects, plus the task's goals and waypoints.
/// The default scene is empty, in `base_link`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Scene name.
    #[serde(default)]
    pub name: String,
    /// Frame the poses are given in (the robot's base link).
    #[serde(default = "default_frame")]
    pub frame: String,
    /// Objects.
    #[serde(default)]
    pub objects: Vec<SceneObject>,
    /// Goal positions of the task (m).
    #[serde(default)]
    pub goals: Vec<[f64; 3]>,
    /// Waypoint positions of the task (m), where it has any.
    #[serde(default)]
    pub waypoints: Vec<[f64; 3]>,
    /// Pairs of names (robot links or scene objects) whose contact is allowed:
    /// the `allowed_collision_matrix` of a MoveIt scene, or pairs a user lists
    /// (for example the gripper's fingers and the object it grasps).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub allowed_collisions: Vec<[String; 2]>,
}

fn default_frame() -> String {
    "base_link".into()
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            name: String::new(),
            frame: default_frame(),
            objects: Vec::new(),
            goals: Vec::new(),
            waypoints: Vec::new(),
            allowed_collisions: Vec::new(),
        }
    }
}

/// The file formats a scene can be read from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SceneFormat {
    /// ARCADE's own format (YAML or JSON): the serde form of [`Scene`].
    Arcade,
    /// A MoveIt `PlanningScene` message as YAML (top-level `world`), or a
    /// bare `PlanningSceneWorld` (top-level `collision_objects`).
    MoveIt,
}

impl SceneFormat {
    /// Tells the format from the parsed document: a mapping with a `world` or
    /// `collision_objects` key (and no `objects` key) is MoveIt; any other
    /// mapping is ARCADE's format.
    pub fn detect(text: &str, origin: &str) -> Result<SceneFormat> {
        let doc = parse_yaml(text, origin)?;
        Self::detect_value(&doc, origin)
    }

    fn detect_value(doc: &Value, origin: &str) -> Result<SceneFormat> {
        let Value::Mapping(m) = doc else {
            return Err(scene_err(
                origin,
                format!(
                    "expected a mapping at the top level, found {}",
                    kind_of(doc)
                ),
            ));
        };
        let has = |k: &str| m.contains_key(k);
        if (has("world") || has("collision_objects")) && !has("objects") {
            Ok(SceneFormat::MoveIt)
        } else {
            Ok(SceneFormat::Arcade)
        }
    }
}

/// The embedded scenes of the paper's four tasks, by task name.
pub const EMBEDDED_SCENES: [(&str, &str); 4] = [
    ("reach", include_str!("../assets/scenes/reach.yaml")),
    ("push", include_str!("../assets/scenes/push.yaml")),
    (
        "pick_and_place",
        include_str!("../assets/scenes/pick_and_place.yaml"),
    ),
    ("pouring", include_str!("../assets/scenes/pouring.yaml")),
];

fn scene_err(origin: &str, reason: impl Into<String>) -> Error {
    Error::Scene {
        reason: reason.into(),
        origin: origin.to_owned(),
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn parse_yaml(text: &str, origin: &str) -> Result<Value> {
    serde_norway::from_str::<Value>(text).map_err(|e| {
        scene_err(
            origin,
            format!("malformed YAML: {}", one_line(&e.to_string())),
        )
    })
}

fn kind_of(v: &Value) -> &'static str {
    match v {
        Value::Null => "nothing",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Sequence(_) => "a list",
        Value::Mapping(_) => "a mapping",
        Value::Tagged(_) => "a tagged value",
    }
}

impl Scene {
    /// The embedded scene of a task (`reach`, `push`, `pick_and_place`, `pouring`).
    pub fn embedded(task: &str) -> Result<Scene> {
        let (name, text) = EMBEDDED_SCENES
            .iter()
            .find(|(n, _)| *n == task)
            .ok_or_else(|| Error::InvalidArgument {
                what: "embedded scene".into(),
                reason: format!(
                    "unknown scene '{task}' (expected reach, push, pick_and_place or pouring)"
                ),
            })?;
        Scene::from_str(text, &format!("embedded scene '{name}'"), None)
    }

    /// Reads a scene file in either format (told apart by content). Mesh
    /// files named by an ARCADE scene are looked up relative to the file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Scene> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            action: "read",
            path: path.to_owned(),
            source,
        })?;
        Scene::from_str(&text, &path.display().to_string(), path.parent())
    }

    /// Parses scene text in either format. `origin` names the source in
    /// errors; `base_dir` is where relative mesh files are looked up.
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(text: &str, origin: &str, base_dir: Option<&Path>) -> Result<Scene> {
        let doc = parse_yaml(text, origin)?;
        match SceneFormat::detect_value(&doc, origin)? {
            SceneFormat::MoveIt => Scene::from_moveit_value(&doc, origin),
            SceneFormat::Arcade => Scene::from_arcade_str(text, origin, base_dir),
        }
    }

    /// Parses ARCADE's scene format (YAML or JSON), loads mesh files and validates.
    pub fn from_arcade_str(text: &str, origin: &str, base_dir: Option<&Path>) -> Result<Scene> {
        let mut scene: Scene = serde_norway::from_str(text).map_err(|e| {
            scene_err(
                origin,
                format!("not an ARCADE scene: {}", one_line(&e.to_string())),
            )
        })?;
        for (i, obj) in scene.objects.iter_mut().enumerate() {
            if let SceneShape::Mesh {
                source,
                vertices,
                triangles,
                scale,
            } = &mut obj.shape
                && vertices.is_empty()
                && !source.is_empty()
            {
                let file = match base_dir {
                    Some(dir) => dir.join(&*source),
                    None => Path::new(source.as_str()).to_owned(),
                };
                if !scale.iter().all(|s| s.is_finite() && *s > 0.0) {
                    return Err(scene_err(
                        origin,
                        format!("objects[{i}].shape.scale must be positive, got {scale:?}"),
                    ));
                }
                let mesh = TriangleMesh::from_stl_file(&file)?;
                *vertices = mesh
                    .vertices
                    .iter()
                    .map(|v| [v[0] * scale[0], v[1] * scale[1], v[2] * scale[2]])
                    .collect();
                *triangles = mesh.triangles;
            }
        }
        scene.validate(origin)?;
        Ok(scene)
    }

    /// Parses a MoveIt `PlanningScene` (or `PlanningSceneWorld`) YAML document.
    ///
    /// Each collision object becomes one [`SceneObject`] per primitive and per
    /// mesh, named after its `id` (with `/0`, `/1`, ... appended when it has
    /// more than one shape), posed at `pose * primitive_pose` (`pose` is
    /// optional). Dimensions follow `shape_msgs/SolidPrimitive`: BOX
    /// `[x, y, z]`, SPHERE `[radius]`, CYLINDER `[height, radius]`; types are
    /// names (`box`, `BOX`) or numbers (1 box, 2 sphere, 3 cylinder).
    /// Positions are `[x, y, z]` or `{x, y, z}`, orientations `[x, y, z, w]` or
    /// `{x, y, z, w}`. Objects must be in the scene's frame (`base_link`
    /// unless the robot state says otherwise); cones and planes are rejected.
    pub fn from_moveit_str(text: &str, origin: &str) -> Result<Scene> {
        let doc = parse_yaml(text, origin)?;
        Scene::from_moveit_value(&doc, origin)
    }

    fn from_moveit_value(doc: &Value, origin: &str) -> Result<Scene> {
        let err = |reason: String| scene_err(origin, reason);
        let Value::Mapping(_) = doc else {
            return Err(err(format!("expected a mapping, found {}", kind_of(doc))));
        };
        let (world, world_path) = match doc.get("world") {
            Some(w) => (w, "world"),
            None => (doc, ""),
        };
        let frame = doc
            .get("robot_state")
            .and_then(|r| r.get("joint_state"))
            .and_then(|j| j.get("header"))
            .and_then(|h| h.get("frame_id"))
            .and_then(Value::as_str)
            .filter(|f| !f.is_empty())
            .unwrap_or("base_link")
            .to_owned();
        let mut scene = Scene {
            name: doc
                .get("name")
                .and_then(Value::as_str)
                .unwrap_or_default()
                .to_owned(),
            frame: frame.clone(),
            ..Scene::default()
        };
        let objects_path = join_path(world_path, "collision_objects");
        match world.get("collision_objects") {
            None | Some(Value::Null) => {}
            Some(Value::Sequence(objects)) => {
                for (k, obj) in objects.iter().enumerate() {
                    let path = format!("{objects_path}[{k}]");
                    moveit_object(obj, &path, &frame, origin, &mut scene.objects)?;
                }
            }
            Some(other) => {
                return Err(err(format!(
                    "{objects_path} must be a list, found {}",
                    kind_of(other)
                )));
            }
        }
        if let Some(acm) = doc.get("allowed_collision_matrix") {
            scene.allowed_collisions = moveit_acm(acm, origin)?;
        }
        scene.validate(origin)?;
        Ok(scene)
    }

    /// Checks names (non-empty, unique), that every number is finite, sizes
    /// positive, quaternions non-zero, and mesh indices in range. Quaternions
    /// need not be normalised ([`SceneObject::pose`] normalises).
    pub fn validate(&self, origin: &str) -> Result<()> {
        let err = |reason: String| scene_err(origin, reason);
        let finite = |what: String, v: &[f64]| -> Result<()> {
            match v.iter().position(|x| !x.is_finite()) {
                None => Ok(()),
                Some(i) => Err(err(format!("{what}[{i}] is not finite ({})", v[i]))),
            }
        };
        let positive = |what: String, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(format!("{what} must be positive, got {v}")))
            }
        };
        let mut seen = HashSet::new();
        for (i, o) in self.objects.iter().enumerate() {
            let at = format!("objects[{i}] ('{}')", o.name);
            if o.name.trim().is_empty() {
                return Err(err(format!("objects[{i}] has an empty name")));
            }
            if !seen.insert(o.name.as_str()) {
                return Err(err(format!("object name '{}' is used twice", o.name)));
            }
            finite(format!("{at}.position"), &o.position)?;
            finite(format!("{at}.orientation_wxyz"), &o.orientation_wxyz)?;
            let n2: f64 = o.orientation_wxyz.iter().map(|x| x * x).sum();
            if n2 < 1e-12 {
                return Err(err(format!("{at}.orientation_wxyz is a zero quaternion")));
            }
            match &o.shape {
                SceneShape::Box { size } => {
                    for (k, s) in size.iter().enumerate() {
                        positive(format!("{at}.shape.size[{k}]"), *s)?;
                    }
                }
                SceneShape::Cylinder { radius, length } => {
                    positive(format!("{at}.shape.radius"), *radius)?;
                    positive(format!("{at}.shape.length"), *length)?;
                }
                SceneShape::Sphere { radius } => positive(format!("{at}.shape.radius"), *radius)?,
                SceneShape::Mesh {
                    vertices,
                    triangles,
                    ..
                } => {
                    if vertices.is_empty() || triangles.is_empty() {
                        return Err(err(format!(
                            "{at}.shape: a mesh needs vertices and triangles (or a source STL file)"
                        )));
                    }
                    for (k, v) in vertices.iter().enumerate() {
                        finite(format!("{at}.shape.vertices[{k}]"), v)?;
                    }
                    let n = vertices.len();
                    for (k, t) in triangles.iter().enumerate() {
                        if let Some(bad) = t.iter().find(|&&x| x as usize >= n) {
                            return Err(err(format!(
                                "{at}.shape.triangles[{k}] names vertex {bad}, but there are {n}"
                            )));
                        }
                    }
                }
            }
        }
        for (k, g) in self.goals.iter().enumerate() {
            finite(format!("goals[{k}]"), g)?;
        }
        for (k, w) in self.waypoints.iter().enumerate() {
            finite(format!("waypoints[{k}]"), w)?;
        }
        Ok(())
    }

    /// The object called `name`.
    pub fn object(&self, name: &str) -> Option<&SceneObject> {
        self.objects.iter().find(|o| o.name == name)
    }

    /// The objects the task moves, in file order.
    pub fn task_objects(&self) -> impl Iterator<Item = &SceneObject> {
        self.objects.iter().filter(|o| o.task_object)
    }

    /// The scene in ARCADE's YAML format (meshes written inline).
    pub fn to_yaml_string(&self) -> Result<String> {
        serde_norway::to_string(self).map_err(|e| Error::InvalidArgument {
            what: "scene".into(),
            reason: format!("cannot write as YAML: {e}"),
        })
    }

    /// The scene in ARCADE's format as JSON (meshes written inline).
    pub fn to_json_string(&self) -> Result<String> {
        serde_json::to_string_pretty(self).map_err(|e| Error::InvalidArgument {
            what: "scene".into(),
            reason: format!("cannot write as JSON: {e}"),
        })
    }

    /// Writes the scene in ARCADE's format: JSON when `path` ends in `.json`,
    /// YAML otherwise.
    pub fn write_file(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        let text = if json {
            self.to_json_string()?
        } else {
            self.to_yaml_string()?
        };
        std::fs::write(path, text).map_err(|source| Error::Io {
            action: "write",
            path: path.to_owned(),
            source,
        })
    }
}

fn join_path(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_owned()
    } else {
        format!("{parent}.{key}")
    }
}

/// Reads a number (integers too).
fn number(v: &Value) -> Option<f64> {
    v.as_f64()
}

/// `[x, y, z]` or `{x: .., y: .., z: ..}` (missing keys of a mapping are 0, as in ROS messages).
fn vec3(v: &Value, path: &str, origin: &str) -> Result<[f64; 3]> {
    let bad = || {
        scene_err(
            origin,
            format!(
                "{path} must be [x, y, z] or {{x, y, z}} numbers, found {}",
                kind_of(v)
            ),
        )
    };
    let out = match v {
        Value::Sequence(s) if s.len() == 3 => {
            let mut out = [0.0; 3];
            for (o, x) in out.iter_mut().zip(s) {
                *o = number(x).ok_or_else(bad)?;
            }
            out
        }
        Value::Mapping(_) => {
            let mut out = [0.0; 3];
            for (o, k) in out.iter_mut().zip(["x", "y", "z"]) {
                if let Some(x) = v.get(k) {
                    *o = number(x).ok_or_else(bad)?;
                }
            }
            out
        }
        _ => return Err(bad()),
    };
    Ok(out)
}

/// `[x, y, z, w]` or `{x, y, z, w}` (a mapping without `w` has w = 1... only
/// when all of x, y, z are missing too, as for a default ROS message).
fn quat_xyzw(v: &Value, path: &str, origin: &str) -> Result<[f64; 4]> {
    let bad = || {
        scene_err(
            origin,
            format!(
                "{path} must be [x, y, z, w] or {{x, y, z, w}} numbers, found {}",
                kind_of(v)
            ),
        )
    };
    match v {
        Value::Sequence(s) if s.len() == 4 => {
            let mut out = [0.0; 4];
            for (o, x) in out.iter_mut().zip(s) {
                *o = number(x).ok_or_else(bad)?;
            }
            Ok(out)
        }
        Value::Mapping(_) => {
            let mut out = [0.0, 0.0, 0.0, 1.0];
            for (o, k) in out.iter_mut().zip(["x", "y", "z", "w"]) {
                if let Some(x) = v.get(k) {
                    *o = number(x).ok_or_else(bad)?;
                }
            }
            Ok(out)
        }
        _ => Err(bad()),
    }
}

/// A `geometry_msgs/Pose` (missing: identity), checked finite and non-zero.
fn moveit_pose(v: Option<&Value>, path: &str, origin: &str) -> Result<Isometry3<f64>> {
    let Some(v) = v.filter(|v| !v.is_null()) else {
        return Ok(Isometry3::identity());
    };
    if !v.is_mapping() {
        return Err(scene_err(
            origin,
            format!("{path} must be a pose mapping, found {}", kind_of(v)),
        ));
    }
    let p = match v.get("position") {
        Some(p) => vec3(p, &format!("{path}.position"), origin)?,
        None => [0.0; 3],
    };
    let q = match v.get("orientation") {
        Some(q) => quat_xyzw(q, &format!("{path}.orientation"), origin)?,
        None => [0.0, 0.0, 0.0, 1.0],
    };
    if let Some(i) = p.iter().position(|x| !x.is_finite()) {
        return Err(scene_err(
            origin,
            format!("{path}.position[{i}] is not finite ({})", p[i]),
        ));
    }
    if let Some(i) = q.iter().position(|x| !x.is_finite()) {
        return Err(scene_err(
            origin,
            format!("{path}.orientation[{i}] is not finite ({})", q[i]),
        ));
    }
    let quat = Quaternion::new(q[3], q[0], q[1], q[2]);
    if quat.norm() < 1e-6 {
        return Err(scene_err(
            origin,
            format!("{path}.orientation is a zero quaternion"),
        ));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(quat),
    ))
}

fn moveit_shape_kind(v: Option<&Value>, path: &str, origin: &str) -> Result<&'static str> {
    let bad = |found: String| {
        scene_err(
            origin,
            format!(
                "{path}.type: unknown primitive type {found} (expected box, sphere or cylinder, or 1, 2, 3)"
            ),
        )
    };
    match v {
        Some(Value::String(s)) => match s.to_ascii_lowercase().as_str() {
            "box" => Ok("box"),
            "sphere" => Ok("sphere"),
            "cylinder" => Ok("cylinder"),
            "cone" => Err(scene_err(
                origin,
                format!("{path}.type: cone primitives are not supported"),
            )),
            _ => Err(bad(format!("'{s}'"))),
        },
        Some(Value::Number(n)) => match n.as_u64() {
            Some(1) => Ok("box"),
            Some(2) => Ok("sphere"),
            Some(3) => Ok("cylinder"),
            Some(4) => Err(scene_err(
                origin,
                format!("{path}.type: cone primitives (4) are not supported"),
            )),
            _ => Err(bad(n.to_string())),
        },
        Some(other) => Err(bad(kind_of(other).to_owned())),
        None => Err(scene_err(origin, format!("{path} has no type"))),
    }
}

fn moveit_primitive(v: &Value, path: &str, origin: &str) -> Result<SceneShape> {
    let kind = moveit_shape_kind(v.get("type"), path, origin)?;
    let dims: Vec<f64> = match v.get("dimensions") {
        Some(Value::Sequence(s)) => s
            .iter()
            .map(|x| {
                number(x).ok_or_else(|| {
                    scene_err(
                        origin,
                        format!("{path}.dimensions must be numbers, found {}", kind_of(x)),
                    )
                })
            })
            .collect::<Result<_>>()?,
        Some(other) => {
            return Err(scene_err(
                origin,
                format!("{path}.dimensions must be a list, found {}", kind_of(other)),
            ));
        }
        None => return Err(scene_err(origin, format!("{path} has no dimensions"))),
    };
    let want = match kind {
        "box" => 3,
        "sphere" => 1,
        _ => 2,
    };
    if dims.len() != want {
        let layout = match kind {
            "box" => "[x, y, z]",
            "sphere" => "[radius]",
            _ => "[height, radius]",
        };
        return Err(scene_err(
            origin,
            format!(
                "{path}: a {kind} needs {want} dimensions {layout}, got {}",
                dims.len()
            ),
        ));
    }
    Ok(match kind {
        "box" => SceneShape::Box {
            size: [dims[0], dims[1], dims[2]],
        },
        "sphere" => SceneShape::Sphere { radius: dims[0] },
        _ => SceneShape::Cylinder {
            length: dims[0],
            radius: dims[1],
        },
    })
}

fn moveit_mesh(v: &Value, path: &str, origin: &str, source: String) -> Result<SceneShape> {
    let vertices = match v.get("vertices") {
        Some(Value::Sequence(s)) => s
            .iter()
            .enumerate()
            .map(|(k, p)| vec3(p, &format!("{path}.vertices[{k}]"), origin))
            .collect::<Result<Vec<_>>>()?,
        _ => return Err(scene_err(origin, format!("{path} has no vertices list"))),
    };
    let triangles = match v.get("triangles") {
        Some(Value::Sequence(s)) => s
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let idx = t.get("vertex_indices").unwrap_or(t);
                let bad = || {
                    scene_err(
                        origin,
                        format!("{path}.triangles[{k}] must hold three vertex indices"),
                    )
                };
                match idx {
                    Value::Sequence(ix) if ix.len() == 3 => {
                        let mut out = [0u32; 3];
                        for (o, x) in out.iter_mut().zip(ix) {
                            *o = x
                                .as_u64()
                                .and_then(|x| u32::try_from(x).ok())
                                .ok_or_else(bad)?;
                        }
                        Ok(out)
                    }
                    _ => Err(bad()),
                }
            })
            .collect::<Result<Vec<_>>>()?,
        _ => return Err(scene_err(origin, format!("{path} has no triangles list"))),
    };
    Ok(SceneShape::Mesh {
        source,
        vertices,
        triangles,
        scale: unit_scale(),
    })
}

/// The list at `key` (missing or null: empty).
fn seq<'a>(v: &'a Value, key: &str, path: &str, origin: &str) -> Result<&'a [Value]> {
    match v.get(key) {
        None | Some(Value::Null) => Ok(&[]),
        Some(Value::Sequence(s)) => Ok(s),
        Some(other) => Err(scene_err(
            origin,
            format!("{path}.{key} must be a list, found {}", kind_of(other)),
        )),
    }
}

fn moveit_object(
    obj: &Value,
    path: &str,
    frame: &str,
    origin: &str,
    out: &mut Vec<SceneObject>,
) -> Result<()> {
    if !obj.is_mapping() {
        return Err(scene_err(
            origin,
            format!("{path} must be a mapping, found {}", kind_of(obj)),
        ));
    }
    let id = match obj.get("id") {
        Some(Value::String(s)) if !s.is_empty() => s.clone(),
        Some(Value::Number(n)) => n.to_string(),
        _ => return Err(scene_err(origin, format!("{path} has no id"))),
    };
    let object_frame = obj
        .get("header")
        .and_then(|h| h.get("frame_id"))
        .and_then(Value::as_str)
        .unwrap_or("");
    let object_frame = object_frame.trim_start_matches('/');
    if !object_frame.is_empty() && object_frame != frame {
        return Err(scene_err(
            origin,
            format!(
                "{path} ('{id}') is in frame '{object_frame}'; only objects in the scene frame '{frame}' are supported"
            ),
        ));
    }
    if !seq(obj, "planes", path, origin)?.is_empty() {
        return Err(scene_err(
            origin,
            format!("{path} ('{id}') has planes, which are not supported"),
        ));
    }
    let base_from_object = moveit_pose(obj.get("pose"), &format!("{path}.pose"), origin)?;
    let primitives = seq(obj, "primitives", path, origin)?;
    let primitive_poses = seq(obj, "primitive_poses", path, origin)?;
    let meshes = seq(obj, "meshes", path, origin)?;
    let mesh_poses = seq(obj, "mesh_poses", path, origin)?;
    if primitives.len() != primitive_poses.len() {
        return Err(scene_err(
            origin,
            format!(
                "{path} ('{id}') has {} primitives but {} primitive_poses",
                primitives.len(),
                primitive_poses.len()
            ),
        ));
    }
    if meshes.len() != mesh_poses.len() {
        return Err(scene_err(
            origin,
            format!(
                "{path} ('{id}') has {} meshes but {} mesh_poses",
                meshes.len(),
                mesh_poses.len()
            ),
        ));
    }
    let total = primitives.len() + meshes.len();
    let name_of = |k: usize| {
        if total == 1 {
            id.clone()
        } else {
            format!("{id}/{k}")
        }
    };
    let mut push = |k: usize, shape: SceneShape, pose: Isometry3<f64>| {
        let t = pose.translation.vector;
        let q = pose.rotation;
        out.push(SceneObject {
            name: name_of(k),
            shape,
            position: [t.x, t.y, t.z],
            orientation_wxyz: [q.w, q.i, q.j, q.k],
            task_object: false,
        });
    };
    for (k, (p, pose)) in primitives.iter().zip(primitive_poses).enumerate() {
        let ppath = format!("{path}.primitives[{k}]");
        let shape = moveit_primitive(p, &ppath, origin)?;
        let pose = moveit_pose(Some(pose), &format!("{path}.primitive_poses[{k}]"), origin)?;
        push(k, shape, base_from_object * pose);
    }
    for (k, (m, pose)) in meshes.iter().zip(mesh_poses).enumerate() {
        let mpath = format!("{path}.meshes[{k}]");
        let shape = moveit_mesh(m, &mpath, origin, format!("{origin}#{id}"))?;
        let pose = moveit_pose(Some(pose), &format!("{path}.mesh_poses[{k}]"), origin)?;
        push(primitives.len() + k, shape, base_from_object * pose);
    }
    Ok(())
}

/// `moveit_msgs/AllowedCollisionMatrix`: the pairs whose entry is `true`.
fn moveit_acm(acm: &Value, origin: &str) -> Result<Vec<[String; 2]>> {
    let bad = |reason: &str| scene_err(origin, format!("allowed_collision_matrix: {reason}"));
    let names: Vec<String> = match acm.get("entry_names") {
        None | Some(Value::Null) => return Ok(Vec::new()),
        Some(Value::Sequence(s)) => s
            .iter()
            .map(|n| n.as_str().map(str::to_owned))
            .collect::<Option<_>>()
            .ok_or_else(|| bad("entry_names must be strings"))?,
        Some(_) => return Err(bad("entry_names must be a list")),
    };
    let rows = match acm.get("entry_values") {
        Some(Value::Sequence(s)) => s,
        _ => return Err(bad("entry_values must be a list of rows")),
    };
    if rows.len() != names.len() {
        return Err(bad(&format!(
            "{} entry_names but {} rows of entry_values",
            names.len(),
            rows.len()
        )));
    }
    let mut pairs = Vec::new();
    let mut seen = HashMap::new();
    for (i, row) in rows.iter().enumerate() {
        let Value::Sequence(row) = row else {
            return Err(bad(&format!("entry_values[{i}] must be a list")));
        };
        if row.len() != names.len() {
            return Err(bad(&format!(
                "entry_values[{i}] has {} values, expected {}",
                row.len(),
                names.len()
            )));
        }
        for (j, v) in row.iter().enumerate() {
            let allowed = v
                .as_bool()
                .ok_or_else(|| bad(&format!("entry_values[{i}][{j}] must be true or false")))?;
            if allowed && i != j {
                let (a, b) = if names[i] <= names[j] {
                    (&names[i], &names[j])
                } else {
                    (&names[j], &names[i])
                };
                if seen.insert((a.clone(), b.clone()), ()).is_none() {
                    pairs.push([a.clone(), b.clone()]);
                }
            }
        }
    }
    Ok(pairs)
}

/// An indexed triangle mesh (metres).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriangleMesh {
    /// Vertices, each once.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// Reads an STL file, binary or ASCII (told apart by size and content).
    /// Identical vertices are merged.
    pub fn from_stl_file(path: impl AsRef<Path>) -> Result<TriangleMesh> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| Error::Io {
            action: "read",
            path: path.to_owned(),
            source,
        })?;
        TriangleMesh::from_stl_bytes(&bytes, &path.display().to_string())
    }

    /// Parses STL data, binary or ASCII. A file is binary when its size is
    /// exactly 84 + 50 * (the triangle count in bytes 80..84); otherwise it
    /// must be ASCII (`solid ... facet ... vertex x y z ... endsolid`).
    pub fn from_stl_bytes(bytes: &[u8], origin: &str) -> Result<TriangleMesh> {
        let err = |reason: String| scene_err(origin, format!("malformed STL: {reason}"));
        let mut builder = MeshBuilder::default();
        let binary_count = bytes
            .get(80..84)
            .and_then(|b| <[u8; 4]>::try_from(b).ok())
            .map(u32::from_le_bytes);
        let is_binary = binary_count.is_some_and(|n| 84 + 50 * n as u64 == bytes.len() as u64);
        if is_binary {
            for tri in bytes.get(84..).unwrap_or_default().chunks_exact(50) {
                let mut corners = [[0.0f64; 3]; 3];
                for (c, corner) in corners.iter_mut().enumerate() {
                    for (a, v) in corner.iter_mut().enumerate() {
                        let at = 12 + 12 * c + 4 * a;
                        let raw = tri
                            .get(at..at + 4)
                            .and_then(|b| <[u8; 4]>::try_from(b).ok())
                            .ok_or_else(|| err("truncated triangle".into()))?;
                        *v = f64::from(f32::from_le_bytes(raw));
                    }
                }
                builder.push(corners, &err)?;
            }
        } else {
            let text = std::str::from_utf8(bytes).map_err(|_| {
                err(format!(
                    "neither binary ({} bytes does not match the triangle count) nor ASCII text",
                    bytes.len()
                ))
            })?;
            let mut tokens = text.split_whitespace();
            if tokens.next().map(str::to_ascii_lowercase).as_deref() != Some("solid") {
                return Err(err("an ASCII STL must start with 'solid'".into()));
            }
            let mut corners = Vec::with_capacity(3);
            let mut ended = false;
            while let Some(tok) = tokens.next() {
                match tok.to_ascii_lowercase().as_str() {
                    "vertex" => {
                        let mut v = [0.0; 3];
                        for x in v.iter_mut() {
                            let t = tokens
                                .next()
                                .ok_or_else(|| err("a vertex has fewer than 3 numbers".into()))?;
                            *x = t
                                .parse::<f64>()
                                .map_err(|_| err(format!("'{t}' is not a number")))?;
                        }
                        corners.push(v);
                    }
                    "endloop" => {
                        let [a, b, c] =
                            <[[f64; 3]; 3]>::try_from(corners.as_slice()).map_err(|_| {
                                err(format!(
                                    "a facet has {} vertices, expected 3",
                                    corners.len()
                                ))
                            })?;
                        builder.push([a, b, c], &err)?;
                        corners.clear();
                    }
                    "endsolid" => {
                        ended = true;
                        break;
                    }
                    _ => {}
                }
            }
            if !ended {
                return Err(err("no 'endsolid' (the file is truncated)".into()));
            }
        }
        if builder.mesh.triangles.is_empty() {
            return Err(err("no triangles".into()));
        }
        Ok(builder.mesh)
    }

    /// Binary STL bytes of the mesh (f32 coordinates, normals from the winding).
    pub fn to_stl_binary(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(84 + 50 * self.triangles.len());
        let mut header = [0u8; 80];
        let tag = b"binary STL written by ARCADE";
        header[..tag.len()].copy_from_slice(tag);
        out.extend_from_slice(&header);
        out.extend_from_slice(&(self.triangles.len() as u32).to_le_bytes());
        for t in &self.triangles {
            let c = self.corners(t);
            for x in normal(&c).iter().chain(c.iter().flatten()) {
                out.extend_from_slice(&(*x as f32).to_le_bytes());
            }
            out.extend_from_slice(&[0, 0]);
        }
        out
    }

    /// ASCII STL text of the mesh.
    pub fn to_stl_ascii(&self, name: &str) -> String {
        use std::fmt::Write;
        let mut s = format!("solid {name}\n");
        for t in &self.triangles {
            let c = self.corners(t);
            let n = normal(&c);
            let _ = writeln!(s, "  facet normal {:e} {:e} {:e}", n[0], n[1], n[2]);
            s.push_str("    outer loop\n");
            for v in &c {
                let _ = writeln!(s, "      vertex {:e} {:e} {:e}", v[0], v[1], v[2]);
            }
            s.push_str("    endloop\n  endfacet\n");
        }
        let _ = writeln!(s, "endsolid {name}");
        s
    }

    fn corners(&self, t: &[u32; 3]) -> [[f64; 3]; 3] {
        let at = |i: u32| self.vertices.get(i as usize).copied().unwrap_or([0.0; 3]);
        [at(t[0]), at(t[1]), at(t[2])]
    }
}

fn normal(c: &[[f64; 3]; 3]) -> [f64; 3] {
    let a = Vector3::from(c[0]);
    let n = (Vector3::from(c[1]) - a).cross(&(Vector3::from(c[2]) - a));
    let len = n.norm();
    if len > 0.0 {
        (n / len).into()
    } else {
        [0.0; 3]
    }
}

#[derive(Default)]
struct MeshBuilder {
    mesh: TriangleMesh,
    index: HashMap<[u64; 3], u32>,
}

impl MeshBuilder {
    fn push(&mut self, corners: [[f64; 3]; 3], err: &dyn Fn(String) -> Error) -> Result<()> {
        let mut tri = [0u32; 3];
        for (t, v) in tri.iter_mut().zip(corners) {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(err(format!("vertex {v:?} is not finite")));
            }
            // +0.0 and -0.0 are one vertex.
            let key = v.map(|x| (x + 0.0).to_bits());
            let next = u32::try_from(self.mesh.vertices.len())
                .map_err(|_| err("more than 2^32 vertices".into()))?;
            *t = *self.index.entry(key).or_insert_with(|| {
                self.mesh.vertices.push(v);
                next
            });
        }
        self.mesh.triangles.push(tri);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn embedded_scenes_parse_and_round_trip() {
        for (name, _) in EMBEDDED_SCENES {
            let s = Scene::embedded(name).unwrap();
            assert_eq!(s.name, name);
            assert_eq!(s.objects[0].name, "table");
            let yaml = s.to_yaml_string().unwrap();
            assert_eq!(Scene::from_str(&yaml, "yaml", None).unwrap(), s);
            let json = s.to_json_string().unwrap();
            assert_eq!(Scene::from_str(&json, "json", None).unwrap(), s);
        }
        assert!(Scene::embedded("juggle").is_err());
    }

    #[test]
    fn detection_by_content() {
        let moveit = "world:\n  collision_objects: []\n";
        assert_eq!(
            SceneFormat::detect(moveit, "t").unwrap(),
            SceneFormat::MoveIt
        );
        assert_eq!(
            SceneFormat::detect("objects: []\n", "t").unwrap(),
            SceneFormat::Arcade
        );
        assert!(SceneFormat::detect("- 1\n- 2\n", "t").is_err());
    }

    #[test]
    fn unknown_fields_are_rejected() {
        let text = "objects:\n  - name: a\n    shape: {type: sphere, radius: 0.1}\n    position: [0, 0, 0]\n    colour: red\n";
        let e = Scene::from_str(text, "x.yaml", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("colour") && e.ends_with("x.yaml"), "{e}");
    }
}
