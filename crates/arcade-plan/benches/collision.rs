//! Collision checks per second: the fast sphere checker (one configuration at
//! a time, and L at a time in each SIMD kernel, and raked edges) against the
//! exact parry3d checker, and the planning validator's edge check
//! ([`Confirmed`]: spheres at 0.01 rad, the exact checker on flagged points)
//! against the exact checker's, for the Fetch `arm` (torso held at 0.2 m) in a
//! table-top scene, self-collision included, with the embedded Fetch ACM.
//!
//! `cargo bench -p arcade-plan --bench collision`. Throughput is in
//! configurations ("elements") per second; `mixed` configurations are
//! uniform in the joint limits (most hit something, so checks exit early),
//! `free` ones are the collision-free subset (every test runs: the worst case
//! for the fast path, and the common case in a planner's edges).

// criterion_group! generates an undocumented function.
#![allow(missing_docs)]

use std::collections::HashMap;
use std::hint::black_box;

use arcade_core::KinematicChain;
use arcade_core::fetch::{fetch, fetch_group};
use arcade_core::scene::{Scene, SceneObject, SceneShape};
use arcade_plan::StateValidator;
use arcade_plan::collision::AllowedCollisionMatrix;
use arcade_plan::collision::ExactChecker;
use arcade_plan::collision::exact::DEFAULT_MOTION_RESOLUTION_RAD;
use arcade_plan::collision::fast::{FastChecker, FastOptions, Kernel};
use arcade_plan::collision::spheres::{SphereModel, SphereOptions};
use arcade_plan::world::Confirmed;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn boxed(name: &str, pos: [f64; 3], size: [f64; 3]) -> SceneObject {
    SceneObject {
        name: name.to_owned(),
        shape: SceneShape::Box { size },
        position: pos,
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        task_object: false,
    }
}

/// A table in front (top at z = 0.70, 0.6 x 1.2 m, centred at x = 0.85) and a few boxes on it.
fn table_top() -> Scene {
    Scene {
        name: "table_top".into(),
        frame: "base_link".into(),
        objects: vec![
            boxed("table", [0.85, 0.0, 0.35], [0.6, 1.2, 0.7]),
            boxed("box_a", [0.75, 0.3, 0.78], [0.1, 0.1, 0.16]),
            boxed("box_b", [0.95, -0.3, 0.75], [0.08, 0.2, 0.1]),
            boxed("box_c", [0.7, -0.05, 0.76], [0.06, 0.06, 0.12]),
            boxed("shelf", [0.9, 0.0, 1.3], [0.4, 1.0, 0.03]),
        ],
        ..Scene::default()
    }
}

