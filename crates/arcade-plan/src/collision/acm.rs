//! The allowed-collision matrix: pairs of robot links (or of a link and a
//! scene object) whose contact is not checked.
//!
//! It mirrors what the MoveIt Setup Assistant writes into an SRDF as
//! `<disable_collisions link1=".." link2=".." reason=".."/>`:
//! - **Adjacent**: links joined by a joint. As in MoveIt, adjacency passes
//!   through fixed joints (links welded together by fixed joints form one
//!   rigid body, and every link of it is adjacent to the links joined to any
//!   of them) and through links without collision geometry.
//! - **Default**: in collision in the default configuration (every joint at 0,
//!   clamped into its limits).
//! - **Always**: in collision in at least [`AcmOptions::always_fraction`] of
//!   the sampled configurations (MoveIt's 95 %).
//! - **Never**: in collision in none of the [`AcmOptions::samples`] sampled
//!   configurations (MoveIt's default sampling density is 10 000).
//!
//! Configurations are drawn uniformly within every movable joint's limits
//! (continuous joints in [-pi, pi]) from a `ChaCha8Rng` seeded with
//! [`AcmOptions::seed`], so the matrix is reproducible. The matrix depends on
//! the robot only, not on the planning group. [`AllowedCollisionMatrix::fetch`]
//! returns the matrix of the embedded Fetch, computed once with the default
//! options and embedded as `assets/fetch_acm.srdf` (a test regenerates it and
//! compares). An SRDF's `disable_collisions` can be read instead
//! ([`AllowedCollisionMatrix::from_srdf_str`]).

use std::collections::BTreeMap;
use std::path::Path;

use arcade_core::Robot;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::CollisionError;
use super::exact::RobotGeometry;

/// Why a pair is allowed to touch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DisableReason {
    /// Joined by a joint (possibly through fixed joints or links without geometry).
    Adjacent,
    /// In collision in the default configuration.
    Default,
    /// In collision in (nearly) every sampled configuration.
    Always,
    /// In collision in none of the sampled configurations.
    Never,
    /// Given by a user or a file without a (known) reason.
    User,
}

impl DisableReason {
    /// The SRDF `reason` attribute.
    pub fn as_str(self) -> &'static str {
        match self {
            DisableReason::Adjacent => "Adjacent",
            DisableReason::Default => "Default",
            DisableReason::Always => "Always",
            DisableReason::Never => "Never",
            DisableReason::User => "User",
        }
    }

    /// Parses an SRDF `reason` attribute (unknown or missing: [`DisableReason::User`]).
    pub fn parse(s: &str) -> Self {
        match s {
            "Adjacent" => DisableReason::Adjacent,
            "Default" => DisableReason::Default,
            "Always" => DisableReason::Always,
            "Never" => DisableReason::Never,
            _ => DisableReason::User,
        }
    }
}

/// Options of [`AllowedCollisionMatrix::compute`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AcmOptions {
    /// Sampled configurations (MoveIt Setup Assistant's default: 10 000).
    pub samples: usize,
    /// Seed of the sampler.
    pub seed: u64,
    /// A pair in collision in at least this fraction of the samples is "Always" (MoveIt: 0.95).
    pub always_fraction: f64,
}

impl Default for AcmOptions {
    fn default() -> Self {
        Self {
            samples: 10_000,
            seed: 0x5eed_acad,
            always_fraction: 0.95,
        }
    }
}

/// Pairs of names (robot links, scene objects) whose contact is allowed.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct AllowedCollisionMatrix {
    /// Keyed by the two names in lexicographic order.
    pairs: BTreeMap<(String, String), DisableReason>,
}

fn key(a: &str, b: &str) -> (String, String) {
    if a <= b {
        (a.to_owned(), b.to_owned())
    } else {
        (b.to_owned(), a.to_owned())
    }
}

/// The embedded Fetch's matrix (generated; see the module docs).
const FETCH_ACM_SRDF: &str = include_str!("../../assets/fetch_acm.srdf");

impl AllowedCollisionMatrix {
    /// An empty matrix: every pair is checked.
    pub fn new() -> Self {
        Self::default()
    }

