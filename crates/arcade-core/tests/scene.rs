#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]
//! Scene files: ARCADE's format (YAML / JSON, with STL meshes), MoveIt
//! PlanningScene YAML, STL reading, and the errors of bad input.

use arcade_core::Error;
use arcade_core::scene::{Scene, SceneFormat, SceneShape, TriangleMesh};

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < tol)
}

/// A small PlanningScene written for this test: one object per primitive
/// type, types as names and numbers, positions and orientations as lists and
/// mappings, an object `pose`, a mesh, and an allowed-collision matrix.
const MOVEIT_SCENE: &str = r#"
name: inline_test
robot_state:
  joint_state:
    header: {frame_id: base_link}
    name: [a_joint]
    position: [0]
world:
  collision_objects:
    - header: {frame_id: base_link}
      id: crate
      primitives:
        - type: box
          dimensions: [0.1, 0.2, 0.3]
      primitive_poses:
        - position: [1.0, 2.0, 3.0]
          orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]
    - header: {frame_id: base_link}
      id: can
      primitives:
        - {type: 3, dimensions: [0.4, 0.05]}
      primitive_poses:
        - position: {x: 0.5, y: -0.5, z: 0.2}
          orientation: {x: 0, y: 0, z: 0, w: 1}
    - id: ball_pair
      pose:
        position: [0, 0, 1]
        orientation: [0, 0, 1, 0]
      primitives:
        - type: SPHERE
          dimensions: [0.07]
        - type: 2
          dimensions: [0.02]
      primitive_poses:
        - position: [0.1, 0, 0]
          orientation: [0, 0, 0, 1]
        - position: [0, 0.2, 0]
    - header: {frame_id: base_link}
      id: wedge
      meshes:
        - vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0], {x: 0, y: 0, z: 1}]
          triangles:
            - vertex_indices: [0, 2, 1]
            - vertex_indices: [0, 1, 3]
            - vertex_indices: [0, 3, 2]
            - vertex_indices: [1, 2, 3]
      mesh_poses:
        - position: [0, 0, 0.5]
          orientation: [0, 0, 0, 1]
allowed_collision_matrix:
  entry_names: [l1, l2, l3]
  entry_values:
    - [false, true, false]
    - [true, false, false]
    - [false, false, true]
"#;

#[test]
fn moveit_scene_dimensions_and_poses_map_as_in_shape_msgs() {
    assert_eq!(
        SceneFormat::detect(MOVEIT_SCENE, "t").unwrap(),
        SceneFormat::MoveIt
    );
    let s = Scene::from_str(MOVEIT_SCENE, "inline", None).unwrap();
    assert_eq!(s.name, "inline_test");
    assert_eq!(s.frame, "base_link");
    let names: Vec<&str> = s.objects.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(
        names,
        ["crate", "can", "ball_pair/0", "ball_pair/1", "wedge"]
    );

    // BOX: [x, y, z]; the orientation list is [x, y, z, w].
    let c = s.object("crate").unwrap();
    assert_eq!(
        c.shape,
        SceneShape::Box {
            size: [0.1, 0.2, 0.3]
        }
    );
    assert!(close(&c.position, &[1.0, 2.0, 3.0], 1e-12));
    let h = std::f64::consts::FRAC_1_SQRT_2;
    assert!(close(&c.orientation_wxyz, &[h, 0.0, 0.0, h], 1e-12));

    // CYLINDER (type 3): [height, radius].
    let can = s.object("can").unwrap();
    assert_eq!(
        can.shape,
        SceneShape::Cylinder {
            radius: 0.05,
            length: 0.4
        }
    );
    assert!(close(&can.position, &[0.5, -0.5, 0.2], 1e-12));

    // SPHERE: [radius]; object pose (180 deg about z, 1 m up) * primitive pose.
    let b0 = s.object("ball_pair/0").unwrap();
    assert_eq!(b0.shape, SceneShape::Sphere { radius: 0.07 });
    assert!(close(&b0.position, &[-0.1, 0.0, 1.0], 1e-12), "{b0:?}");
    let b1 = s.object("ball_pair/1").unwrap();
    assert_eq!(b1.shape, SceneShape::Sphere { radius: 0.02 });
    assert!(close(&b1.position, &[0.0, -0.2, 1.0], 1e-12), "{b1:?}");
    let q = b1.orientation_wxyz;
    assert!(
        q[0].abs() < 1e-12 && (q[3].abs() - 1.0).abs() < 1e-12,
        "{q:?}"
    );

    // Meshes: vertices as lists or mappings, triangles' vertex_indices.
    match &s.object("wedge").unwrap().shape {
        SceneShape::Mesh {
            vertices,
            triangles,
            ..
        } => {
            assert_eq!(vertices.len(), 4);
            assert_eq!(vertices[3], [0.0, 0.0, 1.0]);
            assert_eq!(triangles[3], [1, 2, 3]);
        }
        other => panic!("{other:?}"),
    }
    assert!(close(
        &s.object("wedge").unwrap().position,
        &[0.0, 0.0, 0.5],
        1e-12
    ));

    // The matrix: true entries off the diagonal, each pair once.
    assert_eq!(
        s.allowed_collisions,
        vec![["l1".to_owned(), "l2".to_owned()]]
    );

    // Written in ARCADE's format, it reads back the same.
    let back = Scene::from_str(&s.to_yaml_string().unwrap(), "again", None).unwrap();
    assert_eq!(back, s);
}

