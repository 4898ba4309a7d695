//! Criterion benchmarks: FK (tip), FK (all links), Jacobian, IK.
#![allow(missing_docs, clippy::expect_used)]

use std::collections::HashMap;
use std::hint::black_box;

use arcade_core::fetch::fetch;
use arcade_core::group::load_group;
use arcade_core::ik::{IkOptions, IkSolver, IkTarget};
use arcade_core::{KinematicChain, Transform};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_qs(chain: &KinematicChain, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            chain
                .joints()
                .iter()
                .map(|j| {
                    if j.limits.is_bounded() {
                        rng.random_range(j.limits.lower..=j.limits.upper)
                    } else {
                        rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)
                    }
                })
                .collect()
        })
        .collect()
}

fn kinematics(c: &mut Criterion) {
    let robot = fetch().expect("embedded Fetch");
    let chain = load_group(&robot, "arm_with_torso", None, &HashMap::new()).expect("group");
    let qs = random_qs(&chain, 1024, 1);
    let mut i = 0;
    c.bench_function("fk_tip_fetch_arm_with_torso", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            black_box(chain.fk_unchecked(black_box(&qs[i])))
        })
    });
    let mut full = vec![0.0; robot.joints.len()];
    let mut poses = vec![Transform::IDENTITY; robot.links.len()];
    c.bench_function("fk_all_links_fetch", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            chain
                .link_poses(&robot, black_box(&qs[i]), &mut full, &mut poses)
                .expect("fk");
            black_box(poses[10])
        })
    });
    let mut scratch = vec![Transform::IDENTITY; chain.dof()];
    let mut jac = vec![[0.0; 6]; chain.dof()];
    c.bench_function("jacobian_fetch_arm_with_torso", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            black_box(chain.jacobian_into(black_box(&qs[i]), &mut scratch, &mut jac))
        })
    });
    let arm = load_group(&robot, "arm", None, &HashMap::new()).expect("group");
    let targets: Vec<Transform> = random_qs(&arm, 256, 2)
        .iter()
        .map(|q| arm.fk_unchecked(q))
        .collect();
    let mut solver = IkSolver::new(&arm);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let options = IkOptions::default();
    c.bench_function("ik_pose_fetch_arm_unseeded", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            black_box(
                solver
                    .solve(&IkTarget::Pose(targets[i]), None, &options, &mut rng)
                    .ok(),
            )
        })
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
