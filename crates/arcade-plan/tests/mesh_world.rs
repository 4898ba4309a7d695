//! A planning world for a robot whose collision geometry is meshes (a user's URDF, such as the
//! official Fetch description): the sphere model reads the mesh files and covers each mesh
//! the way the exact checker tests it (a convex mesh by its hull; a closed non-convex one, which
//! the exact checker tests as its triangle surface, by the solid it encloses), and the fast
//! checker stays conservative against the exact one, for moving and for fixed mesh links.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::HashMap;

use arcade_core::scene::{Scene, SceneObject, SceneShape, TriangleMesh};
use arcade_core::{GroupSpec, KinematicChain, Robot};
use arcade_plan::StateValidator;
use arcade_plan::collision::AllowedCollisionMatrix;
use arcade_plan::collision::spheres::{SphereModel, SphereOptions, cover_mesh, cover_mesh_file};
use arcade_plan::world::{APPROXIMATE_COVER_M, APPROXIMATE_SHRINK_M, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Two 0.2 m cubes 0.6 m apart along x: a closed mesh that fills half of its hull.
fn two_cubes() -> TriangleMesh {
    let mut mesh = common::cube_at([-0.3, 0.0, 0.0], 0.2, 0);
    let other = common::cube_at([0.3, 0.0, 0.0], 0.2, 8);
    mesh.vertices.extend(other.vertices);
    mesh.triangles.extend(other.triangles);
    mesh
}

/// A random point on the surface of one of `two_cubes`, moved by `dx` along x.
fn cube_surface_point(rng: &mut ChaCha8Rng, dx: f64) -> [f64; 3] {
    let cx = if rng.random_bool(0.5) { -0.3 } else { 0.3 };
    let mut p = [
        rng.random_range(-0.1..=0.1),
        rng.random_range(-0.1..=0.1),
        rng.random_range(-0.1..=0.1),
    ];
    let face = rng.random_range(0..3);
    p[face] = if rng.random_bool(0.5) { -0.1 } else { 0.1 };
    p[0] += cx + dx;
    p
}

fn probe(name: &str, at: [f64; 3], half: f64) -> SceneObject {
    SceneObject {
        name: name.into(),
        shape: SceneShape::Box {
            size: [2.0 * half; 3],
        },
        position: at,
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object: false,
    }
}

/// A one-joint robot: `arm` turns about z at the base and carries the two-cube mesh 1 m out
/// along x (so the cubes sit at x = 0.7 and 1.3).
fn robot(dir: &std::path::Path) -> Robot {
    std::fs::write(dir.join("two.stl"), two_cubes().to_stl_binary()).unwrap();
    let urdf = r#"<robot name="m">
      <link name="base"/>
      <link name="arm"><collision><origin xyz="1 0 0"/>
        <geometry><mesh filename="two.stl"/></geometry></collision></link>
      <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    </robot>"#;
    let path = dir.join("m.urdf");
    std::fs::write(&path, urdf).unwrap();
    Robot::from_urdf_file(&path, &Default::default()).unwrap()
}

fn chain(robot: &Robot) -> KinematicChain {
    let spec = GroupSpec {
        name: "g".into(),
        base_link: "base".into(),
        tip_link: "arm".into(),
        joints: None,
    };
    KinematicChain::new(robot, &spec, &HashMap::new()).unwrap()
}

fn scene(objects: Vec<SceneObject>) -> Scene {
    Scene {
        frame: "base".into(),
        objects,
        ..Scene::default()
    }
}

#[test]
fn a_non_convex_mesh_is_covered_as_the_solid_it_encloses() {
    let mesh = two_cubes();
    let o = SphereOptions::default();
    let surface = cover_mesh_file("arm", &mesh, [1.0; 3], &o).unwrap();
    let hull = cover_mesh("arm", &mesh.vertices, [1.0; 3], &o).unwrap();
    assert!(
        surface.spheres.len() < hull.spheres.len(),
        "{} vs {}",
        surface.spheres.len(),
        hull.spheres.len()
    );
    // Every point of both cubes' surfaces lies in a kept sphere.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..20_000 {
        let p = cube_surface_point(&mut rng, 0.0);
        assert!(surface.spheres.iter().any(|s| s.contains(p)), "{p:?}");
    }
    // No kept sphere reaches the middle of the gap between the cubes.
    assert!(!surface.spheres.iter().any(|s| s.contains([0.0, 0.0, 0.0])));
    assert!(hull.spheres.iter().any(|s| s.contains([0.0, 0.0, 0.0])));
}