#[test]
fn bad_moveit_scenes_say_what_and_where() {
    let cases = [
        (
            MOVEIT_SCENE.replace("type: box", "type: pyramid"),
            "unknown primitive type 'pyramid'",
        ),
        (
            MOVEIT_SCENE.replace("type: 3", "type: 9"),
            "unknown primitive type 9",
        ),
        (
            MOVEIT_SCENE.replace("[0.4, 0.05]", "[0.4]"),
            "[height, radius]",
        ),
        (
            MOVEIT_SCENE.replace("position: [1.0, 2.0, 3.0]", "position: [.nan, 2.0, 3.0]"),
            "not finite",
        ),
        (
            MOVEIT_SCENE.replace(
                "orientation: {x: 0, y: 0, z: 0, w: 1}",
                "orientation: {x: 0, y: 0, z: 0, w: 0}",
            ),
            "zero quaternion",
        ),
        (
            MOVEIT_SCENE.replace(
                "- header: {frame_id: base_link}\n      id: can",
                "- header: {frame_id: odom}\n      id: can",
            ),
            "frame 'odom'",
        ),
        (
            MOVEIT_SCENE.replace("[0.1, 0.2, 0.3]", "[0.1, -0.2, 0.3]"),
            "must be positive",
        ),
        (
            MOVEIT_SCENE.replace("type: box", "type: cone"),
            "cone primitives are not supported",
        ),
        (
            MOVEIT_SCENE.replace("vertex_indices: [1, 2, 3]", "vertex_indices: [1, 2, 7]"),
            "names vertex 7",
        ),
    ];
    for (text, expected) in cases {
        let e = Scene::from_str(&text, "bad_scene.yaml", None).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, Error::Scene { .. }), "{msg}");
        assert!(msg.contains(expected), "{msg} lacks {expected}");
        assert!(msg.ends_with("bad_scene.yaml"), "{msg}");
        assert!(!msg.contains('\n'), "{msg}");
    }
    // The field is named.
    let e = Scene::from_str(
        &MOVEIT_SCENE.replace("type: box", "type: pyramid"),
        "x",
        None,
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("world.collision_objects[0].primitives[0].type"),
        "{e}"
    );
}

const ARCADE_SCENE: &str = "
name: shelf
frame: base_link
objects:
  - name: board
    shape: {type: box, size: [0.4, 0.8, 0.02]}
    position: [0.8, 0.0, 1.0]
  - name: jar
    shape: {type: cylinder, radius: 0.04, length: 0.12}
    position: [0.8, 0.1, 1.07]
    orientation_wxyz: [1, 0, 0, 0]
    task_object: true
goals: [[0.8, -0.2, 1.07]]
allowed_collisions: [[gripper_link, jar]]
";

