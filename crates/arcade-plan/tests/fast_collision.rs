//! The fast sphere checker against an independent exact check (parry3d on
//! the URDF primitives, written here), kernel agreement, raked motions, and
//! the conservativeness report. Run with `--nocapture` to see the numbers.

#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use std::collections::{HashMap, HashSet};

use arcade_core::fetch::{fetch, fetch_group};
use arcade_core::robot::Geometry;
use arcade_core::scene::{Scene, SceneObject, SceneShape};
use arcade_core::transform::Transform;
use arcade_core::{KinematicChain, Robot};
use arcade_plan::StateValidator;
use arcade_plan::collision::fast::{FastChecker, FastError, FastOptions, Kernel};
use arcade_plan::collision::spheres::{SphereModel, SphereOptions};
use nalgebra::{Rotation3, Vector3};
use parry3d_f64::math::{Mat3, Pose, Rotation, Vector};
use parry3d_f64::query::intersection_test;
use parry3d_f64::shape::{Ball, Cuboid, Cylinder, Shape};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn chain(robot: &Robot, group: &str) -> KinematicChain {
    let spec = fetch_group(group, "gripper_link").expect("group");
    let mut held = HashMap::new();
    if group == "arm" {
        held.insert("torso_lift_joint".to_owned(), 0.2);
    }
    KinematicChain::new(robot, &spec, &held).expect("chain")
}

fn to_pose(t: &Transform) -> Pose {
    let r = &t.rot;
    let m = Mat3::from_cols_array(&[
        r[(0, 0)],
        r[(1, 0)],
        r[(2, 0)],
        r[(0, 1)],
        r[(1, 1)],
        r[(2, 1)],
        r[(0, 2)],
        r[(1, 2)],
        r[(2, 2)],
    ]);
    Pose::from_parts(
        Vector::new(t.trans.x, t.trans.y, t.trans.z),
        Rotation::from_mat3(&m).normalize(),
    )
}

/// A parry shape and `frame_from_shape` (cylinders turned from parry's y to URDF's z).
fn parry_shape(g: &Geometry, origin: &Transform) -> (Box<dyn Shape>, Transform) {
    let y_to_z = Transform {
        rot: *Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2).matrix(),
        trans: Vector3::zeros(),
    };
    match *g {
        Geometry::Box { size } => (
            Box::new(Cuboid::new(Vector::new(
                size[0] / 2.0,
                size[1] / 2.0,
                size[2] / 2.0,
            ))),
            *origin,
        ),
        Geometry::Cylinder { radius, length } => (
            Box::new(Cylinder::new(length / 2.0, radius)),
            origin.mul(&y_to_z),
        ),
        Geometry::Sphere { radius } => (Box::new(Ball::new(radius)), *origin),
        _ => panic!("the embedded Fetch has primitives only"),
    }
}

struct Exact {
    /// Per link: its shapes in the link frame.
    links: Vec<Vec<(Box<dyn Shape>, Transform)>>,
    objects: Vec<(String, Box<dyn Shape>, Transform)>,
    names: Vec<String>,
}