fn configs(chain: &KinematicChain, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(n * chain.dof());
    for _ in 0..n {
        for j in chain.joints() {
            let (lo, hi) = if j.limits.is_bounded() {
                (j.limits.lower, j.limits.upper)
            } else {
                (-std::f64::consts::PI, std::f64::consts::PI)
            };
            out.push(rng.random_range(lo..=hi));
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    let Ok(robot) = fetch() else { return };
    let Some(spec) = fetch_group("arm", "gripper_link") else {
        return;
    };
    let held = HashMap::from([("torso_lift_joint".to_owned(), 0.2)]);
    let Ok(chain) = KinematicChain::new(&robot, &spec, &held) else {
        return;
    };
    let Ok(acm) = AllowedCollisionMatrix::fetch() else {
        return;
    };
    let allowed: Vec<(String, String)> = acm
        .iter()
        .map(|(a, b, _)| (a.to_owned(), b.to_owned()))
        .collect();
    let scene = table_top();
    let Ok(model) = SphereModel::from_robot(&robot, &SphereOptions::default()) else {
        return;
    };
    let Ok(fast) = FastChecker::new(
        &robot,
        &chain,
        &model,
        &scene,
        &allowed,
        &FastOptions::default(),
    ) else {
        return;
    };
    let Ok(exact) = ExactChecker::new(&robot, &chain, &scene, acm) else {
        return;
    };
    let dof = chain.dof();
    let n = 4096;
    let mixed = configs(&chain, n, 1);
    let mut free = Vec::with_capacity(n * dof);
    let mut seed = 2;
    while free.len() < n * dof {
        for q in configs(&chain, n, seed).chunks(dof) {
            if free.len() < n * dof && fast.is_valid(q) {
                free.extend_from_slice(q);
            }
        }
        seed += 1;
    }
    let valid = mixed.chunks(dof).filter(|q| fast.is_valid(q)).count();
    let exact_valid = mixed.chunks(dof).filter(|q| exact.is_valid(q)).count();
    eprintln!(
        "fetch arm, table-top scene: {} moving spheres, {} obstacle primitives (scene + fixed links), \
         {} link-obstacle pairs, {} self pairs; mixed set: fast {valid} / exact {exact_valid} free of {n}; kernels {:?}, best {:?}",
        fast.moving_sphere_count(),
        fast.obstacle_count(),
        fast.link_obstacle_pair_count(),
        fast.self_pair_count(),
        Kernel::available(),
        fast.kernel()
    );

    summary(&fast, &exact, dof, &mixed, &free);

    for (set, qs) in [("mixed", &mixed), ("free", &free)] {
        let mut g = c.benchmark_group(format!("collision/{set}"));
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function("fast_one_at_a_time", |b| {
            b.iter(|| {
                let mut k = 0usize;
                for q in qs.chunks(dof) {
                    k += usize::from(fast.is_valid(black_box(q)));
                }
                k
            })
        });
        for kernel in Kernel::available() {
            let mut out = vec![false; n];
            g.bench_function(format!("fast_batch_{kernel:?}_x{}", kernel.lanes()), |b| {
                b.iter(|| {
                    let _ = fast.check_batch_with(kernel, black_box(qs), &mut out);
                    out[0]
                })
            });
        }
        g.finish();
        // The exact checker is ~1000x slower: a smaller sample.
        let m = 256;
        let mut g = c.benchmark_group(format!("collision/{set}"));
        g.throughput(Throughput::Elements(m as u64));
        g.sample_size(10);
        g.bench_function("exact_parry_one_at_a_time", |b| {
            b.iter(|| {
                let mut k = 0usize;
                for q in qs[..m * dof].chunks(dof) {
                    k += usize::from(exact.is_valid(black_box(q)));
                }
                k
            })
        });
        g.finish();
    }

    // Raked edges: short free edges of about 0.3 rad (7 points at 0.05 rad).
    let mut edges = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for q in free.chunks(dof) {
        let b: Vec<f64> = q.iter().map(|x| x + rng.random_range(-0.3..0.3)).collect();
        if fast.is_valid(&b) {
            edges.push((q.to_vec(), b));
        }
        if edges.len() == 512 {
            break;
        }
    }
    let mut g = c.benchmark_group("collision/edges");
    g.throughput(Throughput::Elements(edges.len() as u64));
    g.bench_function("fast_raked_edge_0.3rad", |b| {
        b.iter(|| {
            edges
                .iter()
                .filter(|(a, e)| fast.is_motion_valid(black_box(a), black_box(e)))
                .count()
        })
    });
    // The planning validator: every point at 0.01 rad (up to 31 points), the exact
    // checker deciding the points the spheres flag.
    if let Ok(confirmed) = Confirmed::new(&fast, &exact, DEFAULT_MOTION_RESOLUTION_RAD) {
        g.bench_function("confirmed_edge_0.3rad_at_0.01", |b| {
            b.iter(|| {
                edges
                    .iter()
                    .filter(|(a, e)| confirmed.is_motion_valid(black_box(a), black_box(e)))
                    .count()
            })
        });
    }
    g.bench_function("exact_edge_0.3rad_at_0.01", |b| {
        b.iter(|| {
            edges
                .iter()
                .filter(|(a, e)| exact.is_motion_valid(black_box(a), black_box(e)))
                .count()
        })
    });
    g.finish();
}

/// On-CPU time of this thread (ns), from Linux's schedstat; wall time elsewhere.
/// On a loaded machine criterion's wall-clock figures understate per-core
/// speed; configurations per CPU-second do not.
fn cpu_ns(start: std::time::Instant) -> u128 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u128>().ok())
        .unwrap_or_else(|| start.elapsed().as_nanos())
}

/// Prints configurations per CPU-second and per wall-second for each way of checking.
fn summary(fast: &FastChecker, exact: &ExactChecker, dof: usize, mixed: &[f64], free: &[f64]) {
    let t0 = std::time::Instant::now();
    let time = |f: &mut dyn FnMut() -> usize, configs: usize| {
        let (c0, w0) = (cpu_ns(t0), std::time::Instant::now());
        let mut reps = 0usize;
        let mut sink = 0usize;
        while std::time::Instant::now().duration_since(w0).as_millis() < 700 || reps < 2 {
            sink += f();
            reps += 1;
        }
        let cpu = (cpu_ns(t0) - c0).max(1) as f64 * 1e-9;
        let wall = w0.elapsed().as_secs_f64();
        black_box(sink);
        let n = (configs * reps) as f64;
        (n / cpu, n / wall)
    };
    eprintln!("| set | checker | M configs per CPU-second | M configs per wall-second |");
    eprintln!("|---|---|---|---|");
    for (set, qs) in [("mixed", mixed), ("free", free)] {
        let n = qs.len() / dof;
        let (c, w) = time(
            &mut || qs.chunks(dof).filter(|q| fast.is_valid(q)).count(),
            n,
        );
        eprintln!(
            "| {set} | fast, one at a time | {:.2} | {:.2} |",
            c / 1e6,
            w / 1e6
        );
        for kernel in Kernel::available() {
            let mut out = vec![false; n];
            let (c, w) = time(
                &mut || {
                    let _ = fast.check_batch_with(kernel, qs, &mut out);
                    usize::from(out[0])
                },
                n,
            );
            eprintln!(
                "| {set} | fast, {kernel:?} x{} | {:.2} | {:.2} |",
                kernel.lanes(),
                c / 1e6,
                w / 1e6
            );
        }
        let m = 256.min(n);
        let (c, w) = time(
            &mut || {
                qs[..m * dof]
                    .chunks(dof)
                    .filter(|q| exact.is_valid(q))
                    .count()
            },
            m,
        );
        eprintln!(
            "| {set} | exact (parry3d), one at a time | {:.3} | {:.3} |",
            c / 1e6,
            w / 1e6
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
