//! The exact checker's mesh hulls: [`ClimbingHull`] (hill-climbing support
//! queries) against parry3d's [`ConvexPolyhedron`] (a scan of every vertex),
//! on the same hulls and poses: support queries, hull-hull and hull-box
//! intersection tests.
//!
//! The hulls are random blobs (points on noisy ellipsoids a few centimetres
//! to 20 cm across) of about 500 vertices, the size of Fetch's arm-link
//! hulls (260 to 660 vertices); the poses put about half the pairs in
//! contact. `cargo bench -p arcade-plan --bench hull`; before criterion's
//! own output a table gives both and their ratio, measured side by side.

// criterion_group! generates an undocumented function.
#![allow(missing_docs)]

use std::hint::black_box;
use std::time::Instant;

#[path = "../tests/common/mod.rs"]
mod common;

use arcade_plan::collision::hull::ClimbingHull;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query::intersection_test;
use parry3d_f64::shape::{ConvexPolyhedron, Cuboid, Shape, SupportMap};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct Case {
    hulls: Vec<ClimbingHull>,
    poses: Vec<(Pose, Pose)>,
    dirs: Vec<Vector>,
}

fn case() -> Option<Case> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let hulls = (0..8)
        .map(|_| ClimbingHull::from_points(&common::blob(&mut rng, 3000)))
        .collect::<Option<Vec<_>>>()?;
    let poses = (0..1024)
        .map(|_| {
            (
                common::random_pose(&mut rng, 0.12),
                common::random_pose(&mut rng, 0.12),
            )
        })
        .collect();
    let dirs = (0..1024)
        .map(|_| common::random_direction(&mut rng))
        .collect();
    Some(Case { hulls, poses, dirs })
}

fn pairs<A: Shape>(c: &Case, shapes: &[A], other: &dyn Shape) -> usize {
    let mut hits = 0;
    for (k, (pa, pb)) in c.poses.iter().enumerate() {
        let a = &shapes[k % shapes.len()];
        let b = &shapes[(k / shapes.len()) % shapes.len()];
        hits += usize::from(intersection_test(pa, a, pb, b).is_ok_and(|h| h.intersecting));
        hits += usize::from(intersection_test(pa, a, pb, other).is_ok_and(|h| h.intersecting));
    }
    hits
}

fn bench(c: &mut Criterion) {
    let Some(case) = case() else { return };
    let parry: Vec<ConvexPolyhedron> = case.hulls.iter().map(|h| h.polyhedron().clone()).collect();
    let cuboid = Cuboid::new(Vector::new(0.05, 0.1, 0.02));
    let vertices: usize = case
        .hulls
        .iter()
        .map(|h| h.polyhedron().points().len())
        .sum();
    let contacts = pairs(&case, &case.hulls, &cuboid);
    assert_eq!(contacts, pairs(&case, &parry, &cuboid), "answers differ");

    // Side-by-side table (one run, same inputs).
    let time = |f: &dyn Fn() -> usize| {
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t = Instant::now();
            black_box(f());
            best = best.min(t.elapsed().as_secs_f64());
        }
        best
    };
    let support = |h: &dyn SupportMap| {
        case.dirs
            .iter()
            .map(|d| h.local_support_point(*d).x.to_bits() as usize & 1)
            .sum::<usize>()
    };
    let rows = [
        (
            "support query",
            case.dirs.len() * case.hulls.len(),
            time(&|| case.hulls.iter().map(|h| support(h)).sum()),
            time(&|| parry.iter().map(|h| support(h)).sum()),
        ),
        (
            "intersection tests (hull-hull + hull-box)",
            2 * case.poses.len(),
            time(&|| pairs(&case, &case.hulls, &cuboid)),
            time(&|| pairs(&case, &parry, &cuboid)),
        ),
    ];
    println!(
        "\nhulls: {} of {} vertices on average; {contacts} of {} pair tests in contact",
        case.hulls.len(),
        vertices / case.hulls.len(),
        2 * case.poses.len()
    );
    println!("| operation | ClimbingHull | parry ConvexPolyhedron | speed-up |");
    println!("|---|---|---|---|");
    for (name, n, ours, theirs) in rows {
        println!(
            "| {name} | {:.0} ns | {:.0} ns | {:.1}x |",
            ours / n as f64 * 1e9,
            theirs / n as f64 * 1e9,
            theirs / ours
        );
    }

    let mut g = c.benchmark_group("hull");
    g.throughput(Throughput::Elements(2 * case.poses.len() as u64));
    g.bench_function("climbing_intersections", |b| {
        b.iter(|| pairs(&case, &case.hulls, &cuboid))
    });
    g.bench_function("parry_intersections", |b| {
        b.iter(|| pairs(&case, &parry, &cuboid))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