impl Exact {
    fn new(robot: &Robot, scene: &Scene) -> Self {
        let links = robot
            .links
            .iter()
            .map(|l| {
                l.collision
                    .iter()
                    .map(|s| parry_shape(&s.geometry, &s.origin))
                    .collect()
            })
            .collect();
        let objects = scene
            .objects
            .iter()
            .map(|o| {
                let [w, x, y, z] = o.orientation_wxyz;
                let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    w, x, y, z,
                ))
                .to_rotation_matrix()
                .into_inner();
                let pose = Transform {
                    rot,
                    trans: Vector3::from(o.position),
                };
                let g = match o.shape {
                    SceneShape::Box { size } => Geometry::Box { size },
                    SceneShape::Cylinder { radius, length } => {
                        Geometry::Cylinder { radius, length }
                    }
                    SceneShape::Sphere { radius } => Geometry::Sphere { radius },
                    _ => panic!("primitives only"),
                };
                let (s, t) = parry_shape(&g, &pose);
                (o.name.clone(), s, t)
            })
            .collect();
        Self {
            links,
            objects,
            names: robot.links.iter().map(|l| l.name.clone()).collect(),
        }
    }

    /// Colliding (link, other) pairs at link poses `poses`, skipping `allowed`.
    fn contacts(
        &self,
        poses: &[Transform],
        allowed: &HashSet<(String, String)>,
    ) -> Vec<(String, String)> {
        let ok = |a: &str, b: &str| {
            allowed.contains(&(a.to_owned(), b.to_owned()))
                || allowed.contains(&(b.to_owned(), a.to_owned()))
        };
        let mut out = Vec::new();
        for (i, shapes) in self.links.iter().enumerate() {
            for (name, os, ot) in &self.objects {
                if ok(&self.names[i], name) {
                    continue;
                }
                if shapes.iter().any(|(s, t)| {
                    intersection_test(
                        &to_pose(&poses[i].mul(t)),
                        s.as_ref(),
                        &to_pose(ot),
                        os.as_ref(),
                    )
                    .is_ok_and(|r| r.intersecting)
                }) {
                    out.push((self.names[i].clone(), name.clone()));
                }
            }
            for j in 0..i {
                if ok(&self.names[i], &self.names[j]) {
                    continue;
                }
                let touch = shapes.iter().any(|(s, t)| {
                    self.links[j].iter().any(|(s2, t2)| {
                        intersection_test(
                            &to_pose(&poses[i].mul(t)),
                            s.as_ref(),
                            &to_pose(&poses[j].mul(t2)),
                            s2.as_ref(),
                        )
                        .is_ok_and(|r| r.intersecting)
                    })
                });
                if touch {
                    out.push((self.names[i].clone(), self.names[j].clone()));
                }
            }
        }
        out
    }
}

fn poses(robot: &Robot, chain: &KinematicChain, q: &[f64]) -> Vec<Transform> {
    let mut full = vec![0.0; robot.joints.len()];
    let mut out = vec![Transform::IDENTITY; robot.links.len()];
    chain
        .link_poses(robot, q, &mut full, &mut out)
        .expect("poses");
    out
}

fn boxed(name: &str, pos: [f64; 3], size: [f64; 3], quat: [f64; 4]) -> SceneObject {
    SceneObject {
        name: name.to_owned(),
        shape: SceneShape::Box { size },
        position: pos,
        orientation_wxyz: quat,
        task_object: false,
    }
}

fn table_scene() -> Scene {
    Scene {
        name: "table".into(),
        frame: "base_link".into(),
        objects: vec![
            boxed(
                "table",
                [0.85, 0.0, 0.35],
                [0.6, 1.2, 0.7],
                [1.0, 0.0, 0.0, 0.0],
            ),
            boxed(
                "box_a",
                [0.75, 0.25, 0.78],
                [0.1, 0.1, 0.16],
                [1.0, 0.0, 0.0, 0.0],
            ),
            boxed(
                "box_b",
                [0.9, -0.3, 0.75],
                [0.08, 0.2, 0.1],
                [0.92, 0.0, 0.0, 0.39],
            ),
            SceneObject {
                name: "can".into(),
                shape: SceneShape::Cylinder {
                    radius: 0.04,
                    length: 0.12,
                },
                position: [0.7, -0.05, 0.76],
                orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
                task_object: true,
            },
            SceneObject {
                name: "ball".into(),
                shape: SceneShape::Sphere { radius: 0.05 },
                position: [0.8, 0.5, 0.75],
                orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
                task_object: false,
            },
        ],
        ..Scene::default()
    }
}

/// Random boxes in front of the robot, clear of its fixed body.
fn random_scene(rng: &mut ChaCha8Rng, n: usize) -> Scene {
    let mut objects = Vec::new();
    for i in 0..n {
        let q = nalgebra::UnitQuaternion::from_euler_angles(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
        );
        objects.push(boxed(
            &format!("box{i}"),
            [
                rng.random_range(0.45..1.05),
                rng.random_range(-0.7..0.7),
                rng.random_range(0.3..1.4),
            ],
            [
                rng.random_range(0.03..0.35),
                rng.random_range(0.03..0.35),
                rng.random_range(0.03..0.35),
            ],
            [q.w, q.i, q.j, q.k],
        ));
    }
    Scene {
        name: "random".into(),
        frame: "base_link".into(),
        objects,
        ..Scene::default()
    }
}