/// A world of six random box probes around the one-joint robot (scene `s`).
fn probe_world(robot: &Robot, chain: &KinematicChain, rng: &mut ChaCha8Rng, s: usize) -> World {
    let objects = (0..6)
        .map(|i| {
            let (r, a) = (rng.random_range(0.4..1.6), rng.random_range(-3.2..3.2));
            let at = [
                r * f64::cos(a),
                r * f64::sin(a),
                rng.random_range(-0.15..0.15),
            ];
            probe(&format!("p{s}_{i}"), at, rng.random_range(0.01..0.05))
        })
        .collect();
    World::new(
        robot,
        chain,
        &scene(objects),
        Some(AllowedCollisionMatrix::new()),
    )
    .unwrap()
}

#[test]
fn a_world_of_a_mesh_robot_plans_with_a_conservative_fast_checker() {
    let dir = tempfile::tempdir().unwrap();
    let robot = robot(dir.path());
    let chain = chain(&robot);
    // A probe in the gap between the cubes at q = 0 (x = 1.0): free for the exact checker,
    // which tests a non-convex mesh as its surface, and for the fast one.
    let gap = scene(vec![probe("gap", [1.0, 0.0, 0.0], 0.03)]);
    let world = World::new(&robot, &chain, &gap, Some(AllowedCollisionMatrix::new())).unwrap();
    assert!(world.exact.is_valid(&[0.0]));
    assert!(world.fast.is_valid(&[0.0]));
    // Turned by 0.5 rad, a face of the arm's near cube (centre (0.614, 0.336)) cuts through a
    // probe at (0.566, 0.424); a probe wholly inside that cube touches no surface.
    let inside = scene(vec![probe("inside", [0.614, 0.336, 0.0], 0.03)]);
    let world = World::new(&robot, &chain, &inside, Some(AllowedCollisionMatrix::new())).unwrap();
    assert!(world.exact.is_valid(&[0.5]));
    let near = scene(vec![probe("near", [0.566, 0.424, 0.0], 0.03)]);
    let world = World::new(&robot, &chain, &near, Some(AllowedCollisionMatrix::new())).unwrap();
    assert!(!world.exact.is_valid(&[0.5]));
    assert!(!world.fast.is_valid(&[0.5]));
    // Conservative on random scenes: wherever the exact checker finds contact, so does the
    // fast one; the confirmed validator equals the exact checker.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut contacts = 0;
    for s in 0..20 {
        let world = probe_world(&robot, &chain, &mut rng, s);
        let confirmed = world.validator(true);
        for _ in 0..200 {
            let q = [rng.random_range(-3.0..3.0)];
            let exact = world.exact.is_valid(&q);
            if !exact {
                contacts += 1;
                assert!(!world.fast.is_valid(&q), "scene {s}, q = {q:?}");
            }
            assert_eq!(confirmed.is_valid(&q), exact, "scene {s}, q = {q:?}");
        }
    }
    assert!(contacts > 100, "{contacts} contacts");
}

