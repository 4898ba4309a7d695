//! Fixtures shared by the integration tests of arcade-plan (each test binary uses some of them).

#![allow(dead_code)]

use arcade_core::KinematicChain;
use arcade_core::scene::TriangleMesh;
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