/// Adjacent links, plus pairs the exact check or the sphere model finds in
/// contact at the mid configuration of either group (MoveIt's "adjacent" and
/// "default" reasons). Both checkers use the same list.
fn acm(robot: &Robot, model: &SphereModel) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = robot
        .joints
        .iter()
        .map(|j| {
            (
                robot.links[j.parent].name.clone(),
                robot.links[j.child].name.clone(),
            )
        })
        .collect();
    let exact = Exact::new(robot, &Scene::default());
    for group in ["arm", "arm_with_torso"] {
        let c = chain(robot, group);
        let mid = c.mid_configuration();
        out.extend(exact.contacts(&poses(robot, &c, &mid), &HashSet::new()));
        let fast = FastChecker::new(
            robot,
            &c,
            model,
            &Scene::default(),
            &out,
            &FastOptions::default(),
        )
        .expect("fast");
        out.extend(
            fast.collisions(&mid)
                .expect("collisions")
                .into_iter()
                .map(|c| (c.link, c.other)),
        );
    }
    out
}

#[test]
fn sphere_model_covers_fetch_and_reports_overshoot() {
    let robot = fetch().expect("fetch");
    let options = SphereOptions::default();
    let model = SphereModel::from_robot(&robot, &options).expect("model");
    println!(
        "sphere model of the embedded Fetch at max overshoot {} m: {} spheres",
        options.max_overshoot_m,
        model.sphere_count()
    );
    println!("link                    spheres  geometry_l  union_l  ratio  overshoot_bound_mm");
    let (mut g, mut u) = (0.0, 0.0);
    for c in model.coverage(&robot, 200_000, 7) {
        println!(
            "{:<24}{:>7}{:>12.2}{:>9.2}{:>7.2}{:>12.1}",
            c.link,
            c.spheres,
            c.geometry_volume_m3 * 1e3,
            c.union_volume_m3 * 1e3,
            c.union_volume_m3 / c.geometry_volume_m3.max(1e-12),
            c.overshoot_bound_m * 1e3
        );
        assert_eq!(c.uncovered_fraction, 0.0, "{} not covered", c.link);
        assert!(c.overshoot_bound_m <= options.max_overshoot_m + 1e-12);
        g += c.geometry_volume_m3;
        u += c.union_volume_m3;
    }
    println!(
        "all links: geometry {:.1} l, sphere union {:.1} l ({:.2}x)",
        g * 1e3,
        u * 1e3,
        u / g
    );
}