/// The world's approximate checker (`World::approximate_checker`): a coarser mesh cover with
/// its spheres shrunk has far fewer spheres, and is not conservative: it misses some contacts
/// the exact checker finds (the approximate spheres are for the first stage of lazy plans).
#[test]
fn the_approximate_checker_of_a_mesh_robot_is_smaller_and_not_conservative() {
    let dir = tempfile::tempdir().unwrap();
    let robot = robot(dir.path());
    let chain = chain(&robot);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (mut contacts, mut missed, mut flagged) = (0, 0, 0);
    for s in 0..10 {
        let world = probe_world(&robot, &chain, &mut rng, s);
        let approximate = world.approximate_checker().unwrap();
        assert!(
            approximate.moving_sphere_count() * 2 < world.fast.moving_sphere_count(),
            "{} against {}",
            approximate.moving_sphere_count(),
            world.fast.moving_sphere_count()
        );
        let first = world
            .approximate_spheres(&world.planning_validator())
            .unwrap();
        for _ in 0..400 {
            let q = [rng.random_range(-3.0..3.0)];
            let exact = world.exact.is_valid(&q);
            contacts += usize::from(!exact);
            missed += usize::from(!exact && approximate.is_valid(&q));
            flagged += usize::from(!approximate.is_valid(&q));
            assert_eq!(first.is_valid(&q), approximate.is_valid(&q));
        }
    }
    assert!(contacts > 100, "{contacts} contacts");
    assert!(
        flagged > contacts / 2,
        "{flagged} flagged, {contacts} contacts"
    );
    // Random probes mostly meet the cubes deep. A 2 mm probe at the point of the cubes'
    // surface farthest from the shrunk spheres (the same model the world builds; at q = 0
    // the link frame is the base frame) is a contact they miss.
    let cover = SphereOptions {
        max_overshoot_m: APPROXIMATE_COVER_M,
        mesh_overshoot_m: APPROXIMATE_COVER_M,
        ..SphereOptions::default()
    };
    let model = SphereModel::from_robot(&robot, &cover)
        .unwrap()
        .shrunk(APPROXIMATE_SHRINK_M)
        .unwrap();
    let spheres = &model.links[robot.link_index("arm").unwrap()].spheres;
    let gap = |p: [f64; 3]| {
        spheres
            .iter()
            .map(|s| {
                let d = (0..3).map(|k| (p[k] - s.center[k]).powi(2)).sum::<f64>();
                (d.sqrt() - s.radius).max(0.0)
            })
            .fold(f64::INFINITY, f64::min)
    };
    let (mut far, mut widest) = ([0.0; 3], 0.0);
    for _ in 0..20_000 {
        let p = cube_surface_point(&mut rng, 1.0);
        if gap(p) > widest {
            (far, widest) = (p, gap(p));
        }
    }
    assert!(
        widest > 0.004 && widest <= APPROXIMATE_SHRINK_M + 1e-9,
        "{widest} m at {far:?}"
    );
    let graze = scene(vec![probe("graze", far, 0.001)]);
    let world = World::new(&robot, &chain, &graze, Some(AllowedCollisionMatrix::new())).unwrap();
    assert!(!world.exact.is_valid(&[0.0]));
    assert!(!world.fast.is_valid(&[0.0]));
    missed += usize::from(world.approximate_checker().unwrap().is_valid(&[0.0]));
    assert!(
        missed > 0,
        "the approximate model missed none of the contacts"
    );
}

/// A robot whose fixed `base` carries the two-cube mesh at the origin (cubes at x = -0.3 and
/// 0.3, z = -0.1..0.1) and whose `arm` (a 4 cm cube 0.3 m out along x, on a joint turning
/// about z at 0.15 m height) circles over both cubes and the gaps between them.
fn fixed_mesh_robot(dir: &std::path::Path) -> Robot {
    std::fs::write(dir.join("two.stl"), two_cubes().to_stl_binary()).unwrap();
    let urdf = r#"<robot name="f">
      <link name="base"><collision><geometry><mesh filename="two.stl"/></geometry></collision></link>
      <link name="arm"><collision><origin xyz="0.3 0 0"/>
        <geometry><box size="0.04 0.04 0.04"/></geometry></collision></link>
      <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
        <origin xyz="0 0 0.15"/>
        <axis xyz="0 0 1"/><limit lower="-3.2" upper="3.2" effort="1" velocity="1"/></joint>
    </robot>"#;
    let path = dir.join("f.urdf");
    std::fs::write(&path, urdf).unwrap();
    Robot::from_urdf_file(&path, &Default::default()).unwrap()
}

/// The world of `robot` with no scene objects and no allowed pairs.
fn empty_world(robot: &Robot, chain: &KinematicChain) -> World {
    World::new(
        robot,
        chain,
        &scene(vec![]),
        Some(AllowedCollisionMatrix::new()),
    )
    .unwrap()
}

