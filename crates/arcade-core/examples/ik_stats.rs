//! IK statistics on random reachable poses (FK of random configurations within limits).
//!
//! `cargo run --release -p arcade-core --example ik_stats -- [N] [URDF]`
//!
//! Prints success rate, median and p95 time per solve at 1 mm / 0.01 rad, for
//! the `arm` and `arm_with_torso` groups, from a neutral seed (no knowledge of
//! the answer) and from seeds near the answer (each joint within 0.1 rad).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;
use std::time::Instant;

use arcade_core::group::load_group;
use arcade_core::ik::{IkOptions, IkSolver, IkTarget};
use arcade_core::{LoadOptions, Robot};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let robot = match args.get(2) {
        Some(p) => Robot::from_urdf_file(p, &LoadOptions::default()).expect("URDF"),
        None => arcade_core::fetch::fetch().expect("embedded Fetch"),
    };
    println!(
        "robot: {} ({}), {n} random reachable poses per row",
        robot.name, robot.origin
    );
    println!("tolerance: 1 mm, 0.01 rad; IkOptions::default()");
    println!("| group | seed | target | success | median us | p95 us | max us | mean attempts |");
    println!("|---|---|---|---|---|---|---|---|");
    for group in ["arm", "arm_with_torso"] {
        let chain = load_group(&robot, group, None, &HashMap::new()).unwrap();
        for (seed_kind, target_kind) in [
            ("neutral", "pose"),
            ("near answer", "pose"),
            ("neutral", "position"),
        ] {
            let mut rng = ChaCha8Rng::seed_from_u64(2024);
            let mut solver = IkSolver::new(&chain);
            let options = IkOptions::default();
            let mut times = Vec::with_capacity(n);
            let mut ok = 0;
            let mut attempts = 0;
            for _ in 0..n {
                let q: Vec<f64> = chain
                    .joints()
                    .iter()
                    .map(|j| {
                        if j.limits.is_bounded() {
                            rng.random_range(j.limits.lower..=j.limits.upper)
                        } else {
                            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)
                        }
                    })
                    .collect();
                let goal = chain.fk(&q).unwrap();
                let target = if target_kind == "pose" {
                    IkTarget::Pose(goal)
                } else {
                    IkTarget::Position(goal.trans)
                };
                let seed: Option<Vec<f64>> = (seed_kind == "near answer").then(|| {
                    q.iter()
                        .zip(chain.joints())
                        .map(|(v, j)| {
                            (v + rng.random_range(-0.1..0.1)).clamp(j.limits.lower, j.limits.upper)
                        })
                        .collect()
                });
                let t0 = Instant::now();
                let r = solver.solve(&target, seed.as_deref(), &options, &mut rng);
                times.push(t0.elapsed().as_secs_f64() * 1e6);
                if let Ok(sol) = r {
                    ok += 1;
                    attempts += sol.attempts;
                }
            }
            times.sort_by(f64::total_cmp);
            println!(
                "| {group} | {seed_kind} | {target_kind} | {:.1}% | {:.1} | {:.1} | {:.0} | {:.2} |",
                100.0 * ok as f64 / n as f64,
                times[n / 2],
                times[(n * 95) / 100],
                times[n - 1],
                attempts as f64 / ok.max(1) as f64
            );
        }
    }
}