/// The approximate model (a coarser cover, every sphere shrunk): inside the
/// cover it came from, and within the shrink of every point of the
/// geometry (sampled on the surfaces, where it is farthest in), with far
/// fewer spheres than the planning model.
#[test]
fn a_shrunk_cover_lies_inside_the_cover_and_near_every_point_of_the_geometry() {
    let robot = fetch().expect("fetch");
    let planning = SphereModel::from_robot(&robot, &SphereOptions::default()).expect("model");
    let coarse = SphereOptions {
        max_overshoot_m: 0.02,
        mesh_overshoot_m: 0.02,
        ..SphereOptions::default()
    };
    let cover = SphereModel::from_robot(&robot, &coarse).expect("cover");
    let shrink = 0.01;
    let shrunk = cover.shrunk(shrink).expect("shrunk");
    println!(
        "spheres: planning model {}, 2 cm cover {}, shrunk {}",
        planning.sphere_count(),
        cover.sphere_count(),
        shrunk.sphere_count()
    );
    // The embedded Fetch is primitives, whose planning cover already has 2 cm of
    // overshoot: the same spheres, shrunk (a mesh robot's are fewer, `mesh_world.rs`).
    assert_eq!(shrunk.sphere_count(), cover.sphere_count());
    assert!(cover.sphere_count() <= planning.sphere_count());
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut widest_gap = 0.0f64;
    for ((link, c), s) in robot.links.iter().zip(&cover.links).zip(&shrunk.links) {
        for (a, b) in c.spheres.iter().zip(&s.spheres) {
            assert_eq!(a.center, b.center);
            assert!(b.radius > 0.0 && b.radius <= a.radius, "{}", link.name);
            assert!(b.radius <= (a.radius - shrink).max(1e-3) + 1e-12);
        }
        if let (Some(cb), Some(sb)) = (&c.bound, &s.bound) {
            assert!(sb.radius <= cb.radius + 1e-9, "{}", link.name);
        }
        for shape in &link.collision {
            for _ in 0..400 {
                let p = shape
                    .origin
                    .transform_point(&surface_point(&shape.geometry, &mut rng));
                let gap = s
                    .spheres
                    .iter()
                    .map(|x| {
                        let d = (Vector3::from(x.center) - p).norm();
                        (d - x.radius).max(0.0)
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(gap <= shrink + 1e-9, "{}: {p:?} is {gap} m away", link.name);
                widest_gap = widest_gap.max(gap);
            }
        }
    }
    println!("largest distance of a surface point from the shrunk model: {widest_gap:.4} m");
    // The shrink misses some contact: not conservative.
    assert!(widest_gap > 0.0);
    assert!(cover.shrunk(-0.01).is_err() && cover.shrunk(f64::NAN).is_err());
}

/// Whenever the exact check finds a collision, the fast checker does too;
/// prints the false-positive rate.
#[test]
fn fast_checker_is_conservative_on_random_scenes() {
    let robot = fetch().expect("fetch");
    let model = SphereModel::from_robot(&robot, &SphereOptions::default()).expect("model");
    let allowed = acm(&robot, &model);
    let allowed_set: HashSet<(String, String)> = allowed.iter().cloned().collect();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for group in ["arm", "arm_with_torso"] {
        let c = chain(&robot, group);
        let (mut n, mut exact_hits, mut fast_hits, mut false_pos) =
            (0usize, 0usize, 0usize, 0usize);
        let mut causes: HashMap<(String, String), usize> = HashMap::new();
        let mut false_pos_scene = 0usize;
        for scene_i in 0..6 {
            let scene = random_scene(&mut rng, 6);
            let exact = Exact::new(&robot, &scene);
            let fast = FastChecker::new(
                &robot,
                &c,
                &model,
                &scene,
                &allowed,
                &FastOptions::default(),
            )
            .expect("fast");
            assert!(
                fast.fixed_collisions().is_empty(),
                "scene {scene_i} touches the fixed body: {:?}",
                fast.fixed_collisions()
            );
            for _ in 0..400 {
                let q = common::random_q(&c, &mut rng);
                let contacts = exact.contacts(&poses(&robot, &c, &q), &allowed_set);
                let e = !contacts.is_empty();
                let f = !fast.is_valid(&q);
                n += 1;
                exact_hits += usize::from(e);
                fast_hits += usize::from(f);
                false_pos += usize::from(f && !e);
                if f && !e {
                    let xs = fast.collisions(&q).expect("collisions");
                    let scene_only = xs.iter().all(|x| x.other.starts_with("box"));
                    false_pos_scene += usize::from(scene_only);
                    for x in xs {
                        let other = if x.other.starts_with("box") {
                            "scene box".to_owned()
                        } else {
                            x.other
                        };
                        *causes.entry((x.link, other)).or_insert(0usize) += 1;
                    }
                }
                assert!(
                    !e || f,
                    "{group}: exact finds {contacts:?} at q = {q:?} but the fast checker says free"
                );
            }
        }
        println!(
            "{group}: {n} random configurations: exact collision {exact_hits}, fast collision {fast_hits}, \
             false positives {false_pos} ({:.1}% of the exact-free ones), misses 0",
            100.0 * false_pos as f64 / (n - exact_hits).max(1) as f64
        );
        println!(
            "  false positives from scene objects alone: {false_pos_scene} ({:.1}% of the exact-free ones); \
             the rest involve self-collision pairs",
            100.0 * false_pos_scene as f64 / (n - exact_hits).max(1) as f64
        );
        let mut causes: Vec<_> = causes.into_iter().collect();
        causes.sort_by_key(|c| std::cmp::Reverse(c.1));
        println!(
            "  most frequent contacts in false positives: {:?}",
            &causes[..causes.len().min(8)]
        );
    }
}

fn surface_point(g: &Geometry, rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let sign = |rng: &mut ChaCha8Rng| if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    match *g {
        Geometry::Box { size } => {
            let h = Vector3::new(size[0] / 2.0, size[1] / 2.0, size[2] / 2.0);
            let mut p = Vector3::new(
                rng.random_range(-h.x..=h.x),
                rng.random_range(-h.y..=h.y),
                rng.random_range(-h.z..=h.z),
            );
            // Push one, two or three coordinates to the faces (faces, edges, corners).
            let k = rng.random_range(1..=3);
            for _ in 0..k {
                let a = rng.random_range(0..3);
                p[a] = sign(rng) * h[a];
            }
            p
        }
        Geometry::Cylinder { radius, length } => {
            let th = rng.random_range(0.0..std::f64::consts::TAU);
            let z = rng.random_range(-length / 2.0..=length / 2.0);
            match rng.random_range(0..3) {
                0 => Vector3::new(radius * th.cos(), radius * th.sin(), z),
                1 => Vector3::new(
                    radius * th.cos(),
                    radius * th.sin(),
                    sign(rng) * length / 2.0,
                ),
                _ => {
                    let r = radius * rng.random_range(0.0f64..=1.0).sqrt();
                    Vector3::new(r * th.cos(), r * th.sin(), sign(rng) * length / 2.0)
                }
            }
        }
        Geometry::Sphere { radius } => {
            let v = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            v.normalize() * radius
        }
        _ => Vector3::zeros(),
    }
}

/// Points on the surface of the URDF geometry (faces, edges, corners, cap
/// rims), moved by FK: a 0.5 mm ball there must make the fast checker report
/// a collision, for every kernel.
#[test]
fn every_surface_point_is_covered_after_fk() {
    let robot = fetch().expect("fetch");
    let model = SphereModel::from_robot(&robot, &SphereOptions::default()).expect("model");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for group in ["arm", "arm_with_torso"] {
        let c = chain(&robot, group);
        // Links the group moves: their pose changes between two configurations.
        let p0 = poses(&robot, &c, &c.mid_configuration());
        let p1 = poses(&robot, &c, &common::random_q(&c, &mut rng));
        let moving: Vec<usize> = (0..robot.links.len())
            .filter(|&i| {
                !robot.links[i].collision.is_empty()
                    && (p0[i].trans - p1[i].trans).norm() + (p0[i].rot - p1[i].rot).norm() > 1e-9
            })
            .collect();
        assert!(moving.len() >= 9, "{group}: {moving:?}");
        for _ in 0..300 {
            let q = common::random_q(&c, &mut rng);
            let ps = poses(&robot, &c, &q);
            let li = moving[rng.random_range(0..moving.len())];
            let link = &robot.links[li];
            let shape = &link.collision[rng.random_range(0..link.collision.len())];
            let p = ps[li]
                .mul(&shape.origin)
                .transform_point(&surface_point(&shape.geometry, &mut rng));
            let scene = Scene {
                objects: vec![SceneObject {
                    name: "probe".into(),
                    shape: SceneShape::Sphere { radius: 5e-4 },
                    position: [p.x, p.y, p.z],
                    orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
                    task_object: false,
                }],
                ..Scene::default()
            };
            let fast = FastChecker::new(&robot, &c, &model, &scene, &[], &FastOptions::default())
                .expect("fast");
            let contacts = fast.collisions(&q).expect("collisions");
            assert!(
                contacts
                    .iter()
                    .any(|x| x.link == link.name && x.other == "probe"),
                "{group}: probe on {} at {p:?} missed; q = {q:?}",
                link.name
            );
            assert!(!fast.is_valid(&q));
            for k in Kernel::available() {
                let mut out = [true];
                fast.check_batch_with(k, &q, &mut out).expect("batch");
                assert!(!out[0], "{k:?} misses the probe");
            }
        }
    }
}

/// Every kernel gives the scalar answer, configuration by configuration.
#[test]
fn all_kernels_agree_with_scalar() {
    let robot = fetch().expect("fetch");
    let model = SphereModel::from_robot(&robot, &SphereOptions::default()).expect("model");
    let allowed = acm(&robot, &model);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for group in ["arm", "arm_with_torso"] {
        let c = chain(&robot, group);
        let mut scene = table_scene();
        scene.objects.extend(random_scene(&mut rng, 4).objects);
        let fast = FastChecker::new(
            &robot,
            &c,
            &model,
            &scene,
            &allowed,
            &FastOptions::default(),
        )
        .expect("fast");
        let dof = c.dof();
        let n = 3001;
        let mut qs = Vec::with_capacity(n * dof);
        for i in 0..n {
            let mut q = common::random_q(&c, &mut rng);
            if i % 97 == 5 {
                q[i % dof] = f64::NAN;
            }
            if i % 101 == 7 {
                q[0] = f64::INFINITY;
            }
            if i % 3 == 0 {
                // Continuous joints far from zero.
                q[dof - 1] += 12.0 * std::f64::consts::PI;
            }
            qs.extend(q);
        }
        let scalar: Vec<bool> = qs.chunks(dof).map(|q| fast.is_valid(q)).collect();
        let valid = scalar.iter().filter(|&&v| v).count();
        println!(
            "{group}: {valid} of {n} valid; kernels {:?}",
            Kernel::available()
        );
        assert!(valid > n / 10 && valid < n * 9 / 10, "{valid}");
        for k in Kernel::available() {
            let mut out = vec![false; n];
            fast.check_batch_with(k, &qs, &mut out).expect("batch");
            assert_eq!(out, scalar, "{k:?}");
        }
        let mut out = vec![false; n];
        fast.check_batch(&qs, &mut out).expect("batch");
        assert_eq!(out, scalar);
    }
}

/// A raked motion is valid exactly when every point at the resolution is.
#[test]
fn raked_motion_matches_pointwise_checks() {
    let robot = fetch().expect("fetch");
    let model = SphereModel::from_robot(&robot, &SphereOptions::default()).expect("model");
    let allowed = acm(&robot, &model);
    let c = chain(&robot, "arm");
    let fast = FastChecker::new(
        &robot,
        &c,
        &model,
        &table_scene(),
        &allowed,
        &FastOptions::default(),
    )
    .expect("fast");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let res = fast.resolution_rad();
    let mut valid_edges = 0;
    for i in 0..300 {
        let a = common::random_q(&c, &mut rng);
        let mut b = common::random_q(&c, &mut rng);
        if i % 2 == 0 {
            // Short edges, mostly free.
            for (x, y) in b.iter_mut().zip(&a) {
                *x = y + (*x - y) * 0.1;
            }
        }
        let steps = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (y - x).abs())
            .fold(0.0f64, f64::max)
            / res;
        let steps = (steps.ceil() as usize).max(1);
        let pointwise = (0..=steps).all(|k| {
            let t = k as f64 / steps as f64;
            let q: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x + (y - x) * t).collect();
            fast.is_valid(&q)
        });
        assert_eq!(fast.is_motion_valid(&a, &b), pointwise, "edge {i}");
        valid_edges += usize::from(pointwise);
    }
    assert!(valid_edges > 10, "{valid_edges}");
}

