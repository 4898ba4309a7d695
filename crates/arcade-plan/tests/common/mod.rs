//! Fixtures shared by the integration tests of arcade-plan (each test binary uses some of them)
//! and by the `hull` benchmark.

#![allow(dead_code)]

use arcade_core::KinematicChain;
use arcade_core::scene::TriangleMesh;
use parry3d_f64::math::{Pose, Rotation, Vector};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A uniformly random configuration within the joint limits (unbounded joints in `[-pi, pi]`).
pub fn random_q(chain: &KinematicChain, rng: &mut ChaCha8Rng) -> Vec<f64> {
    chain
        .joints()
        .iter()
        .map(|j| {
            let (lo, hi) = if j.limits.is_bounded() {
                (j.limits.lower, j.limits.upper)
            } else {
                (-std::f64::consts::PI, std::f64::consts::PI)
            };
            rng.random_range(lo..=hi)
        })
        .collect()
}

/// An axis-aligned cube of side `s` centred at `c`: 8 vertices and 12 outward triangles, whose
/// indices start at `first` (to append it to another mesh).
pub fn cube_at(c: [f64; 3], s: f64, first: u32) -> TriangleMesh {
    let h = s / 2.0;
    let v = |i: u32| {
        [
            c[0] + if i & 1 == 0 { -h } else { h },
            c[1] + if i & 2 == 0 { -h } else { h },
            c[2] + if i & 4 == 0 { -h } else { h },
        ]
    };
    let t: [[u32; 3]; 12] = [
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    TriangleMesh {
        vertices: (0..8).map(v).collect(),
        triangles: t.iter().map(|t| t.map(|i| i + first)).collect(),
    }
}

/// `n` points on a random noisy ellipsoid (half-axes 3 to 20 cm): a convex blob whose hull has
/// hundreds of vertices when `n` is in the thousands, like a robot link's collision mesh.
pub fn blob(rng: &mut ChaCha8Rng, n: usize) -> Vec<Vector> {
    let axes = Vector::new(
        rng.random_range(0.03..0.2),
        rng.random_range(0.03..0.2),
        rng.random_range(0.03..0.2),
    );
    (0..n)
        .map(|_| random_direction(rng) * axes * rng.random_range(0.9..1.0))
        .collect()
}

/// A random unit vector (not uniform on the sphere; any direction can come up).
pub fn random_direction(rng: &mut ChaCha8Rng) -> Vector {
    Vector::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    )
    .normalize_or(Vector::X)
}

/// A random pose: translation in `[-spread, spread]^3`, rotation by up to 3 rad about a random axis.
pub fn random_pose(rng: &mut ChaCha8Rng, spread: f64) -> Pose {
    let t = Vector::new(
        rng.random_range(-spread..spread),
        rng.random_range(-spread..spread),
        rng.random_range(-spread..spread),
    );
    let axis = random_direction(rng);
    Pose::from_parts(
        t,
        Rotation::from_axis_angle(axis, rng.random_range(-3.0..3.0)),
    )
}