    /// Allows contact between `a` and `b` (keeps the first reason given for a pair).
    pub fn allow(&mut self, a: &str, b: &str, reason: DisableReason) {
        self.pairs.entry(key(a, b)).or_insert(reason);
    }

    /// Whether contact between `a` and `b` is allowed.
    pub fn is_allowed(&self, a: &str, b: &str) -> bool {
        if a <= b {
            self.pairs.contains_key(&(a.to_owned(), b.to_owned()))
        } else {
            self.pairs.contains_key(&(b.to_owned(), a.to_owned()))
        }
    }

    /// Why contact between `a` and `b` is allowed, if it is.
    pub fn reason(&self, a: &str, b: &str) -> Option<DisableReason> {
        self.pairs.get(&key(a, b)).copied()
    }

    /// Number of allowed pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether no pair is allowed.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The allowed pairs (names in lexicographic order) and their reasons, sorted.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &str, DisableReason)> {
        self.pairs
            .iter()
            .map(|((a, b), r)| (a.as_str(), b.as_str(), *r))
    }

    /// Adds every pair of `other` (pairs already here keep their reason).
    pub fn merge(&mut self, other: &AllowedCollisionMatrix) {
        for ((a, b), r) in &other.pairs {
            self.pairs.entry((a.clone(), b.clone())).or_insert(*r);
        }
    }

    /// Adds pairs given by name (for example a scene's `allowed_collisions`) as [`DisableReason::User`].
    pub fn allow_pairs<'a>(&mut self, pairs: impl IntoIterator<Item = &'a [String; 2]>) {
        for [a, b] in pairs {
            self.allow(a, b, DisableReason::User);
        }
    }

    /// The adjacent pairs of `robot` (see the module docs for MoveIt's rule).
    pub fn adjacent(robot: &Robot) -> Self {
        let mut acm = Self::new();
        for (a, b) in adjacent_links(robot) {
            acm.allow(
                &robot.links[a].name,
                &robot.links[b].name,
                DisableReason::Adjacent,
            );
        }
        acm
    }

    /// Computes the matrix of `robot` the way the MoveIt Setup Assistant does:
    /// adjacent pairs, pairs in collision in the default configuration, and,
    /// over `options.samples` seeded random configurations, pairs always and
    /// never in collision. Only links with collision geometry take part.
    pub fn compute(robot: &Robot, options: &AcmOptions) -> crate::Result<Self> {
        if options.samples == 0
            || !(options.always_fraction > 0.0 && options.always_fraction <= 1.0)
        {
            return Err(CollisionError::Invalid(format!(
                "ACM options: samples ({}) must be positive and always_fraction ({}) in (0, 1]",
                options.samples, options.always_fraction
            ))
            .into());
        }
        let geometry = RobotGeometry::new(robot)?;
        let mut acm = Self::adjacent(robot);
        let bodies = geometry.bodies();
        // Candidate pairs: bodies of different links that are not adjacent.
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        for i in 0..bodies.len() {
            for j in i + 1..bodies.len() {
                if !acm.is_allowed(&bodies[i].name, &bodies[j].name) {
                    pairs.push((i, j));
                }
            }
        }
        let mut q = vec![0.0; robot.joints.len()];
        for (v, joint) in q.iter_mut().zip(&robot.joints) {
            *v = 0.0f64.clamp(joint.limits.lower, joint.limits.upper);
        }
        let mut poses = geometry.body_poses(robot, &q)?;
        let mut remaining = Vec::with_capacity(pairs.len());
        for &(i, j) in &pairs {
            if geometry.bodies_touch(i, &poses[i], j, &poses[j]) {
                acm.allow(&bodies[i].name, &bodies[j].name, DisableReason::Default);
            } else {
                remaining.push((i, j));
            }
        }
        // Sampling. A pair stops being tracked once it can be neither
        // "always" (too many free samples) nor "never" (one contact).
        let n = options.samples;
        let max_free = ((1.0 - options.always_fraction) * n as f64).floor() as usize;
        let mut hits = vec![0usize; remaining.len()];
        let mut frees = vec![0usize; remaining.len()];
        let mut live: Vec<usize> = (0..remaining.len()).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        for _ in 0..n {
            for (v, joint) in q.iter_mut().zip(&robot.joints) {
                if !joint.kind.is_movable() {
                    continue;
                }
                let (lo, hi) = if joint.limits.is_bounded() {
                    (joint.limits.lower, joint.limits.upper)
                } else {
                    (-std::f64::consts::PI, std::f64::consts::PI)
                };
                *v = if hi > lo {
                    rng.random_range(lo..=hi)
                } else {
                    lo
                };
            }
            geometry.body_poses_into(robot, &q, &mut poses)?;
            live.retain(|&p| {
                let (i, j) = remaining[p];
                if geometry.bodies_touch(i, &poses[i], j, &poses[j]) {
                    hits[p] += 1;
                } else {
                    frees[p] += 1;
                }
                !(hits[p] > 0 && frees[p] > max_free)
            });
        }
        for (p, &(i, j)) in remaining.iter().enumerate() {
            let reason = if hits[p] == 0 {
                Some(DisableReason::Never)
            } else if frees[p] <= max_free {
                Some(DisableReason::Always)
            } else {
                None
            };
            if let Some(r) = reason {
                acm.allow(&bodies[i].name, &bodies[j].name, r);
            }
        }
        Ok(acm)
    }

    /// The matrix of the embedded Fetch (`arcade_core::fetch::fetch()`), as
    /// [`compute`](Self::compute) gives it with the default options.
    pub fn fetch() -> Result<Self, CollisionError> {
        Self::from_srdf_str(FETCH_ACM_SRDF, "embedded Fetch ACM")
    }

    /// Reads the `<disable_collisions link1=".." link2=".." [reason=".."]/>`
    /// elements of an SRDF (other elements are ignored).
    pub fn from_srdf_str(text: &str, origin: &str) -> Result<Self, CollisionError> {
        use quick_xml::events::Event;
        let err = |reason: String| CollisionError::Srdf {
            reason,
            origin: origin.to_owned(),
        };
        let mut reader = quick_xml::Reader::from_str(text);
        let mut acm = Self::new();
        let mut depth = 0usize;
        let mut saw_robot = false;
        loop {
            let event = reader.read_event().map_err(|e| {
                err(format!(
                    "malformed XML at byte {}: {e}",
                    reader.buffer_position()
                ))
            })?;
            let (element, empty) = match event {
                Event::Start(e) => (e, false),
                Event::Empty(e) => (e, true),
                Event::End(_) => {
                    depth = depth.saturating_sub(1);
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            let name = element.name();
            if depth == 0 {
                if name.as_ref() != b"robot" {
                    return Err(err(format!(
                        "the root element is <{}>, expected <robot>",
                        String::from_utf8_lossy(name.as_ref())
                    )));
                }
                saw_robot = true;
            }
            if name.as_ref() == b"disable_collisions" {
                let (mut l1, mut l2, mut reason) = (None, None, None);
                for attr in element.attributes() {
                    let attr = attr.map_err(|e| {
                        err(format!("malformed attribute in disable_collisions: {e}"))
                    })?;
                    let value = attr
                        .unescape_value()
                        .map_err(|e| err(format!("malformed attribute value: {e}")))?
                        .into_owned();
                    match attr.key.as_ref() {
                        b"link1" => l1 = Some(value),
                        b"link2" => l2 = Some(value),
                        b"reason" => reason = Some(value),
                        _ => {}
                    }
                }
                match (l1, l2) {
                    (Some(a), Some(b)) if !a.is_empty() && !b.is_empty() => acm.allow(
                        &a,
                        &b,
                        reason
                            .as_deref()
                            .map_or(DisableReason::User, DisableReason::parse),
                    ),
                    _ => {
                        return Err(err(
                            "a disable_collisions element needs link1 and link2".into()
                        ));
                    }
                }
            }
            if !empty {
                depth += 1;
            }
        }
        if !saw_robot {
            return Err(err("no <robot> element".into()));
        }
        Ok(acm)
    }

    /// Reads an SRDF file's `disable_collisions`.
    pub fn from_srdf_file(path: impl AsRef<Path>) -> crate::Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| arcade_core::Error::Io {
            action: "read",
            path: path.to_owned(),
            source,
        })?;
        Ok(Self::from_srdf_str(&text, &path.display().to_string())?)
    }

    /// The matrix as SRDF text: `<robot name="..">` with one
    /// `disable_collisions` line per pair, sorted, as the MoveIt Setup
    /// Assistant writes them (read back by [`from_srdf_str`](Self::from_srdf_str)).
    pub fn to_srdf_string(&self, robot_name: &str, comment: &str) -> String {
        let esc = |s: &str| {
            s.replace('&', "&amp;")
                .replace('"', "&quot;")
                .replace('<', "&lt;")
                .replace('>', "&gt;")
        };
        let mut s = String::from("<?xml version=\"1.0\"?>\n");
        if !comment.is_empty() {
            s.push_str(&format!("<!-- {} -->\n", comment.replace("--", "- -")));
        }
        s.push_str(&format!("<robot name=\"{}\">\n", esc(robot_name)));
        for (a, b, r) in self.iter() {
            s.push_str(&format!(
                "  <disable_collisions link1=\"{}\" link2=\"{}\" reason=\"{}\"/>\n",
                esc(a),
                esc(b),
                r.as_str()
            ));
        }
        s.push_str("</robot>\n");
        s
    }
}

