#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]
//! The exact collision checker (parry3d) on the embedded Fetch: scene
//! contacts at known FK positions, self-collision, the allowed-collision
//! matrix, path checking, meshes, and (opt-in) the MotionBenchMaker goals.

mod common;

use std::collections::HashMap;
use std::path::Path;

use arcade_core::scene::{Scene, SceneObject, SceneShape, TriangleMesh};
use arcade_core::{KinematicChain, Robot};
use arcade_plan::StateValidator;
use arcade_plan::collision::{
    AcmOptions, AllowedCollisionMatrix, DisableReason, ExactChecker, PathFault,
};

fn fetch() -> Robot {
    arcade_core::fetch::fetch().unwrap()
}

/// The `arm` group with the torso held at 0.15 m (the tasks' height).
fn arm(robot: &Robot) -> KinematicChain {
    let held = HashMap::from([("torso_lift_joint".to_owned(), 0.15)]);
    arcade_core::group::load_group(robot, "arm", None, &held).unwrap()
}

fn probe(name: &str, at: [f64; 3], side_m: f64) -> SceneObject {
    SceneObject {
        name: name.into(),
        shape: SceneShape::Box { size: [side_m; 3] },
        position: at,
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object: false,
    }
}

fn scene_with(objects: Vec<SceneObject>) -> Scene {
    Scene {
        name: "test".into(),
        objects,
        ..Scene::default()
    }
}

fn checker(scene: &Scene) -> ExactChecker {
    let robot = fetch();
    let chain = arm(&robot);
    ExactChecker::new(
        &robot,
        &chain,
        scene,
        AllowedCollisionMatrix::fetch().unwrap(),
    )
    .unwrap()
}

const ZERO: [f64; 7] = [0.0; 7];
/// The start configuration of the embedded tasks (arm raised, elbow bent).
const RAISED: [f64; 7] = [0.0, -0.6, 0.0, 1.6, 0.0, 0.6, 0.0];
/// The arm hanging straight down from the shoulder, through the base.
const HANGING: [f64; 7] = [0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0];
/// Elbow and wrist folded back so that the gripper lies on the shoulder.
const FOLDED: [f64; 7] = [0.0, 0.0, 0.0, 2.25, 0.0, 2.16, 0.0];

#[test]
fn a_box_at_the_gripper_collides_and_one_far_away_does_not() {
    let robot = fetch();
    let chain = arm(&robot);
    for q in [ZERO, RAISED] {
        let tip = chain.fk(&q).unwrap().trans;
        let at = [tip.x, tip.y, tip.z];
        let near = checker(&scene_with(vec![probe("probe", at, 0.02)]));
        let (link, object) = near.first_contact(&q).expect("the probe is in the gripper");
        assert_eq!(object, "probe");
        assert!(
            [
                "gripper_link",
                "l_gripper_finger_link",
                "r_gripper_finger_link"
            ]
            .contains(&link.as_str()),
            "{link}"
        );
        assert!(!near.is_valid(&q));
        // 30 cm beside the gripper, the same probe is free.
        let above = checker(&scene_with(vec![probe(
            "probe",
            [at[0], at[1] + 0.3, at[2]],
            0.02,
        )]));
        assert_eq!(above.first_contact(&q), None, "{q:?}");
        let far = checker(&scene_with(vec![probe("probe", [3.0, 3.0, 3.0], 0.5)]));
        assert!(far.is_valid(&q));
    }
}

#[test]
fn cylinders_stand_along_z() {
    // A thin tall cylinder above the stretched arm's gripper body (whose box
    // lies 0.031 to 0.155 m behind the gripper_link origin, 8 cm high): along
    // z it reaches down into the gripper, along x or y (a wrong axis) it would not.
    let robot = fetch();
    let chain = arm(&robot);
    let tip = chain.fk(&ZERO).unwrap().trans;
    let pole = |dz: f64| SceneObject {
        name: "pole".into(),
        shape: SceneShape::Cylinder {
            radius: 0.005,
            length: 0.6,
        },
        position: [tip.x - 0.09, tip.y, tip.z + dz],
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object: false,
    };
    assert!(!checker(&scene_with(vec![pole(0.25)])).is_valid(&ZERO));
    assert!(checker(&scene_with(vec![pole(0.40)])).is_valid(&ZERO));
}

