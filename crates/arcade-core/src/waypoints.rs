//! The waypoint sampler (the paper's step 2): one pose every `t` steps, with
//! `t` drawn uniformly from `[j, k]` for each pick, from a seeded RNG; the key
//! poses, the first and the last pose are always included.

use rand::Rng;

use crate::error::{Error, Result};

/// Samples waypoint indices for a demo of `len` steps. `min_gap` and `max_gap`
/// are `j` and `k` (steps, inclusive, `1 <= j <= k`). The result is sorted and
/// free of duplicates and contains `0`, `len - 1` and every key-pose index.
pub fn sample_waypoints<R: Rng + ?Sized>(
    len: usize,
    key_poses: &[usize],
    min_gap: usize,
    max_gap: usize,
    rng: &mut R,
) -> Result<Vec<usize>> {
    if len == 0 {
        return Err(Error::InvalidArgument {
            what: "waypoint sampling".into(),
            reason: "the demonstration has no steps".into(),
        });
    }
    if min_gap == 0 || min_gap > max_gap {
        return Err(Error::InvalidArgument {
            what: "waypoint interval [j, k]".into(),
            reason: format!("need 1 <= j <= k, got [{min_gap}, {max_gap}]"),
        });
    }
    if let Some(&bad) = key_poses.iter().find(|&&k| k >= len) {
        return Err(Error::InvalidArgument {
            what: "key poses".into(),
            reason: format!("index {bad} is past the demo's last step {}", len - 1),
        });
    }
    let mut out = vec![0];
    let mut i = 0;
    loop {
        i += rng.random_range(min_gap..=max_gap);
        if i >= len - 1 {
            break;
        }
        out.push(i);
    }
    out.push(len - 1);
    out.extend_from_slice(key_poses);
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn includes_ends_and_key_poses_and_respects_the_gaps() {
        for seed in 0..50 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let w = sample_waypoints(300, &[57, 58, 201], 10, 30, &mut rng).unwrap_or_default();
            assert_eq!(w.first(), Some(&0));
            assert_eq!(w.last(), Some(&299));
            for k in [57, 58, 201] {
                assert!(w.contains(&k));
            }
            assert!(w.windows(2).all(|p| p[0] < p[1]));
            // The same stream without key poses: gaps in [10, 30] (the last one may be shorter).
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let plain = sample_waypoints(300, &[], 10, 30, &mut rng).unwrap_or_default();
            assert!(plain.iter().all(|i| w.contains(i)));
            for p in plain[..plain.len() - 1].windows(2) {
                let gap = p[1] - p[0];
                assert!((10..=30).contains(&gap), "gap {gap} (seed {seed})");
            }
        }
    }

    #[test]
    fn same_seed_same_waypoints_and_gaps_are_uniform() {
        let a = sample_waypoints(1000, &[], 5, 8, &mut ChaCha8Rng::seed_from_u64(9))
            .unwrap_or_default();
        let b = sample_waypoints(1000, &[], 5, 8, &mut ChaCha8Rng::seed_from_u64(9))
            .unwrap_or_default();
        assert_eq!(a, b);
        let mut counts = [0usize; 4];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..200 {
            let w = sample_waypoints(1000, &[], 5, 8, &mut rng).unwrap_or_default();
            for p in w[..w.len() - 1].windows(2) {
                if (5..=8).contains(&(p[1] - p[0])) {
                    counts[p[1] - p[0] - 5] += 1;
                }
            }
        }
        let total: usize = counts.iter().sum();
        for c in counts {
            let f = c as f64 / total as f64;
            assert!((f - 0.25).abs() < 0.02, "{counts:?}");
        }
    }

    #[test]
    fn bad_arguments_are_errors() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert!(sample_waypoints(0, &[], 1, 2, &mut rng).is_err());
        assert!(sample_waypoints(10, &[], 0, 2, &mut rng).is_err());
        assert!(sample_waypoints(10, &[], 3, 2, &mut rng).is_err());
        assert!(sample_waypoints(10, &[10], 1, 2, &mut rng).is_err());
        assert_eq!(
            sample_waypoints(1, &[], 1, 2, &mut rng).unwrap_or_default(),
            vec![0]
        );
    }
}
