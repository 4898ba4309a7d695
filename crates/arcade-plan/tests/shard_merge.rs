//! Sharded scale runs and their merge: merging the shards of a run gives the
//! unsharded run's file byte for byte (with and without a target, in any
//! order of the inputs), for any thread count; shards of other runs,
//! missing, duplicate and unfinished shards are refused with clear messages.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use arcade_core::mcap_io::read_dataset;
use arcade_plan::merge::{MergeOptions, merge_shards, read_scale_record};
use arcade_plan::pipeline::{
    AcceptedSource, DemoContext, ScaleRequest, ScaleSummary, load_scene, scale_to_file,
};
use arcade_plan::review::KeyPoseRule;
use arcade_plan::scale::{ShardSpec, StopReason};

const BUDGET: u64 = 48;

fn request(seed: u64, beta: f64, target: usize, shard: ShardSpec) -> ScaleRequest {
    ScaleRequest {
        beta,
        target,
        max_candidates: BUDGET,
        seed,
        batch_size: Some(5),
        accepted: AcceptedSource::Rule {
            count: 8,
            rule: KeyPoseRule::default(),
        },
        resume: false,
        shard,
    }
}

fn run_with(req: &ScaleRequest, out: &Path, stop: &AtomicBool) -> ScaleSummary {
    let ctx = DemoContext::builtin("reach", "ar", 0).unwrap();
    let (scene, desc) = load_scene(None, ctx.task().as_deref()).unwrap();
    scale_to_file(&ctx, &scene, &desc, req, out, stop, |_| {}).unwrap()
}

fn run(req: &ScaleRequest, out: &Path) -> ScaleSummary {
    run_with(req, out, &AtomicBool::new(false))
}

fn shards(dir: &Path, n: u64, make: impl Fn(ShardSpec) -> ScaleRequest) -> Vec<PathBuf> {
    (1..=n)
        .map(|k| {
            let p = dir.join(format!("shard-{k}-of-{n}.mcap"));
            run(&make(ShardSpec::new(k, n).unwrap()), &p);
            p
        })
        .collect()
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap()
}

fn merge_err(inputs: &[PathBuf], out: &Path) -> String {
    let e = merge_shards(inputs, out, &MergeOptions::default())
        .expect_err("the merge must fail")
        .to_string();
    assert!(!out.exists(), "a refused merge writes nothing");
    e
}

#[test]
fn shard_ranges_tile_the_budget() {
    for (first, end, n) in [(0u64, 10u64, 3u64), (8, 56, 4), (5, 6, 3), (0, 1000, 7)] {
        let mut at = first;
        for k in 1..=n {
            let r = ShardSpec::new(k, n).unwrap().range(first, end);
            assert_eq!(r.start, at);
            assert!(r.end >= r.start);
            at = r.end;
        }
        assert_eq!(at, end);
    }
    assert!(ShardSpec::parse("0/3").is_err());
    assert!(ShardSpec::parse("4/3").is_err());
    assert!(ShardSpec::parse("2-3").is_err());
    assert_eq!(
        ShardSpec::parse("2/3").unwrap(),
        ShardSpec { index: 2, count: 3 }
    );
}