#[test]
fn self_collisions_of_fetch_are_found_and_usual_configurations_are_free() {
    let c = checker(&Scene::default());
    assert_eq!(c.first_contact(&ZERO), None);
    assert_eq!(c.first_contact(&RAISED), None);
    let hanging = c.contacts(&HANGING);
    assert!(
        hanging.iter().any(|(a, b)| a == "base_link"
            && ["gripper_link", "wrist_roll_link", "wrist_flex_link"].contains(&b.as_str())),
        "{hanging:?}"
    );
    let folded = c.contacts(&FOLDED);
    assert!(
        folded
            .iter()
            .any(|(a, b)| a.starts_with("shoulder_") && b == "gripper_link"),
        "{folded:?}"
    );
    assert!(!c.is_valid(&HANGING) && !c.is_valid(&FOLDED));
    // Fixed links do not collide with each other, whatever their overlap
    // (the base and the torso parts): only moving links are in the pairs.
    let moving: HashMap<String, bool> = c.links().into_iter().collect();
    assert!(moving["gripper_link"] && moving["shoulder_pan_link"]);
    assert!(!moving["base_link"] && !moving["torso_lift_link"] && !moving["head_pan_link"]);
}

#[test]
fn the_torso_moves_with_arm_with_torso() {
    let robot = fetch();
    let chain =
        arcade_core::group::load_group(&robot, "arm_with_torso", None, &HashMap::new()).unwrap();
    let c = ExactChecker::new(
        &robot,
        &chain,
        &Scene::default(),
        AllowedCollisionMatrix::fetch().unwrap(),
    )
    .unwrap();
    let moving: HashMap<String, bool> = c.links().into_iter().collect();
    assert!(moving["torso_lift_link"] && moving["head_pan_link"] && moving["bellows_link"]);
    assert!(!moving["base_link"] && !moving["torso_fixed_link"]);
    assert!(c.is_valid(&[0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
    // A shelf just above the head: free with the torso down, hit with it up.
    let shelf = scene_with(vec![SceneObject {
        name: "shelf".into(),
        shape: SceneShape::Box {
            size: [0.6, 0.6, 0.02],
        },
        position: [0.0, 0.0, 1.35],
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object: false,
    }]);
    let c = ExactChecker::new(
        &robot,
        &chain,
        &shelf,
        AllowedCollisionMatrix::fetch().unwrap(),
    )
    .unwrap();
    assert!(c.is_valid(&[0.0; 8]));
    let up = [0.38, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        c.first_contact(&up).map(|p| p.1),
        Some("shelf".to_owned()),
        "{:?}",
        c.contacts(&up)
    );
}

#[test]
fn acm_holds_every_adjacent_pair_and_is_what_sampling_gives() {
    let robot = fetch();
    // The embedded matrix is exactly what `compute` gives with the default options.
    let computed = AllowedCollisionMatrix::compute(&robot, &AcmOptions::default()).unwrap();
    if std::env::var_os("ARCADE_REGENERATE_ACM").is_some() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/fetch_acm.srdf");
        std::fs::write(&path, fetch_acm_srdf(&computed)).unwrap();
        return;
    }
    assert_eq!(
        fetch_acm_srdf(&computed),
        include_str!("../assets/fetch_acm.srdf"),
        "regenerate with ARCADE_REGENERATE_ACM=1 cargo test -p arcade-plan --test exact_collision"
    );
    let acm = AllowedCollisionMatrix::fetch().unwrap();
    assert_eq!(computed, acm);
    for j in &robot.joints {
        let (p, c) = (&robot.links[j.parent], &robot.links[j.child]);
        assert_eq!(
            acm.reason(&p.name, &c.name),
            Some(DisableReason::Adjacent),
            "{} - {}",
            p.name,
            c.name
        );
    }
    // Through fixed joints: the torso_fixed_link is welded to the base, so
    // it is adjacent to the base's children.
    for other in ["torso_lift_link", "l_wheel_link", "r_wheel_link"] {
        assert_eq!(
            acm.reason("torso_fixed_link", other),
            Some(DisableReason::Adjacent),
            "{other}"
        );
    }
    // The fingers overlap each other when closed (the default state).
    assert_eq!(
        acm.reason("l_gripper_finger_link", "r_gripper_finger_link"),
        Some(DisableReason::Default)
    );
    // Pairs that can touch stay checked.
    for (a, b) in [
        ("base_link", "gripper_link"),
        ("shoulder_pan_link", "gripper_link"),
        ("torso_lift_link", "shoulder_lift_link"),
        ("torso_lift_link", "wrist_roll_link"),
    ] {
        assert!(!acm.is_allowed(a, b), "{a} - {b}");
    }
    // The adjacent pairs alone are a subset.
    for (a, b, _) in AllowedCollisionMatrix::adjacent(&robot).iter() {
        assert_eq!(acm.reason(a, b), Some(DisableReason::Adjacent));
    }
}

fn fetch_acm_srdf(acm: &AllowedCollisionMatrix) -> String {
    let o = AcmOptions::default();
    acm.to_srdf_string(
        "fetch",
        &format!(
            "Allowed-collision matrix of ARCADE's embedded Fetch, generated by \
             AllowedCollisionMatrix::compute ({} samples, seed {:#x}, always >= {}); \
             regenerated by the test acm_holds_every_adjacent_pair_and_is_what_sampling_gives \
             of crates/arcade-plan/tests/exact_collision.rs with ARCADE_REGENERATE_ACM=1",
            o.samples, o.seed, o.always_fraction
        ),
    )
}

#[test]
fn an_srdf_acm_is_used_as_given() {
    // Allowing the folded pairs makes the folded configuration valid.
    let robot = fetch();
    let chain = arm(&robot);
    let mut srdf = String::from("<?xml version=\"1.0\"?>\n<robot name=\"fetch\">\n");
    for (a, b, _) in AllowedCollisionMatrix::fetch().unwrap().iter() {
        srdf.push_str(&format!(
            "  <disable_collisions link1=\"{a}\" link2=\"{b}\" reason=\"Never\"/>\n"
        ));
    }
    for link in [
        "gripper_link",
        "l_gripper_finger_link",
        "r_gripper_finger_link",
    ] {
        for other in ["shoulder_pan_link", "shoulder_lift_link"] {
            srdf.push_str(&format!(
                "  <disable_collisions link1=\"{link}\" link2=\"{other}\"/>\n"
            ));
        }
    }
    srdf.push_str("</robot>\n");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fetch.srdf");
    std::fs::write(&path, &srdf).unwrap();
    let acm = AllowedCollisionMatrix::from_srdf_file(&path).unwrap();
    assert_eq!(
        acm.reason("gripper_link", "shoulder_lift_link"),
        Some(DisableReason::User)
    );
    let c = ExactChecker::new(&robot, &chain, &Scene::default(), acm).unwrap();
    assert_eq!(c.first_contact(&FOLDED), None);
    let missing = AllowedCollisionMatrix::from_srdf_file(dir.path().join("nope.srdf"));
    assert!(missing.unwrap_err().to_string().contains("nope.srdf"));
}

#[test]
fn scene_allowed_collisions_are_honoured() {
    let robot = fetch();
    let chain = arm(&robot);
    let tip = chain.fk(&ZERO).unwrap().trans;
    let mut scene = scene_with(vec![probe("cube", [tip.x, tip.y, tip.z], 0.02)]);
    for link in [
        "gripper_link",
        "l_gripper_finger_link",
        "r_gripper_finger_link",
    ] {
        scene
            .allowed_collisions
            .push([link.to_owned(), "cube".to_owned()]);
    }
    let c = ExactChecker::new(
        &robot,
        &chain,
        &scene,
        AllowedCollisionMatrix::fetch().unwrap(),
    )
    .unwrap();
    assert!(c.is_valid(&ZERO));
}

#[test]
fn a_fixed_link_in_the_scene_invalidates_every_configuration() {
    let c = checker(&scene_with(vec![probe("crate", [0.0, 0.0, 0.2], 0.1)]));
    assert_eq!(
        c.static_contact(),
        Some(&("base_link".to_owned(), "crate".to_owned()))
    );
    assert!(!c.is_valid(&ZERO));
}

/// Two links that the same group joint carries (the wrist roll link and the
/// gripper fixed to it) never move relative to each other: checked once,
/// and when they touch every configuration is in collision, for the exact
/// checker and for the planning validator (whose spheres never test them).
#[test]
fn links_that_move_together_are_checked_once() {
    let robot = fetch();
    let chain = arm(&robot);
    let mut acm = AllowedCollisionMatrix::new();
    for (a, b, reason) in AllowedCollisionMatrix::fetch().unwrap().iter() {
        let pair = [a, b];
        if !(pair.contains(&"wrist_roll_link") && pair.contains(&"gripper_link")) {
            acm.allow(a, b, reason);
        }
    }
    let scene = Scene::default();
    let c = ExactChecker::new(&robot, &chain, &scene, acm.clone()).unwrap();
    let (first, second) = c.static_contact().expect("the wrist touches the gripper");
    let mut names = [first.as_str(), second.as_str()];
    names.sort();
    assert_eq!(names, ["gripper_link", "wrist_roll_link"]);
    assert!(!c.is_valid(&ZERO));
    // Listed once, as the contact at every configuration.
    assert_eq!(c.contacts(&ZERO), vec![(first.clone(), second.clone())]);
    let world = arcade_plan::world::World::new(&robot, &chain, &scene, Some(acm)).unwrap();
    assert!(
        world.fast.is_valid(&ZERO),
        "the spheres never test the pair"
    );
    assert!(!world.validator(true).is_valid(&ZERO));
    assert!(!world.planning_validator().is_valid(&ZERO));
    // With the pair allowed (Fetch's matrix), the same configuration is free.
    assert!(checker(&scene).static_contact().is_none());
    assert!(checker(&scene).is_valid(&ZERO));
}

/// The planning validator remembers its last exact answers per thread;
/// one world's answer at a configuration must never be given for another
/// world's. Two worlds whose box sits just clear of the gripper and just in
/// contact with it (the spheres flag both, so the exact checker decides),
/// asked in turn at the same configuration.
#[test]
fn remembered_confirmations_belong_to_their_world() {
    let robot = fetch();
    let chain = arm(&robot);
    let tip = chain.fk(&ZERO).unwrap().trans;
    let side = 0.04;
    let at = |gap: f64| [tip.x + gap, tip.y, tip.z];
    let free = |gap: f64| checker(&scene_with(vec![probe("block", at(gap), side)])).is_valid(&ZERO);
    // Where the block's centre leaves the gripper, to 0.1 mm.
    let (mut touching, mut clear) = (0.0, 0.4);
    assert!(!free(touching) && free(clear));
    while clear - touching > 1e-4 {
        let mid = 0.5 * (touching + clear);
        if free(mid) {
            clear = mid;
        } else {
            touching = mid;
        }
    }
    let world = |gap: f64| {
        let scene = scene_with(vec![probe("block", at(gap), side)]);
        arcade_plan::world::World::new(&robot, &chain, &scene, None).unwrap()
    };
    let (near, into) = (world(clear + 5e-4), world(touching - 5e-4));
    assert!(!near.fast.is_valid(&ZERO) && !into.fast.is_valid(&ZERO));
    for round in 0..3 {
        assert!(near.validator(true).is_valid(&ZERO), "round {round}");
        assert!(!into.validator(true).is_valid(&ZERO), "round {round}");
        assert!(near.planning_validator().is_valid(&ZERO), "round {round}");
        assert!(!into.planning_validator().is_valid(&ZERO), "round {round}");
    }
    // A motion that starts there answers as its world does too.
    let away = [0.0, -0.6, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert!(near.validator(true).is_motion_valid(&ZERO, &away));
    assert!(!into.validator(true).is_motion_valid(&ZERO, &away));
}

#[test]
fn paths_are_checked_at_the_stated_resolution() {
    let robot = fetch();
    let chain = arm(&robot);
    // A thin post through the gripper body (0.09 m behind the gripper_link
    // origin) that the gripper sweeps through when the shoulder pans from
    // -0.5 to 0.5 rad, but that neither end touches.
    let tip = chain.fk(&ZERO).unwrap().trans;
    let post = SceneObject {
        name: "post".into(),
        shape: SceneShape::Cylinder {
            radius: 0.004,
            length: 0.3,
        },
        position: [tip.x - 0.09, tip.y, tip.z],
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object: false,
    };
    let c = checker(&scene_with(vec![post]));
    let a = vec![-0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let b = vec![0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert!(c.is_valid(&a) && c.is_valid(&b));
    let start = vec![-0.5, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0];
    let path = vec![start, a.clone(), b.clone()];
    let err = c.check_path(&path, 0.01).unwrap_err();
    assert_eq!(err.segment, 1);
    assert!((err.fraction - 0.5).abs() < 0.1, "{err}");
    assert!(
        matches!(&err.fault, PathFault::Contact { second, .. } if second == "post"),
        "{err}"
    );
    // A resolution of 1 rad checks only the ends of each segment and misses the post.
    assert!(c.check_path(&path, 1.0).is_ok());
    // The StateValidator view, at the checker's 0.01 rad.
    let v: &dyn StateValidator = &c;
    assert_eq!(v.dof(), 7);
    assert!(!v.is_motion_valid(&a, &b));
    assert!(v.is_motion_valid(&a, &a));
    let coarse = c.clone().with_motion_resolution(2.0).unwrap();
    assert!(coarse.is_motion_valid(&a, &b));
    // Malformed paths and out-of-limits configurations.
    assert!(matches!(
        c.check_path(&[], 0.01).unwrap_err().fault,
        PathFault::Malformed { .. }
    ));
    assert!(matches!(
        c.check_path(std::slice::from_ref(&a), 0.0)
            .unwrap_err()
            .fault,
        PathFault::Malformed { .. }
    ));
    let nan = vec![f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert!(matches!(
        c.check_path(&[a.clone(), nan.clone()], 0.01)
            .unwrap_err()
            .fault,
        PathFault::Malformed { .. }
    ));
    assert!(!c.is_valid(&nan) && !c.is_valid(&[0.0; 3]));
    let beyond = vec![0.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.0];
    let e = c.check_path(&[a.clone(), beyond], 0.01).unwrap_err();
    assert!(
        matches!(&e.fault, PathFault::OutOfLimits { joint, .. } if joint == "wrist_flex_joint"),
        "{e}"
    );
    assert!(c.clone().with_motion_resolution(f64::NAN).is_err());
}

/// A cube of side `s` centred at the origin.
fn cube(s: f64) -> TriangleMesh {
    common::cube_at([0.0; 3], s, 0)
}

#[test]
fn mesh_links_are_convex_hulls_of_their_stl() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("cube.stl"), cube(1.0).to_stl_binary()).unwrap();
    // A one-joint robot whose link is a 0.2 m cube mesh (scale 0.2) 1 m along x.
    let urdf = r#"<robot name="m">
      <link name="base"/>
      <link name="arm"><collision><origin xyz="1 0 0"/>
        <geometry><mesh filename="cube.stl" scale="0.2 0.2 0.2"/></geometry></collision></link>
      <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    </robot>"#;
    let urdf_path = dir.path().join("m.urdf");
    std::fs::write(&urdf_path, urdf).unwrap();
    let robot = Robot::from_urdf_file(&urdf_path, &Default::default()).unwrap();
    let spec = arcade_core::GroupSpec {
        name: "g".into(),
        base_link: "base".into(),
        tip_link: "arm".into(),
        joints: None,
    };
    let chain = KinematicChain::new(&robot, &spec, &HashMap::new()).unwrap();
    let mut scene = scene_with(vec![probe("p", [1.0, 0.12, 0.0], 0.02)]);
    scene.frame = "base".into();
    let c = ExactChecker::new(&robot, &chain, &scene, AllowedCollisionMatrix::new()).unwrap();
    // The cube spans y in [-0.1, 0.1]: the probe at y = 0.12 (half side 0.01) is outside it.
    assert!(c.is_valid(&[0.0]));
    // Turned by 0.1 rad the cube's corner sweeps into the probe.
    assert_eq!(
        c.first_contact(&[0.1]),
        Some(("arm".to_owned(), "p".to_owned()))
    );
    // An unresolvable mesh is an error naming the link.
    let bad = urdf.replace("cube.stl", "missing.stl");
    let bad_robot =
        Robot::from_urdf_str(&bad, "bad", Some(dir.path()), &Default::default()).unwrap();
    let chain = KinematicChain::new(&bad_robot, &spec, &HashMap::new()).unwrap();
    let e = ExactChecker::new(&bad_robot, &chain, &scene, AllowedCollisionMatrix::new())
        .err()
        .unwrap();
    assert!(e.to_string().contains("missing.stl"), "{e}");
}

#[test]
fn scene_meshes_collide_as_surfaces() {
    // A 10 cm mesh cube whose bottom face cuts through the gripper body.
    let m = cube(0.1);
    let robot = fetch();
    let chain = arm(&robot);
    let tip = chain.fk(&ZERO).unwrap().trans;
    let mesh = |at: [f64; 3]| SceneObject {
        name: "mesh".into(),
        shape: SceneShape::Mesh {
            source: String::new(),
            vertices: m.vertices.clone(),
            triangles: m.triangles.clone(),
            scale: [1.0; 3],
        },
        position: at,
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object: false,
    };
    let (x, y, z) = (tip.x - 0.09, tip.y, tip.z);
    assert!(!checker(&scene_with(vec![mesh([x, y, z + 0.05])])).is_valid(&ZERO));
    assert!(checker(&scene_with(vec![mesh([x, y, z + 0.3])])).is_valid(&ZERO));
}

#[test]
fn scene_in_another_frame_is_an_error() {
    let robot = fetch();
    let chain = arm(&robot);
    let scene = Scene {
        frame: "odom".into(),
        ..Scene::default()
    };
    let e = ExactChecker::new(&robot, &chain, &scene, AllowedCollisionMatrix::new())
        .err()
        .unwrap();
    assert!(e.to_string().contains("odom"), "{e}");
}

/// Opt-in: every MotionBenchMaker Fetch goal state (valid by construction)
/// is collision-free for our exact checker with `arm_with_torso`.
/// `ARCADE_MBM_DIR=/path/to/mbm_fetch cargo test -p arcade-plan --release --test exact_collision -- --ignored --nocapture`;
/// `ARCADE_FETCH_URDF=.../fetch_description/robots/fetch.urdf` checks with the
/// official meshes (convex hulls) instead of the embedded primitives, and
/// `ARCADE_FETCH_SRDF=.../fetch.srdf` uses MoveIt's matrix. The embedded
/// primitives cover the meshes with margin, so fewer goals pass with them;
/// the test asserts a pass rate only with the official description.
#[test]
#[ignore = "needs the MotionBenchMaker problems: set ARCADE_MBM_DIR"]
fn mbm_goal_states_are_collision_free() {
    let Some(root) = std::env::var_os("ARCADE_MBM_DIR") else {
        panic!("set ARCADE_MBM_DIR to the folder of the MotionBenchMaker Fetch problem sets");
    };
    // Optional: the official Fetch description (meshes as convex hulls) and
    // its MoveIt SRDF instead of the embedded primitives and matrix.
    let robot = match std::env::var_os("ARCADE_FETCH_URDF") {
        None => fetch(),
        Some(urdf) => {
            let urdf = Path::new(&urdf);
            let package = urdf.parent().and_then(Path::parent).unwrap();
            let options = arcade_core::LoadOptions {
                packages: arcade_core::package::PackageResolver::new()
                    .with_package("fetch_description", package),
            };
            arcade_core::fetch::load_robot(Some(urdf), &options).unwrap()
        }
    };
    let acm_source = match (
        std::env::var_os("ARCADE_FETCH_SRDF"),
        std::env::var_os("ARCADE_FETCH_URDF"),
    ) {
        (Some(_), _) => "the SRDF's",
        (None, Some(_)) => "computed by sampling",
        (None, None) => "the embedded Fetch's",
    };
    let fetch_acm = match std::env::var_os("ARCADE_FETCH_SRDF") {
        Some(srdf) => {
            let mut acm = AllowedCollisionMatrix::adjacent(&robot);
            acm.merge(&AllowedCollisionMatrix::from_srdf_file(srdf).unwrap());
            acm
        }
        None if std::env::var_os("ARCADE_FETCH_URDF").is_some() => {
            AllowedCollisionMatrix::compute(&robot, &AcmOptions::default()).unwrap()
        }
        None => AllowedCollisionMatrix::fetch().unwrap(),
    };
    println!("robot: {}, {} allowed pairs", robot.origin, fetch_acm.len());
    let mut sets: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    sets.sort();
    let (mut total, mut passed_ours, mut passed_theirs) = (0, 0, 0);
    let mut start_free = 0;
    let mut failures: HashMap<(String, String), usize> = HashMap::new();
    let mut depths: Vec<f64> = Vec::new();
    for set in &sets {
        let mut requests: Vec<_> = std::fs::read_dir(set)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("request") && n.ends_with(".yaml"))
            })
            .collect();
        requests.sort();
        let (mut set_total, mut set_ok) = (0, 0);
        for req_path in requests {
            let n = req_path.file_name().unwrap().to_str().unwrap();
            let scene_path = set.join(n.replace("request", "scene"));
            let scene = Scene::from_file(&scene_path).unwrap();
            let req: serde_norway::Value =
                serde_norway::from_str(&std::fs::read_to_string(&req_path).unwrap()).unwrap();
            let js = &req["start_state"]["joint_state"];
            let names: Vec<String> = js["name"]
                .as_sequence()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap().to_owned())
                .collect();
            let values: Vec<f64> = js["position"]
                .as_sequence()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let group = req["group_name"].as_str().unwrap();
            let chain0 =
                arcade_core::group::load_group(&robot, group, None, &HashMap::new()).unwrap();
            let group_joints = chain0.joint_names();
            let clamp = |name: &str, v: f64| {
                let j = &robot.joints[robot.joint_index(name).unwrap()];
                v.clamp(j.limits.lower, j.limits.upper)
            };
            let held: HashMap<String, f64> = names
                .iter()
                .zip(&values)
                .filter(|(n, _)| !group_joints.contains(n))
                .map(|(n, v)| (n.clone(), clamp(n, *v)))
                .collect();
            let chain = arcade_core::group::load_group(&robot, group, None, &held).unwrap();
            let mut goal = vec![f64::NAN; chain.dof()];
            for c in req["goal_constraints"][0]["joint_constraints"]
                .as_sequence()
                .unwrap()
            {
                let name = c["joint_name"].as_str().unwrap();
                let i = chain.variable_index(name).unwrap();
                goal[i] = clamp(name, c["position"].as_f64().unwrap());
            }
            let start: Vec<f64> = group_joints
                .iter()
                .map(|n| {
                    let k = names.iter().position(|m| m == n).unwrap();
                    clamp(n, values[k])
                })
                .collect();
            let ours = ExactChecker::new(&robot, &chain, &scene, fetch_acm.clone()).unwrap();
            // The scene's own matrix (MoveIt's, from Fetch's SRDF) plus adjacency.
            let theirs = ExactChecker::new(
                &robot,
                &chain,
                &scene,
                AllowedCollisionMatrix::adjacent(&robot),
            )
            .unwrap();
            total += 1;
            set_total += 1;
            match ours.first_contact(&goal) {
                None if ours.is_valid(&goal) => {
                    passed_ours += 1;
                    set_ok += 1;
                }
                None => panic!("{n}: goal outside the limits"),
                Some(pair) => {
                    let depth = ours
                        .penetrations(&goal)
                        .iter()
                        .map(|p| p.2)
                        .fold(0.0, f64::max);
                    depths.push(depth);
                    *failures.entry(pair).or_default() += 1;
                }
            }
            if theirs.is_valid(&goal) {
                passed_theirs += 1;
            }
            if ours.is_valid(&start) {
                start_free += 1;
            }
        }
        println!(
            "{}: {set_ok} / {set_total} goals collision-free",
            set.file_name().unwrap().to_string_lossy()
        );
    }
    let mut f: Vec<_> = failures.into_iter().collect();
    f.sort_by_key(|p| std::cmp::Reverse(p.1));
    println!(
        "all: {passed_ours} / {total} goals free with our ACM ({}), \
         {passed_theirs} / {total} with the scenes' MoveIt ACM; {start_free} / {total} start states free",
        acm_source
    );
    println!("first contacts of the failures: {f:?}");
    depths.sort_by(f64::total_cmp);
    let pct = |p: f64| {
        depths
            .get(((depths.len() as f64 - 1.0) * p) as usize)
            .copied()
    };
    println!(
        "deepest penetration of the failing goals (m): median {:?}, p90 {:?}, max {:?}",
        pct(0.5),
        pct(0.9),
        depths.last()
    );
    assert!(total > 0, "no requestNNNN.yaml found under {root:?}");
    if std::env::var_os("ARCADE_FETCH_URDF").is_some() {
        assert!(
            passed_ours as f64 >= 0.95 * total as f64,
            "{passed_ours} / {total}"
        );
    }
}