#[test]
fn a_fixed_mesh_link_is_an_obstacle_the_fast_checker_never_misses() {
    let dir = tempfile::tempdir().unwrap();
    let robot = fixed_mesh_robot(dir.path());
    let group = chain(&robot);
    // The arm's cube (x = 0.28..0.32 at q = 0, z = 0.13..0.17) sits 3 cm over the cube at
    // x = 0.3 (top face z = 0.1): free. A quarter turn puts it over nothing (x = 0, y = 0.3).
    let world = empty_world(&robot, &group);
    assert!(world.exact.is_valid(&[0.0]));
    assert!(world.fast.is_valid(&[std::f64::consts::FRAC_PI_2]));
    // Lowered to z = 0.05, the circle cuts through both cubes: the fast checker (the base's
    // spheres as obstacles) flags every configuration the exact one does, and names the base.
    let low = std::fs::read_to_string(dir.path().join("f.urdf"))
        .unwrap()
        .replace(r#"<origin xyz="0 0 0.15"/>"#, r#"<origin xyz="0 0 0.05"/>"#);
    std::fs::write(dir.path().join("low.urdf"), low).unwrap();
    let robot = Robot::from_urdf_file(dir.path().join("low.urdf"), &Default::default()).unwrap();
    let group = chain(&robot);
    let world = empty_world(&robot, &group);
    let (mut contacts, mut free_both) = (0, 0);
    let confirmed = world.validator(true);
    for i in 0..=640 {
        let q = [-3.2 + 0.01 * f64::from(i)];
        let exact = world.exact.is_valid(&q);
        let fast = world.fast.is_valid(&q);
        if !exact {
            contacts += 1;
            assert!(!fast, "q = {q:?}");
            let c = world.fast.collisions(&q).unwrap();
            assert!(c.iter().any(|c| c.other == "base"), "{c:?}");
        }
        free_both += usize::from(exact && fast);
        assert_eq!(confirmed.is_valid(&q), exact, "q = {q:?}");
    }
    // The arm crosses each cube twice per turn and the gaps between.
    assert!(
        contacts > 50 && free_both > 50,
        "{contacts} contacts, {free_both} free"
    );
}

/// A robot whose `torso` (the two-cube mesh) rises on a prismatic joint and carries a
/// revolute `arm` (a 4 cm cube 0.3 m out, at the cubes' height): the torso faces the arm as a
/// rigid group of an earlier variable, a distance field in the torso's moving frame.
#[test]
fn a_mesh_link_of_an_earlier_joint_is_a_field_in_its_moving_frame() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("two.stl"), two_cubes().to_stl_binary()).unwrap();
    let urdf = r#"<robot name="t">
      <link name="base"/>
      <link name="torso"><collision><geometry><mesh filename="two.stl"/></geometry></collision></link>
      <link name="arm"><collision><origin xyz="0.3 0 0"/>
        <geometry><box size="0.04 0.04 0.04"/></geometry></collision></link>
      <joint name="lift" type="prismatic"><parent link="base"/><child link="torso"/>
        <axis xyz="0 0 1"/><limit lower="0" upper="0.4" effort="1" velocity="1"/></joint>
      <joint name="turn" type="revolute"><parent link="torso"/><child link="arm"/>
        <origin xyz="0 0 0.09"/>
        <axis xyz="0 0 1"/><limit lower="-3.2" upper="3.2" effort="1" velocity="1"/></joint>
    </robot>"#;
    std::fs::write(dir.path().join("t.urdf"), urdf).unwrap();
    let robot = Robot::from_urdf_file(dir.path().join("t.urdf"), &Default::default()).unwrap();
    let chain = chain(&robot);
    let world = empty_world(&robot, &chain);
    let confirmed = world.validator(true);
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (mut contacts, mut free_both) = (0, 0);
    let mut qs = Vec::new();
    for _ in 0..2000 {
        let q = [rng.random_range(0.0..0.4), rng.random_range(-3.2..3.2)];
        let (exact, fast) = (world.exact.is_valid(&q), world.fast.is_valid(&q));
        if !exact {
            contacts += 1;
            assert!(!fast, "q = {q:?}");
            let c = world.fast.collisions(&q).unwrap();
            assert!(
                c.iter().any(|c| c.link == "arm" && c.other == "torso"),
                "{c:?}"
            );
        }
        free_both += usize::from(exact && fast);
        assert_eq!(confirmed.is_valid(&q), exact, "q = {q:?}");
        qs.extend(q);
    }
    // The arm rides with the torso: its cube (z = 0.07..0.11 in the torso's frame) cuts a
    // cube's top face (z = 0.1) wherever it passes over a cube, whatever the lift, and is
    // free over the gaps. A field looked up in the base frame instead of the torso's would
    // be off by the lift and miss contacts.
    assert!(
        contacts > 50 && free_both > 1000,
        "{contacts} contacts, {free_both} free"
    );
    // Every kernel gives the same answers as one configuration at a time.
    let single: Vec<bool> = qs.chunks(2).map(|q| world.fast.is_valid(q)).collect();
    for kernel in arcade_plan::collision::fast::Kernel::available() {
        let mut out = vec![false; single.len()];
        world.fast.check_batch_with(kernel, &qs, &mut out).unwrap();
        assert_eq!(out, single, "{kernel:?}");
    }
}