#[test]
fn arcade_scenes_read_write_and_round_trip_as_yaml_and_json() {
    let s = Scene::from_str(ARCADE_SCENE, "inline", None).unwrap();
    assert_eq!(s.objects.len(), 2);
    assert_eq!(s.objects[0].orientation_wxyz, [1.0, 0.0, 0.0, 0.0]);
    assert!(!s.objects[0].task_object && s.objects[1].task_object);
    assert_eq!(s.task_objects().count(), 1);
    assert_eq!(s.goals, vec![[0.8, -0.2, 1.07]]);
    let dir = tempfile::tempdir().unwrap();
    for file in ["s.yaml", "s.json"] {
        let path = dir.path().join(file);
        s.write_file(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.trim_start().starts_with('{'), file.ends_with(".json"));
        assert_eq!(Scene::from_file(&path).unwrap(), s);
    }
}

#[test]
fn bad_arcade_scenes_say_what_and_where() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.yaml");
    let e = Scene::from_file(&missing).unwrap_err();
    assert!(matches!(e, Error::Io { .. }));
    assert!(e.to_string().contains("missing.yaml"), "{e}");

    let cases = [
        ("objects: [\n  - name: a\n", "malformed YAML"),
        (
            &*ARCADE_SCENE.replace("[0.8, 0.0, 1.0]", "[0.8, .nan, 1.0]"),
            "objects[0] ('board').position[1] is not finite",
        ),
        (
            &*ARCADE_SCENE.replace("type: box", "type: pyramid"),
            "pyramid",
        ),
        (
            &*ARCADE_SCENE.replace("name: jar", "name: board"),
            "used twice",
        ),
        (
            &*ARCADE_SCENE.replace("radius: 0.04", "radius: 0"),
            "positive",
        ),
        (
            &*ARCADE_SCENE.replace("[1, 0, 0, 0]", "[0, 0, 0, 0]"),
            "zero quaternion",
        ),
        ("[1, 2, 3]", "expected a mapping"),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("bad{i}.yaml"));
        std::fs::write(&path, text).unwrap();
        let e = Scene::from_file(&path).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, Error::Scene { .. }), "{msg}");
        assert!(msg.contains(expected), "{msg} lacks {expected}");
        assert!(msg.ends_with(&format!("bad{i}.yaml")), "{msg}");
        assert!(!msg.contains('\n'), "{msg}");
    }
}

/// ASCII STL of a unit cube at the origin, written by hand: 12 facets.
fn ascii_cube() -> String {
    let quads = [
        // -z, +z, -y, +y, -x, +x faces as two triangles each.
        [[0, 0, 0], [0, 1, 0], [1, 1, 0], [1, 0, 0]],
        [[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
        [[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]],
        [[0, 1, 0], [0, 1, 1], [1, 1, 1], [1, 1, 0]],
        [[0, 0, 0], [0, 0, 1], [0, 1, 1], [0, 1, 0]],
        [[1, 0, 0], [1, 1, 0], [1, 1, 1], [1, 0, 1]],
    ];
    let mut s = String::from("solid cube\n");
    for q in quads {
        for tri in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            s.push_str(" facet normal 0 0 0\n  outer loop\n");
            for v in tri {
                s.push_str(&format!("   vertex {} {} {}\n", v[0], v[1], v[2]));
            }
            s.push_str("  endloop\n endfacet\n");
        }
    }
    s.push_str("endsolid cube\n");
    s
}

/// The same cube as binary STL, built byte by byte.
fn binary_cube(ascii: &str) -> Vec<u8> {
    let numbers: Vec<f32> = ascii
        .lines()
        .filter_map(|l| l.trim().strip_prefix("vertex "))
        .flat_map(|r| r.split_whitespace().map(|x| x.parse::<f32>().unwrap()))
        .collect();
    // A header that starts with "solid", as some exporters write.
    let mut out = b"solid but binary".to_vec();
    out.resize(80, b' ');
    out.extend_from_slice(&12u32.to_le_bytes());
    for tri in numbers.chunks(9) {
        out.extend_from_slice(&[0u8; 12]);
        for x in tri {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.extend_from_slice(&[0, 0]);
    }
    out
}

fn check_cube(m: &TriangleMesh) {
    assert_eq!(m.vertices.len(), 8, "shared corners are merged");
    assert_eq!(m.triangles.len(), 12);
    for v in &m.vertices {
        assert!(v.iter().all(|&x| x == 0.0 || x == 1.0), "{v:?}");
    }
    // Every edge is shared by exactly two triangles: a closed surface.
    let mut edges = std::collections::HashMap::new();
    for t in &m.triangles {
        for k in 0..3 {
            let (a, b) = (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]));
            *edges.entry((a, b)).or_insert(0) += 1;
        }
    }
    assert_eq!(edges.len(), 18);
    assert!(edges.values().all(|&n| n == 2));
}