#[test]
fn bad_input_is_invalid_not_a_panic() {
    let robot = fetch().expect("fetch");
    let model = SphereModel::from_robot(&robot, &SphereOptions::default()).expect("model");
    let c = chain(&robot, "arm");
    let fast = FastChecker::new(
        &robot,
        &c,
        &model,
        &table_scene(),
        &[],
        &FastOptions::default(),
    )
    .expect("fast");
    let q = c.mid_configuration();
    let mut nan = q.clone();
    nan[2] = f64::NAN;
    assert!(!fast.is_valid(&nan));
    assert!(!fast.is_valid(&q[..3]));
    assert!(!fast.is_motion_valid(&q, &nan));
    assert!(!fast.is_motion_valid(&q, &q[..3]));
    let mut huge = q.clone();
    huge[0] = 1e300;
    assert!(!fast.is_valid(&huge));
    let mut out = vec![true; 2];
    assert!(matches!(
        fast.check_batch(&q, &mut out),
        Err(FastError::DimensionMismatch { .. })
    ));
    // A scene in another frame, a bad quaternion, a bad option.
    let mut scene = table_scene();
    scene.frame = "odom".into();
    assert!(FastChecker::new(&robot, &c, &model, &scene, &[], &FastOptions::default()).is_err());
    let mut scene = table_scene();
    scene.objects[0].orientation_wxyz = [0.0; 4];
    assert!(FastChecker::new(&robot, &c, &model, &scene, &[], &FastOptions::default()).is_err());
    let opts = FastOptions {
        resolution_rad: 0.0,
        ..FastOptions::default()
    };
    assert!(FastChecker::new(&robot, &c, &model, &table_scene(), &[], &opts).is_err());
}

