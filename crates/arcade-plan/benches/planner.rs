//! Criterion benchmarks of the joint-space planner on a 7-D toy problem:
//! spheres in [-pi, pi]^7 with exact (closed-form) motion checks, so the
//! numbers measure the planner's own work (sampling, nearest neighbours,
//! tree bookkeeping) plus a cheap checker.
//!
//! `cargo bench -p arcade-plan --bench planner`; besides criterion's report,
//! it prints the median and p95 over the problem set, one plan each.
#![allow(missing_docs, clippy::expect_used, clippy::unwrap_used)]

use std::f64::consts::PI;
use std::hint::black_box;
use std::time::Instant;

use arcade_plan::StateValidator;
use arcade_plan::planner::{
    BlendOptions, Bounds, JointPath, Planner, PlannerOptions, ShortcutOptions, TimingLimits,
    parameterize_blended, parameterize_trapezoidal, shortcut,
};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DOF: usize = 7;

/// Spheres of one radius (centres stored flat) and boxes in configuration
/// space.
struct Spheres {
    centers: Vec<f64>,
    radius2: f64,
    boxes: Vec<([f64; DOF], [f64; DOF])>,
}

impl Spheres {
    fn new(count: usize, radius: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Self {
            centers: (0..count * DOF)
                .map(|_| rng.random_range(-2.5..2.5))
                .collect(),
            radius2: radius * radius,
            boxes: Vec::new(),
        }
    }

    /// A wall `|q0| <= 0.2` across the space with a window `|qj| < half`
    /// for j = 1..6 (the wall is the union of 12 boxes around the window).
    fn wall_with_window(half: f64) -> Self {
        let mut boxes = Vec::new();
        for j in 1..DOF {
            for side in [-1.0, 1.0] {
                let mut lo = [-4.0; DOF];
                let mut hi = [4.0; DOF];
                lo[0] = -0.2;
                hi[0] = 0.2;
                if side < 0.0 {
                    hi[j] = -half;
                } else {
                    lo[j] = half;
                }
                boxes.push((lo, hi));
            }
        }
        Self {
            centers: Vec::new(),
            radius2: 0.0,
            boxes,
        }
    }