#[test]
fn stl_ascii_and_binary_read_and_round_trip() {
    let ascii = ascii_cube();
    let dir = tempfile::tempdir().unwrap();
    let a_path = dir.path().join("cube_ascii.stl");
    let b_path = dir.path().join("cube_binary.stl");
    std::fs::write(&a_path, &ascii).unwrap();
    std::fs::write(&b_path, binary_cube(&ascii)).unwrap();
    let a = TriangleMesh::from_stl_file(&a_path).unwrap();
    let b = TriangleMesh::from_stl_file(&b_path).unwrap();
    check_cube(&a);
    check_cube(&b);
    assert_eq!(a, b);
    // Our writers round-trip both ways.
    assert_eq!(
        TriangleMesh::from_stl_bytes(&a.to_stl_binary(), "w").unwrap(),
        a
    );
    assert_eq!(
        TriangleMesh::from_stl_bytes(a.to_stl_ascii("c").as_bytes(), "w").unwrap(),
        a
    );
    // A scene's mesh object names the file (relative to the scene) and a scale.
    let scene_path = dir.path().join("scene.yaml");
    std::fs::write(
        &scene_path,
        "objects:\n  - name: block\n    shape: {type: mesh, source: cube_binary.stl, scale: [0.1, 0.2, 0.3]}\n    position: [1, 0, 0]\n",
    )
    .unwrap();
    let s = Scene::from_file(&scene_path).unwrap();
    match &s.objects[0].shape {
        SceneShape::Mesh {
            source,
            vertices,
            triangles,
            scale,
        } => {
            assert_eq!(source, "cube_binary.stl");
            assert_eq!(*scale, [0.1, 0.2, 0.3]);
            assert_eq!(triangles.len(), 12);
            let max = vertices.iter().fold([0.0f64; 3], |m, v| {
                [m[0].max(v[0]), m[1].max(v[1]), m[2].max(v[2])]
            });
            assert!(close(&max, &[0.1, 0.2, 0.3], 1e-7), "{max:?}");
        }
        other => panic!("{other:?}"),
    }
    // Written back, the mesh is inline and reads the same without the STL file.
    let text = s.to_yaml_string().unwrap();
    std::fs::remove_file(&b_path).unwrap();
    assert_eq!(Scene::from_str(&text, "again", None).unwrap(), s);
    let e = Scene::from_file(&scene_path).unwrap_err();
    assert!(e.to_string().contains("cube_binary.stl"), "{e}");
}

#[test]
fn bad_stl_is_an_error_naming_the_file() {
    let ascii = ascii_cube();
    let mut truncated = binary_cube(&ascii);
    truncated.truncate(84 + 50 * 5);
    let cases: [(&[u8], &str); 5] = [
        (&truncated, "neither binary"),
        (b"solid x\n facet normal 0 0 1\n outer loop\n vertex 0 0 0\n", "endsolid"),
        (
            b"solid x\n facet\n outer loop\n vertex 0 0 0\n vertex 1 0\n endloop\n endfacet\nendsolid\n",
            "not a number",
        ),
        (b"solid x\nendsolid x\n", "no triangles"),
        (b"hello", "start with 'solid'"),
    ];
    for (bytes, expected) in cases {
        let e = TriangleMesh::from_stl_bytes(bytes, "part.stl").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(expected) && msg.ends_with("part.stl"), "{msg}");
    }
}

#[test]
fn embedded_task_scenes_are_arcade_scenes() {
    for name in ["reach", "push", "pick_and_place", "pouring"] {
        let s = Scene::embedded(name).unwrap();
        assert_eq!(s.frame, "base_link");
        let table = s.object("table").unwrap();
        // Table top at 0.70 m.
        match table.shape {
            SceneShape::Box { size } => {
                assert!((table.position[2] + size[2] / 2.0 - 0.70).abs() < 1e-12)
            }
            ref other => panic!("{other:?}"),
        }
        assert!(!s.goals.is_empty());
    }
}