#[test]
fn merged_shards_are_the_unsharded_file_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The whole budget (no target reached).
    let single = d.join("single.mcap");
    let s = run(&request(0, 1.1, usize::MAX, ShardSpec::WHOLE), &single);
    assert_eq!(s.report.stop, StopReason::Budget);
    let kept = s.report.progress.kept;
    assert!(kept >= 3 && (kept as u64) < BUDGET, "kept {kept}");
    let parts = shards(d, 3, |sh| request(0, 1.1, usize::MAX, sh));
    // Each shard tried only its own range.
    for (k, p) in parts.iter().enumerate() {
        let (_, _, r) = read_scale_record(p).unwrap();
        let range = ShardSpec::new(k as u64 + 1, 3)
            .unwrap()
            .range(8, 8 + BUDGET);
        assert_eq!(
            (r.shard.first_index, r.shard.end_index),
            (range.start, range.end)
        );
        assert_eq!(r.progress.tried, range.end - range.start);
        assert!(r.kept_indices.iter().all(|i| range.contains(i)));
    }
    let merged = d.join("merged.mcap");
    let m = merge_shards(
        &[&parts[2], &parts[0], &parts[1]],
        &merged,
        &MergeOptions::default(),
    )
    .unwrap();
    assert_eq!(m.stop, StopReason::Budget);
    assert_eq!(m.progress.kept, kept);
    assert_eq!(m.progress.tried, BUDGET);
    assert!(bytes(&merged) == bytes(&single), "merged != single run");
    // And the episodes are what a reader sees: 1 + accepted + kept, in index order.
    let data = read_dataset(&merged).unwrap();
    assert_eq!(data.episodes.len(), 1 + s.accepted + kept);
    let idx: Vec<u64> = data.episodes[1 + s.accepted..]
        .iter()
        .map(|e| e.meta.candidate_index.unwrap())
        .collect();
    assert!(idx.windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn a_target_is_met_in_index_order_across_shards() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // How many the whole budget keeps, and where: pick a target whose cut
    // falls inside the second of three shards.
    let all = d.join("all.mcap");
    run(&request(1, 1.1, usize::MAX, ShardSpec::WHOLE), &all);
    let (_, _, rec) = read_scale_record(&all).unwrap();
    let second = ShardSpec::new(2, 3).unwrap().range(8, 8 + BUDGET);
    let target = rec.kept_indices.iter().filter(|&&i| i < second.end).count();
    let cut = rec.kept_indices[target - 1];
    assert!(second.contains(&cut), "cut {cut} not in {second:?}");
    assert!(
        target < rec.kept_indices.len(),
        "the third shard keeps some too"
    );
    let single = d.join("single.mcap");
    let s = run(&request(1, 1.1, target, ShardSpec::WHOLE), &single);
    assert_eq!(s.report.stop, StopReason::Target);
    assert_eq!(s.report.progress.next_index, cut + 1);
    let parts = shards(d, 3, |sh| request(1, 1.1, target, sh));
    let merged = d.join("merged.mcap");
    let m = merge_shards(&parts, &merged, &MergeOptions::default()).unwrap();
    assert_eq!(m.cut_index, Some(cut));
    assert_eq!(m.unneeded, vec![3]);
    assert_eq!(m.progress.tried, cut + 1 - 8);
    assert!(bytes(&merged) == bytes(&single), "merged != single run");
    // Missing shards after the cut: an error by default, accepted when asked.
    let e = merge_err(&parts[..2], &d.join("x.mcap"));
    assert!(e.contains("missing shard(s) 3/3"), "{e}");
    let lax = d.join("lax.mcap");
    let options = MergeOptions {
        require_all: false,
        allow_incomplete: false,
    };
    merge_shards(&parts[..2], &lax, &options).unwrap();
    assert!(bytes(&lax) == bytes(&single));
    // A shard before the cut is never optional.
    let e = merge_shards(&[&parts[0], &parts[2]], &d.join("y.mcap"), &options)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("missing shard 2/3") && e.contains("not reached"),
        "{e}"
    );
}

#[test]
fn one_thread_or_two_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let go = |threads: usize, name: &str| {
        let p = dir.path().join(name);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut req = request(2, 1.1, 6, ShardSpec::WHOLE);
        req.batch_size = Some(3 * threads);
        pool.install(|| run(&req, &p));
        bytes(&p)
    };
    assert!(go(1, "one.mcap") == go(2, "two.mcap"));
}