/// Pairs of link indices (a < b) that are adjacent in MoveIt's sense.
fn adjacent_links(robot: &Robot) -> Vec<(usize, usize)> {
    let n = robot.links.len();
    // Rigid bodies: links welded by fixed joints (union-find).
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for j in &robot.joints {
        if !j.kind.is_movable() {
            let (a, b) = (find(&mut parent, j.parent), find(&mut parent, j.child));
            parent[b] = a;
        }
    }
    let group: Vec<usize> = (0..n).map(|l| find(&mut parent, l)).collect();
    let has_geometry =
        |g: usize| (0..n).any(|l| group[l] == g && !robot.links[l].collision.is_empty());
    // Neighbouring bodies through movable joints.
    let mut neighbours: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for j in &robot.joints {
        let (a, b) = (group[j.parent], group[j.child]);
        if a != b {
            neighbours.entry(a).or_default().push(b);
            neighbours.entry(b).or_default().push(a);
        }
    }
    let mut adjacent_groups: Vec<(usize, usize)> = Vec::new();
    for (&g, ns) in &neighbours {
        for &h in ns {
            adjacent_groups.push((g, h));
        }
        // A body without geometry passes adjacency through: its neighbours are
        // adjacent to each other.
        if !has_geometry(g) {
            for &a in ns {
                for &b in ns {
                    if a != b {
                        adjacent_groups.push((a, b));
                    }
                }
            }
        }
    }
    let mut out = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            let (ga, gb) = (group[a], group[b]);
            if ga == gb || adjacent_groups.contains(&(ga, gb)) {
                out.push((a, b));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn srdf_round_trip_and_reasons() {
        let mut acm = AllowedCollisionMatrix::new();
        acm.allow("b", "a", DisableReason::Adjacent);
        acm.allow("c", "d", DisableReason::Never);
        acm.allow("a", "b", DisableReason::Always); // first reason kept
        assert!(acm.is_allowed("a", "b") && acm.is_allowed("b", "a"));
        assert_eq!(acm.reason("b", "a"), Some(DisableReason::Adjacent));
        assert!(!acm.is_allowed("a", "c"));
        let text = acm.to_srdf_string("r", "test");
        let back = AllowedCollisionMatrix::from_srdf_str(&text, "t").unwrap();
        assert_eq!(back, acm);
    }

    #[test]
    fn bad_srdf_is_an_error() {
        for bad in [
            "<robot><disable_collisions link1=\"a\"/></robot>",
            "<robot><disable_collisions link1=\"a\" link2=\"b\"></robot",
            "<urdf/>",
            "",
        ] {
            let e = AllowedCollisionMatrix::from_srdf_str(bad, "my.srdf").unwrap_err();
            assert!(e.to_string().ends_with("my.srdf"), "{e}");
        }
    }
}