#[test]
fn a_scene_touching_the_base_invalidates_everything_unless_allowed() {
    let robot = fetch().expect("fetch");
    let model = SphereModel::from_robot(&robot, &SphereOptions::default()).expect("model");
    let c = chain(&robot, "arm");
    let scene = Scene {
        objects: vec![boxed(
            "floor",
            [0.0, 0.0, -0.05],
            [4.0, 4.0, 0.1],
            [1.0, 0.0, 0.0, 0.0],
        )],
        ..Scene::default()
    };
    let fast =
        FastChecker::new(&robot, &c, &model, &scene, &[], &FastOptions::default()).expect("fast");
    assert!(!fast.fixed_collisions().is_empty());
    assert!(!fast.is_valid(&c.mid_configuration()));
    let allowed: Vec<(String, String)> = ["base_link", "r_wheel_link", "l_wheel_link"]
        .iter()
        .map(|l| ((*l).to_owned(), "floor".to_owned()))
        .collect();
    let all_allowed = acm(&robot, &model)
        .into_iter()
        .chain(allowed)
        .collect::<Vec<_>>();
    let fast = FastChecker::new(
        &robot,
        &c,
        &model,
        &scene,
        &all_allowed,
        &FastOptions::default(),
    )
    .expect("fast");
    assert!(
        fast.fixed_collisions().is_empty(),
        "{:?}",
        fast.fixed_collisions()
    );
    assert!(fast.is_valid(&c.mid_configuration()));
}

