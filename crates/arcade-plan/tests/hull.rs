//! `ClimbingHull` (the exact checker's hull of a convex mesh): its hill-climbing support queries
//! reach the farthest vertex, and its intersection answers are parry's `ConvexPolyhedron`'s, against
//! hulls, boxes and triangle meshes.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use arcade_plan::collision::hull::ClimbingHull;
use parry3d_f64::math::{Real, Vector};
use parry3d_f64::query::intersection_test;
use parry3d_f64::shape::{Shape, SupportMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn climbing_finds_the_farthest_vertex() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..20 {
        let hull = ClimbingHull::from_points(&common::blob(&mut rng, 800)).unwrap();
        assert!(
            !hull.scans(),
            "the climb should pass its own check on a blob"
        );
        let points = hull.polyhedron().points();
        for _ in 0..500 {
            let d = Vector::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let climbed = hull.local_support_point(d).dot(d);
            let best = points
                .iter()
                .map(|p| p.dot(d))
                .fold(Real::NEG_INFINITY, Real::max);
            assert!(climbed >= best - 1e-15, "{climbed} < {best}");
        }
    }
}

#[test]
fn intersection_answers_are_the_polyhedrons() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let shapes: Vec<ClimbingHull> = (0..6)
        .map(|_| ClimbingHull::from_points(&common::blob(&mut rng, 600)).unwrap())
        .collect();
    let cuboid = parry3d_f64::shape::Cuboid::new(Vector::new(0.1, 0.05, 0.2));
    let (mut hits, mut misses) = (0, 0);
    for k in 0..3000 {
        let a = &shapes[k % shapes.len()];
        let b = &shapes[(k / shapes.len()) % shapes.len()];
        let (pa, pb) = (
            common::random_pose(&mut rng, 0.25),
            common::random_pose(&mut rng, 0.25),
        );
        let ours = intersection_test(&pa, a, &pb, b).unwrap().intersecting;
        let parry = intersection_test(&pa, a.polyhedron(), &pb, b.polyhedron())
            .unwrap()
            .intersecting;
        assert_eq!(ours, parry, "hull pair {k}");
        let ours = intersection_test(&pa, a, &pb, &cuboid)
            .unwrap()
            .intersecting;
        let parry = intersection_test(&pa, a.polyhedron(), &pb, &cuboid)
            .unwrap()
            .intersecting;
        assert_eq!(ours, parry, "hull-box pair {k}");
        if ours { hits += 1 } else { misses += 1 }
    }
    assert!(hits > 300 && misses > 300, "{hits} hits, {misses} misses");
}

#[test]
fn boxes_are_tight_and_meshes_are_traversed() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let hull = ClimbingHull::from_points(&common::blob(&mut rng, 500)).unwrap();
    for _ in 0..200 {
        let p = common::random_pose(&mut rng, 1.0);
        assert_eq!(hull.compute_aabb(&p), hull.polyhedron().compute_aabb(&p));
    }
    // A triangle surface (a flat grid of triangles) against the hull.
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for i in 0..11u32 {
        for j in 0..11u32 {
            vertices.push(Vector::new(
                i as f64 * 0.05 - 0.25,
                j as f64 * 0.05 - 0.25,
                0.0,
            ));
            if i < 10 && j < 10 {
                let v = i * 11 + j;
                triangles.push([v, v + 11, v + 1]);
                triangles.push([v + 1, v + 11, v + 12]);
            }
        }
    }
    let surface = parry3d_f64::shape::TriMesh::new(vertices, triangles).unwrap();
    let (mut hits, mut misses) = (0, 0);
    for _ in 0..1000 {
        let (pa, pb) = (
            common::random_pose(&mut rng, 0.3),
            common::random_pose(&mut rng, 0.05),
        );
        let ours = intersection_test(&pa, &hull, &pb, &surface)
            .unwrap()
            .intersecting;
        let parry = intersection_test(&pa, hull.polyhedron(), &pb, &surface)
            .unwrap()
            .intersecting;
        assert_eq!(ours, parry);
        if ours { hits += 1 } else { misses += 1 }
    }
    assert!(hits > 100 && misses > 100, "{hits} hits, {misses} misses");
}

#[test]
fn degenerate_input_is_refused() {
    let flat: Vec<Vector> = (0..20)
        .map(|i| Vector::new(i as f64 * 0.1, (i * i) as f64 * 0.01, 0.0))
        .collect();
    assert!(ClimbingHull::from_points(&flat).is_none());
    assert!(ClimbingHull::from_points(&[Vector::new(f64::NAN, 0.0, 0.0); 5]).is_none());
    assert!(ClimbingHull::from_points(&[]).is_none());
}