#[test]
fn shards_of_other_runs_missing_or_twice_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let parts = shards(d, 2, |sh| request(0, 1.1, usize::MAX, sh));
    let out = d.join("out.mcap");
    let other = |name: &str, req: ScaleRequest| {
        let p = d.join(name);
        run(&req, &p);
        p
    };
    let two = ShardSpec::new(2, 2).unwrap();
    let seed = other("seed.mcap", request(3, 1.1, usize::MAX, two));
    let e = merge_err(&[parts[0].clone(), seed.clone()], &out);
    assert!(
        e.contains("another run") && e.contains("seed 3 vs 0") && e.contains("seed.mcap"),
        "{e}"
    );
    let beta = other("beta.mcap", request(0, 1.2, usize::MAX, two));
    let e = merge_err(&[parts[0].clone(), beta], &out);
    assert!(e.contains("beta 1.2 vs 1.1"), "{e}");
    let mut r = request(0, 1.1, usize::MAX, two);
    r.max_candidates = BUDGET + 2;
    let budget = other("budget.mcap", r);
    let e = merge_err(&[parts[0].clone(), budget], &out);
    assert!(e.contains("candidate budget"), "{e}");
    let mut r = request(0, 1.1, usize::MAX, two);
    r.accepted = AcceptedSource::Rule {
        count: 7,
        rule: KeyPoseRule::default(),
    };
    let acc = other("accepted.mcap", r);
    let e = merge_err(&[parts[0].clone(), acc], &out);
    assert!(e.contains("accepted set"), "{e}");
    // Another scene: the same run in the push scene.
    let ctx = DemoContext::builtin("reach", "ar", 0).unwrap();
    let (scene, desc) = load_scene(Some("push"), None).unwrap();
    let scene_file = d.join("scene.mcap");
    let never = AtomicBool::new(false);
    if scale_to_file(
        &ctx,
        &scene,
        &desc,
        &request(0, 1.1, usize::MAX, two),
        &scene_file,
        &never,
        |_| {},
    )
    .is_ok()
    {
        let e = merge_err(&[parts[0].clone(), scene_file], &out);
        assert!(e.contains("scene"), "{e}");
    }
    let e = merge_err(&[parts[0].clone(), parts[0].clone()], &out);
    assert!(e.contains("shard 1/2 is given twice"), "{e}");
    let e = merge_err(&parts[1..], &out);
    assert!(e.contains("missing shard(s) 1/2 (candidates 8..32)"), "{e}");
    let e = merge_err(&[parts[0].clone(), d.join("nope.mcap")], &out);
    assert!(e.contains("nope.mcap"), "{e}");
}

#[test]
fn an_interrupted_shard_is_refused_until_resumed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let parts = shards(d, 2, |sh| request(4, 1.1, usize::MAX, sh));
    let single = d.join("single.mcap");
    run(&request(4, 1.1, usize::MAX, ShardSpec::WHOLE), &single);
    // Shard 1 again, stopped before its first batch.
    let first = d.join("first.mcap");
    let one = ShardSpec::new(1, 2).unwrap();
    run_with(
        &request(4, 1.1, usize::MAX, one),
        &first,
        &AtomicBool::new(true),
    );
    let out = d.join("out.mcap");
    let e = merge_err(&[first.clone(), parts[1].clone()], &out);
    assert!(
        e.contains("finish it with `--resume`") && e.contains("first.mcap"),
        "{e}"
    );
    // Resumed to the end of its range, it merges into the single run's file.
    let mut req = request(4, 1.1, usize::MAX, one);
    req.resume = true;
    run(&req, &first);
    merge_shards(&[&first, &parts[1]], &out, &MergeOptions::default()).unwrap();
    assert!(
        bytes(&out) == bytes(&single),
        "resumed shard: merged != single run"
    );
    // Resuming shard 1 as shard 2 is refused.
    let mut req = request(4, 1.1, usize::MAX, ShardSpec::new(2, 2).unwrap());
    req.resume = true;
    let ctx = DemoContext::builtin("reach", "ar", 0).unwrap();
    let (scene, desc) = load_scene(None, ctx.task().as_deref()).unwrap();
    let e = scale_to_file(
        &ctx,
        &scene,
        &desc,
        &req,
        &first,
        &AtomicBool::new(false),
        |_| {},
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("it is shard 1/2, not 2/2"), "{e}");
}