    fn box_hits(lo: &[f64; DOF], hi: &[f64; DOF], a: &[f64], b: &[f64]) -> bool {
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        for j in 0..DOF {
            let d = b[j] - a[j];
            if d.abs() < 1e-300 {
                if a[j] < lo[j] || a[j] > hi[j] {
                    return false;
                }
            } else {
                let (u, v) = ((lo[j] - a[j]) / d, (hi[j] - a[j]) / d);
                t0 = t0.max(u.min(v));
                t1 = t1.min(u.max(v));
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }
}

impl StateValidator for Spheres {
    fn dof(&self) -> usize {
        DOF
    }

    fn is_valid(&self, q: &[f64]) -> bool {
        self.boxes
            .iter()
            .all(|(lo, hi)| !Self::box_hits(lo, hi, q, q))
            && self.centers.chunks_exact(DOF).all(|c| {
                let d2: f64 = c.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum();
                d2 > self.radius2
            })
    }

    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        if self
            .boxes
            .iter()
            .any(|(lo, hi)| Self::box_hits(lo, hi, a, b))
        {
            return false;
        }
        let mut ab = [0.0; DOF];
        for ((d, x), y) in ab.iter_mut().zip(a).zip(b) {
            *d = y - x;
        }
        let l2: f64 = ab.iter().map(|d| d * d).sum();
        self.centers.chunks_exact(DOF).all(|c| {
            let dot: f64 = ab
                .iter()
                .zip(c.iter().zip(a))
                .map(|(d, (c, x))| d * (c - x))
                .sum();
            let t = if l2 > 0.0 {
                (dot / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d2: f64 = (0..DOF)
                .map(|j| {
                    let e = a[j] + t * ab[j] - c[j];
                    e * e
                })
                .sum();
            d2 > self.radius2
        })
    }
}

/// Valid start/goal pairs whose direct edge is blocked.
fn problems(world: &Spheres, count: usize, seed: u64) -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sample = || loop {
        let q: Vec<f64> = (0..DOF).map(|_| rng.random_range(-PI..PI)).collect();
        if world.is_valid(&q) {
            return q;
        }
    };
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let (a, b) = (sample(), sample());
        if !world.is_motion_valid(&a, &b) {
            out.push((a, b));
        }
    }
    out
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// The problem set of one world: solvable problems only (the bench measures
/// plan time, not failure handling).
fn solvable(world: &Spheres, planner: &mut Planner, count: usize) -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut out = Vec::with_capacity(count);
    let mut seed = 1;
    while out.len() < count {
        for (s, g) in problems(world, count, seed) {
            if out.len() < count && planner.plan(&s, &g, world).is_ok() {
                out.push((s, g));
            }
        }
        seed += 1;
    }
    out
}

fn planner(c: &mut Criterion) {
    let bounds = Bounds::new(vec![-PI; DOF], vec![PI; DOF]).expect("bounds");
    let options = PlannerOptions {
        time_limit: None,
        ..PlannerOptions::default()
    };
    let mut planner = Planner::new(bounds, options).expect("planner");
    let mut path = JointPath::from_flat(DOF, vec![]).expect("path");

    let worlds = [
        ("12_spheres", Spheres::new(12, 1.4, 7)),
        ("40_spheres", Spheres::new(40, 1.5, 7)),
        ("wall_window", Spheres::wall_with_window(1.0)),
    ];
    for (name, world) in worlds {
        let set = solvable(&world, &mut planner, 200);

        // One plan per problem (after a warm-up pass): median and p95.
        for (s, g) in &set {
            planner.plan_into(s, g, &world, &mut path).expect("plan");
        }
        let mut times_us = Vec::with_capacity(set.len());
        let mut nodes = Vec::with_capacity(set.len());
        for (s, g) in &set {
            let t0 = Instant::now();
            let stats = planner.plan_into(s, g, &world, &mut path).expect("plan");
            times_us.push(t0.elapsed().as_secs_f64() * 1e6);
            nodes.push((stats.start_tree_nodes + stats.goal_tree_nodes) as f64);
        }
        times_us.sort_by(f64::total_cmp);
        nodes.sort_by(f64::total_cmp);
        eprintln!(
            "plan_7d_{name} over {} problems: median {:.1} us, p95 {:.1} us; \
             tree nodes median {}, p95 {}",
            set.len(),
            percentile(&times_us, 0.5),
            percentile(&times_us, 0.95),
            percentile(&nodes, 0.5),
            percentile(&nodes, 0.95),
        );

        let mut i = 0;
        c.bench_function(&format!("plan_7d_{name}"), |b| {
            b.iter(|| {
                let (s, g) = &set[i % set.len()];
                i += 1;
                black_box(planner.plan_into(s, g, &world, &mut path).expect("plan"));
            })
        });

        let raw: Vec<JointPath> = set
            .iter()
            .take(20)
            .map(|(s, g)| planner.plan(s, g, &world).expect("plan").path)
            .collect();
        let limits = TimingLimits::uniform(DOF, 1.0, 2.0).expect("limits");
        let mut k = 0;
        c.bench_function(&format!("shortcut_and_time_7d_{name}"), |b| {
            b.iter(|| {
                let mut p = raw[k % raw.len()].clone();
                k += 1;
                shortcut(&mut p, &world, &ShortcutOptions::default()).expect("shortcut");
                let timed = parameterize_trapezoidal(&p, &limits).expect("time");
                black_box(timed.resample(30.0).expect("resample"));
            })
        });
        let mut k = 0;
        c.bench_function(&format!("shortcut_and_blend_7d_{name}"), |b| {
            b.iter(|| {
                let mut p = raw[k % raw.len()].clone();
                k += 1;
                shortcut(&mut p, &world, &ShortcutOptions::default()).expect("shortcut");
                let timed = parameterize_blended(&p, &limits, &world, &BlendOptions::default())
                    .expect("time");
                black_box(timed.resample(30.0).expect("resample"));
            })
        });
    }
}

criterion_group!(benches, planner);
criterion_main!(benches);