/// The clearance tables (links near the torso look up where they are clear
/// of it) only drop false alarms: with them the fast checker flags a subset
/// of what it flags without them, still every collision the independent
/// exact check finds, and fewer configurations, on random configurations
/// and on ones with the arm swung in by the body.
#[test]
fn clearance_tables_only_drop_false_alarms() {
    let robot = fetch().expect("fetch");
    let model = SphereModel::from_robot(&robot, &SphereOptions::default()).expect("model");
    let allowed = acm(&robot, &model);
    let allowed_set: HashSet<(String, String)> = allowed.iter().cloned().collect();
    let scene = Scene::default();
    let exact = Exact::new(&robot, &scene);
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    for group in ["arm", "arm_with_torso"] {
        let c = chain(&robot, group);
        let build = |clear_tables| {
            let options = FastOptions {
                clear_tables,
                ..FastOptions::default()
            };
            FastChecker::new(&robot, &c, &model, &scene, &allowed, &options).expect("fast")
        };
        let (with, without) = (build(true), build(false));
        let names: Vec<&str> = c.joints().iter().map(|j| j.name.as_str()).collect();
        let (mut dropped, mut hits, mut n) = (0usize, 0usize, 0usize);
        for i in 0..6000 {
            let mut q = common::random_q(&c, &mut rng);
            if i % 2 == 0 {
                // The upper arm swung in by the torso.
                for (k, name) in names.iter().enumerate() {
                    if *name == "shoulder_pan_joint" {
                        q[k] = rng.random_range(1.2..1.6) * if rng.random() { 1.0 } else { -1.0 };
                    }
                }
            }
            let e = !exact
                .contacts(&poses(&robot, &c, &q), &allowed_set)
                .is_empty();
            let (f, g) = (!with.is_valid(&q), !without.is_valid(&q));
            assert!(
                !e || f,
                "{group}: exact contact at {q:?}, free with the tables"
            );
            assert!(!f || g, "{group}: flagged with the tables only at {q:?}");
            dropped += usize::from(g && !f);
            hits += usize::from(e);
            n += 1;
        }
        println!(
            "{group}: {n} configurations, {hits} in contact, {dropped} false alarms dropped by the tables"
        );
        assert!(hits > 0, "{group}: the sample must reach contacts");
        if group == "arm_with_torso" {
            // The embedded Fetch's torso is a moving group there: a field, and a table.
            assert!(dropped > 0, "{group}: the tables drop no false alarm");
        }
    }
}
