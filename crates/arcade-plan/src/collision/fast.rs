//! The fast collision checker of the planner's inner loop: robot spheres
//! against scene primitives and against each other, several configurations
//! at once in SIMD lanes.
//!
//! # Why our own checker
//!
//! RRT-Connect spends almost all its time asking "is this configuration /
//! this short edge free?". The exact checker (parry3d, in the sibling
//! modules) answers with general shape-vs-shape queries, a few microseconds
//! each. This checker answers in well under a microsecond, the way VAMP does:
//! each link is a set of spheres ([`super::spheres`]) that covers its
//! collision geometry, so a sphere test that finds no contact proves the exact
//! geometry free too (**conservative**: it never misses a collision the exact
//! checker finds; it may report a few that are not there). The planner uses
//! this checker in its loop and re-validates the final path with the exact
//! one. The criterion bench `benches/collision.rs` measures both side by side.
//!
//! # How
//!
//! - **Kinematics** specialised for the chain: at construction the chain's
//!   fixed and held joints are folded into one constant transform per
//!   variable, and every link's spheres are moved into the frame of the
//!   variable that carries them. Forward kinematics is then one constant
//!   transform and one elementary rotation (about a principal axis where the
//!   URDF has one) or translation per variable, in `f32`, with a polynomial
//!   `sin`/`cos`, allocating nothing. The frames and the links' bounding
//!   spheres come first; the links are then tested from the chain's last
//!   one back (the gripper and wrist are where a configuration most often
//!   collides, so a lane's first hit comes sooner: over a table with the
//!   official meshes 1.2-1.35x the mixed rate, and a 7 % lower geometric
//!   mean plan time on 100 MBM problems, `mbm_bench` side by side; in
//!   chain order when contacts are reported). A sphere's world position is
//!   computed only when its link's bounding sphere touches something (and
//!   then per super-cluster and cluster, when one reaches something: a link
//!   of Fetch's official meshes has hundreds of spheres).
//! - **Tests**: closed-form sphere-vs-oriented-box, sphere-vs-oriented capped
//!   cylinder and sphere-vs-sphere. A hierarchy per link: its bounding sphere
//!   against the obstacle's bounding sphere, then against the obstacle, then
//!   super-clusters (runs of 8 clusters), then
//!   clusters of up to 8 neighbouring spheres (compact groups from recursive
//!   median splits along the longest extent), then the spheres. Obstacles a link can never reach (beyond the
//!   sum of the chain offsets from the first variable's origin) are dropped
//!   at construction. Scene meshes are replaced by the oriented box of their
//!   vertices (the mesh lies inside it). Lane results are bit masks (one
//!   compare + move-mask under AVX2 / AVX-512).
//! - **Fixed links** (those no variable moves, e.g. `base_link`, and the
//!   torso when the group holds it) are not spheres at all: their URDF
//!   primitives, placed in the base frame once, join the obstacles, so moving
//!   spheres are tested against the exact box / cylinder / sphere (tighter
//!   than spheres on both sides). Fixed mesh geometry joins as its spheres,
//!   in compact sets of up to 8 (one obstacle each, with its bounding
//!   sphere): Fetch's official base is 383 spheres, 48 obstacles.
//!   Fixed links against the scene are checked once, at construction
//!   ([`FastChecker::fixed_collisions`]); a collision there makes every
//!   configuration invalid.
//! - **Rigid groups as distance fields** (`collision::sdf`): the links of
//!   each variable (Fetch's torso with its held head), and the fixed links
//!   when they have a mesh, face a link of a later variable as one grid of
//!   lower bounds on the distance to their exact geometry (the shapes the
//!   exact checker tests, in the group's frame):
//!   the moving link's bound, super-clusters and clusters are each one lookup
//!   in the field's coarse level (cache-resident), clusters then one in the
//!   fine level, and spheres one each; the group's side has no sphere
//!   overshoot at all. The group holds the
//!   links not allowed to touch the moving link (one field per distinct
//!   set, cached per process). Fixed links of primitives only stay exact
//!   primitives (above). A moving group of primitives (the embedded Fetch's
//!   torso) used to face later links as sphere pairs, up to 64 per pair of
//!   clusters: its field took the fast checker from 0.22 to 1.33 M
//!   configurations per second on a bookshelf with `arm_with_torso`, and
//!   the MBM median of 120 problems from 9.5 to 6.8 ms (`mbm_bench --limit
//!   30 --tabletop 0`, same iterations).
//! - **Clearance tables** (`collision::table`): a moving link whose pose
//!   relative to such a group depends on at most three joints (Fetch's
//!   `shoulder_lift_link` and `upperarm_roll_link` by the torso) first looks
//!   its configuration up in a table over those joints, a bit per bin, set
//!   where the link is clear of the group in the whole bin (by the field, or
//!   by parry's exact distance where the field cannot tell); lanes in a clear
//!   bin skip the field. With the official meshes this took the rate over a
//!   table from 1.95 to 2.2-2.5 M configurations per second (mixed) and from
//!   3.4 to 4.8-5.0 (free), the spheres' false alarms on MBM worlds from
//!   11.1 % to 7.4 % of the free configurations, and the median of 100 MBM
//!   problems from 1.25 to 1.0 ms (`mbm_bench --no-clear-tables` side by
//!   side). [`FastOptions::clear_tables`] turns them off. Where a lookup's
//!   points all lie farther from the group's box than the radius asked
//!   about, the grid is not read at all (the box bound answers).
//! - **Pairs for the exact checker**: `FastChecker::flagged_pairs` lists
//!   the pairs (moving link and scene object, fixed link, a group's links, or
//!   another moving link) that the spheres flag at a configuration; the
//!   sphere model is conservative pair by pair, so the planning validator
//!   ([`crate::world::Confirmed`]) has the exact checker test only those.
//! - **Contacts proven without the exact checker**: before that, a cheaper
//!   pass tests each moving link's few inscribed spheres
//!   ([`super::spheres::LinkSpheres::inner`], inside the shape the exact
//!   checker tests by a millimetre) against the obstacles that are exact
//!   shapes (scene primitives, fixed links' primitives; not a mesh's box or
//!   spheres): one that meets such an obstacle proves the configuration in
//!   contact, and nothing goes to the exact checker. Most configurations a
//!   planner's trees reach into are deep in an obstacle: on 60
//!   MotionBenchMaker problems with the official meshes the exact checker
//!   confirmed about 660 000 contacts before and about 10 000 after. Where
//!   the proofs rarely succeed (over a table most flagged configurations are
//!   free), the pass is tried on one call in 32 only. Either way the answer
//!   is the exact checker's.
//! - **Self-collision**: every pair of links that can move relative to each
//!   other and is not in the allowed-collision list (the caller's list, e.g.
//!   [`super::AllowedCollisionMatrix`], plus the scene's
//!   `allowed_collisions`): bounding spheres, then cluster against bounding
//!   sphere, cluster against the other link's super-clusters (runs of 8
//!   clusters), cluster pairs, sphere pairs. Pairs that cannot move relative to each other (both fixed, or
//!   carried by the same variable) are never checked: their state is the same
//!   for every configuration.
//! - **SIMD across configurations**: one generic kernel over `L` lanes
//!   (`[f32; L]` arrays the compiler vectorises) compiled four ways: `L = 1`
//!   (scalar, [`StateValidator::is_valid`]), `L = 8` portable, `L = 8` under
//!   AVX2+FMA and `L = 16` under AVX-512F, chosen at run time with
//!   `is_x86_feature_detected!` (motion checks too default to the widest,
//!   [`Kernel::best_for_motions`]). Every kernel evaluates the same arithmetic
//!   per lane (no FMA contraction), and a lane's answer never depends on the
//!   other lanes, so all kernels give identical answers (tested).
//! - **Raked edge check** ([`StateValidator::is_motion_valid`]): the segment
//!   `a -> b` is cut into `n = ceil(max_k |b_k - a_k| / resolution)` steps
//!   (default resolution 0.05 rad, [`DEFAULT_RESOLUTION_RAD`]; both ends
//!   included; the points are [`EdgePoints`], the same for `b -> a`) and the
//!   `n + 1` points are dealt to the lanes so that the first round tests
//!   points spread along the whole edge (a collision anywhere is found in
//!   the first rounds), the later ones runs of neighbouring points (they
//!   mostly pass or fail the same bounds, so a call descends fewer of the
//!   hierarchies' levels than for points spread apart;
//!   [`EdgePoints::spread_first`]). [`FastChecker::is_motion_valid_confirmed`] does the same at a
//!   resolution the caller gives and hands every point the spheres flag to a
//!   confirming check (the exact one, in [`crate::world::Confirmed`]) instead
//!   of rejecting the edge.
//!
//! # Numerics
//!
//! Joint values are reduced to `[-pi, pi]` in `f64`, then everything is `f32`.
//! Round-off (about `1e-6` m on a 1 m arm) is covered by inflating every
//! robot sphere by [`FastOptions::padding_m`] (default 0.1 mm). A
//! configuration with a non-finite value, or a value beyond `+-1e4`, is
//! reported invalid; the wrong length is invalid too. Joint limits are the
//! planner's business, not this checker's.

use std::cell::RefCell;
use std::collections::HashSet;
use std::sync::atomic::{AtomicU64, Ordering};

use arcade_core::robot::{Geometry, JointKind};
use arcade_core::scene::{Scene, SceneShape};
use arcade_core::transform::Transform;
use arcade_core::{KinematicChain, Robot};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use thiserror::Error;

use super::EdgePoints;
use super::sdf::{Grid, GroupShape, Sdf, geometry_key};
use super::table::{ClearTable, Cover, ExactPair, TableJoint};

/// The links of a rigid group with mesh geometry, their shapes in the
/// group's frame (with cache descriptions), and the group's grid.
struct GroupFields {
    grid: Grid,
    per_link: Vec<(usize, Vec<GroupShape>, Vec<ShapeKey>)>,
}

/// A shape's description and pose (matrix bits) for the cache key of a field.
type ShapeKey = (String, [f64; 16]);
use super::spheres::{Sphere, SphereError, SphereModel, bounding_sphere};
use crate::validity::StateValidator;

/// Most chain variables the checker supports.
pub const MAX_DOF: usize = 16;
/// Most moving links (links with collision geometry that a variable moves).
pub const MAX_MOVING_LINKS: usize = 64;
/// Default edge resolution: the largest joint step between checked points (rad, or m for prismatic joints).
pub const DEFAULT_RESOLUTION_RAD: f64 = 0.05;
/// Default inflation of every robot sphere against `f32` round-off (m).
pub const DEFAULT_PADDING_M: f64 = 1e-4;
/// Least number of points of an edge spread along it in the first round of
/// the raked edge check (the motion kernel's lanes when more); the rest
/// follow in runs of neighbours ([`EdgePoints::spread_first`]). Against
/// every round spread (16 virtual lanes, [`EdgePoints::raked`]), in one
/// process, alternating (`mbm_bench`, 150 MotionBenchMaker box and table
/// problems with the official meshes, AVX2): the median per-problem plan
/// time ratio 0.94-0.96, the same iterations; see BENCHMARKS.md.
const SPREAD: usize = 8;
/// Lanes that the descent below a link's bound into a field tests one at a
/// time ([`FastChecker::field_lane`]) where no more than this many go on:
/// the lanes of a batch of unrelated configurations rarely need the same
/// clusters, and the descent in all lanes places every cluster and reads
/// the field in every lane for the one or two that need it. In one process,
/// alternating 40 rounds of `check_batch` over the `--rates` worlds with
/// the official meshes (AVX-512), two runs: 1.18-1.27x mixed and
/// 1.08-1.21x free with 2; 3 and 16 gave little more there, but a
/// motion's raked points are alike and go on together, and plans were no
/// faster with 4 and slower with 16 (`mbm_bench --repeat 3`, 100
/// problems, alternating).
const LANE_BY_LANE_MAX: u32 = 2;

/// Joint values beyond this magnitude are treated as invalid.
pub const MAX_ABS_JOINT_VALUE: f64 = 1e4;

/// Errors of building or querying the fast checker.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FastError {
    /// Sphere-model generation failed.
    #[error(transparent)]
    Spheres(#[from] SphereError),
    /// Kinematics failed.
    #[error(transparent)]
    Kinematics(#[from] arcade_core::Error),
    /// The chain has more variables than [`MAX_DOF`].
    #[error("chain '{group}' has {dof} variables; the fast checker supports at most {max}")]
    TooManyJoints {
        /// Group name.
        group: String,
        /// Its variables.
        dof: usize,
        /// The maximum.
        max: usize,
    },
    /// More moving links than [`MAX_MOVING_LINKS`].
    #[error("{count} moving links with geometry; the fast checker supports at most {max}")]
    TooManyLinks {
        /// Moving links with geometry.
        count: usize,
        /// The maximum.
        max: usize,
    },
    /// The sphere model does not belong to the robot.
    #[error("sphere model has {model} links but robot '{robot}' has {links}")]
    ModelMismatch {
        /// Robot name.
        robot: String,
        /// Links in the model.
        model: usize,
        /// Links of the robot.
        links: usize,
    },
    /// The scene is given in another frame than the chain's base.
    #[error("scene frame '{scene_frame}' is not the chain's base link '{base_link}'")]
    FrameMismatch {
        /// The scene's frame.
        scene_frame: String,
        /// The chain's base link.
        base_link: String,
    },
    /// A scene object has a bad pose or size.
    #[error("invalid scene object '{object}': {reason}")]
    InvalidObstacle {
        /// Object name.
        object: String,
        /// What is wrong.
        reason: String,
    },
    /// A link's collision geometry cannot be turned into a distance field.
    #[error("invalid collision geometry of link '{link}': {reason}")]
    LinkGeometry {
        /// Link name.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// An option is out of range.
    #[error("invalid option {name} = {value}: {reason}")]
    InvalidOption {
        /// Option name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
    /// Array lengths do not fit.
    #[error("{what}: expected {expected} values, found {found}")]
    DimensionMismatch {
        /// What was passed.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        found: usize,
    },
    /// The kernel needs CPU features this machine lacks.
    #[error("kernel {kernel:?} is not available on this CPU")]
    KernelUnavailable {
        /// The kernel asked for.
        kernel: Kernel,
    },
}

/// A compiled variant of the checking kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// One configuration at a time.
    Scalar,
    /// 8 lanes as plain arrays, compiled for the baseline CPU.
    Portable,
    /// 8 lanes compiled with AVX2 and FMA.
    Avx2,
    /// 16 lanes compiled with AVX-512F.
    Avx512,
}

impl Kernel {
    /// Configurations per call.
    pub fn lanes(self) -> usize {
        match self {
            Kernel::Scalar => 1,
            Kernel::Portable | Kernel::Avx2 => 8,
            Kernel::Avx512 => 16,
        }
    }

    /// Whether this CPU can run the kernel.
    pub fn is_available(self) -> bool {
        match self {
            Kernel::Scalar | Kernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            Kernel::Avx2 | Kernel::Avx512 => false,
        }
    }

    /// The kernel motion checks use by default: [`Kernel::best`], the
    /// widest. When every call's edge points were spread along the edge
    /// (before [`EdgePoints::spread_first`]), the lanes of one call needed
    /// different parts of the hierarchy, and with 16 lanes the union of what
    /// they need grows: while the distance fields' bounds were
    /// read lane by lane, AVX2 was the faster for motions. With the fields
    /// read by one gather instruction (AVX-512 gained 1.5x in rate, AVX2
    /// 1.2x), AVX-512 is, on the project's AVX-512 machine (`mbm_bench
    /// --repeat 3`, 400 MotionBenchMaker Fetch problems with the official
    /// meshes, alternating runs): median plan 1.15 / 1.17 ms against 1.23 /
    /// 1.24 ms with AVX2, median shortcut 4.0 / 4.1 against 4.8 ms, table-top
    /// plans 13 / 14 us against 16 us; the summed plan time of the 400 is 4 %
    /// higher (the bookshelves, 5 %).
    pub fn best_for_motions() -> Kernel {
        Kernel::best()
    }

    /// The widest available multi-lane kernel.
    pub fn best() -> Kernel {
        [Kernel::Avx512, Kernel::Avx2]
            .into_iter()
            .find(|k| k.is_available())
            .unwrap_or(Kernel::Portable)
    }

    /// All kernels this CPU can run.
    pub fn available() -> Vec<Kernel> {
        [
            Kernel::Scalar,
            Kernel::Portable,
            Kernel::Avx2,
            Kernel::Avx512,
        ]
        .into_iter()
        .filter(|k| k.is_available())
        .collect()
    }
}

/// Options of the fast checker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FastOptions {
    /// Edge resolution: largest joint step between checked points of a motion (rad; m for prismatic joints).
    pub resolution_rad: f64,
    /// Inflation of every robot sphere against `f32` round-off (m).
    pub padding_m: f64,
    /// Multi-lane kernel for batches and motions (`None`: [`Kernel::best`]
    /// for batches, [`Kernel::best_for_motions`] for motions).
    pub kernel: Option<Kernel>,
    /// Whether links that stay near a rigid group of links (Fetch's
    /// `shoulder_lift_link` by the torso) look up where they are clear of it
    /// in a table over the joints between them, before the group's distance
    /// field (see the module docs). The answers are as safe either way.
    pub clear_tables: bool,
}

impl Default for FastOptions {
    fn default() -> Self {
        Self {
            resolution_rad: DEFAULT_RESOLUTION_RAD,
            padding_m: DEFAULT_PADDING_M,
            kernel: None,
            clear_tables: true,
        }
    }
}

/// What a link was found touching ([`FastChecker::collisions`]).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Contact {
    /// The moving link.
    pub link: String,
    /// A scene object, a fixed link or another moving link.
    pub other: String,
}

/// Elementary motion of a variable (in its child frame).
#[derive(Clone, Copy, Debug)]
enum Motion {
    /// Rotation about +x, +y or +z (0, 1, 2) by `sign * q`.
    Principal { axis: u8, sign: f32 },
    /// Rotation about a unit axis.
    Axis([f32; 3]),
    /// Translation along a unit axis.
    Prismatic([f32; 3]),
}

#[derive(Clone, Copy, Debug)]
struct Var {
    /// `previous_frame_from_joint`, rotation row-major.
    rot: [f32; 9],
    trans: [f32; 3],
    rot_is_identity: bool,
    motion: Motion,
    /// Whether the value is an angle (reduced to [-pi, pi]).
    angular: bool,
}

#[derive(Clone, Copy, Debug)]
struct BoxObs {
    c: [f32; 3],
    /// Rows: the box axes in the base frame.
    rt: [f32; 9],
    h: [f32; 3],
    /// Radius of the bounding sphere (about `c`).
    br: f32,
}

#[derive(Clone, Copy, Debug)]
struct CylObs {
    c: [f32; 3],
    u: [f32; 3],
    r: f32,
    hl: f32,
    /// Radius of the bounding sphere (about `c`).
    br: f32,
}

#[derive(Clone, Copy, Debug)]
struct SphObs {
    c: [f32; 3],
    r: f32,
}

/// The distance field of a rigid group of links (fixed links, or links of one
/// variable) against a moving link (see [`super::sdf`]).
#[derive(Clone, Debug)]
struct SdfObs {
    /// The variable whose frame the field is in (`None`: the base frame).
    frame: Option<usize>,
    sdf: std::sync::Arc<Sdf>,
    /// The group's links, joined by `+`.
    name: String,
    /// The group's links (robot indices).
    members: Vec<Other>,
}

/// Up to [`CLUSTER_SIZE`] spheres of a fixed mesh link, one obstacle.
#[derive(Clone, Copy, Debug)]
struct SetObs {
    /// Bounding sphere.
    c: [f32; 3],
    br: f32,
    /// x, y, z, r; the first `n` are used.
    members: [[f32; 4]; CLUSTER_SIZE],
    n: usize,
}

/// What a pair's other side is, for the exact checker: a scene object (its
/// index in the scene) or a robot link (its index in the robot).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Other {
    Object(usize),
    Link(usize),
}

/// An obstacle's name and what it stands for.
#[derive(Clone, Debug)]
struct Source {
    name: String,
    other: Other,
    /// Whether the obstacle lies within the shape the exact checker tests
    /// (a scene primitive, a fixed link's primitive; not a mesh's box or
    /// spheres): a moving link's inscribed sphere meeting it proves contact.
    exact: bool,
}

#[derive(Clone, Debug)]
struct MovingLink {
    name: String,
    /// The link's index in the robot.
    link: usize,
    var: usize,
    /// Bounding sphere in the variable frame (padded).
    bound: [f32; 4],
    clusters: std::ops::Range<usize>,
    /// Super-clusters (ranges of clusters) of the link.
    supers: std::ops::Range<usize>,
    boxes: Vec<u32>,
    cyls: Vec<u32>,
    sphs: Vec<u32>,
    sets: Vec<u32>,
    /// Distance fields of rigid groups (their links are neither partners nor obstacles).
    sdfs: Vec<u32>,
    /// Per field of `sdfs`: where the link is clear of it, by the joints between them.
    tables: Vec<Option<std::sync::Arc<ClearTable>>>,
    /// Earlier moving links (other variable) to test against.
    partners: Vec<u32>,
    /// The link's inscribed spheres (see [`SphereModel`]'s `inner`), a range
    /// of [`FastChecker::inner`].
    inner: std::ops::Range<usize>,
    /// A sphere containing them, in the variable frame (radius 0: none).
    inner_bound: [f32; 4],
}

/// The fast sphere-based collision checker for one chain, robot and scene.
///
/// Build it once per scene; it is `Sync` and allocation-free per query
/// (scratch lives in a thread-local buffer that grows on first use).
#[derive(Clone, Debug)]
pub struct FastChecker {
    dof: usize,
    vars: Vec<Var>,
    links: Vec<MovingLink>,
    /// Link ranges per variable.
    var_links: Vec<std::ops::Range<usize>>,
    /// Moving spheres in their variable's frame: x, y, z, padded r.
    spheres: Vec<[f32; 4]>,
    clusters: Vec<Cluster>,
    /// Runs of [`SUPER_SIZE`] clusters (`spheres` holds the cluster range).
    supers: Vec<Cluster>,
    /// Inscribed spheres of the moving links in their variable's frame: x,
    /// y, z, r (not padded).
    inner: Vec<[f32; 4]>,
    boxes: Vec<BoxObs>,
    cyls: Vec<CylObs>,
    sphs: Vec<SphObs>,
    sets: Vec<SetObs>,
    sdfs: Vec<SdfObs>,
    /// What each obstacle of a kind stands for (its name, and the scene
    /// object or fixed link the exact checker knows it as).
    box_src: Vec<Source>,
    cyl_src: Vec<Source>,
    sph_src: Vec<Source>,
    set_src: Vec<Source>,
    /// A fingerprint of the robot, group and scene the checker was built
    /// for (see [`FastChecker::pairs_key`]).
    pairs_key: u64,
    fixed_collisions: Vec<Contact>,
    resolution: f64,
    kernel: Kernel,
    motion_kernel: Kernel,
    scratch_len: usize,
    /// How often the inscribed spheres proved a contact (see
    /// [`FastChecker::flagged_pairs`]).
    proofs: ProofStats,
}

/// Counts of [`FastChecker::flagged_pairs`]' calls, proof attempts and
/// proofs, shared by the threads using a checker (relaxed atomics; they
/// steer the time only, never an answer).
#[derive(Debug, Default)]
struct ProofStats {
    calls: AtomicU64,
    tries: AtomicU64,
    proven: AtomicU64,
}

impl Clone for ProofStats {
    fn clone(&self) -> Self {
        let get = |a: &AtomicU64| AtomicU64::new(a.load(Ordering::Relaxed));
        Self {
            calls: get(&self.calls),
            tries: get(&self.tries),
            proven: get(&self.proven),
        }
    }
}

impl ProofStats {
    /// Whether to try a proof on this call: always while fewer than
    /// [`PROOF_WARM_UP`] tries are counted or at least one in
    /// [`PROOF_PAYS`] succeeded; else on every [`PROOF_SAMPLE`]-th call
    /// (over a table most flagged configurations are free, and the proof
    /// pass would only add to the report pass).
    fn should_try(&self) -> bool {
        let calls = self.calls.fetch_add(1, Ordering::Relaxed);
        let tries = self.tries.load(Ordering::Relaxed);
        tries < PROOF_WARM_UP
            || self.proven.load(Ordering::Relaxed) * PROOF_PAYS >= tries
            || calls.is_multiple_of(PROOF_SAMPLE)
    }

    fn record(&self, proven: bool) {
        self.tries.fetch_add(1, Ordering::Relaxed);
        if proven {
            self.proven.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// Proof tries before their success rate decides (see [`ProofStats`]).
const PROOF_WARM_UP: u64 = 64;
/// A proof pass pays when at least one try in this many proves a contact.
const PROOF_PAYS: u64 = 4;
/// While they do not, one call in this many tries.
const PROOF_SAMPLE: u64 = 32;

fn to_f32_rot(r: &Matrix3<f64>) -> [f32; 9] {
    let mut o = [0.0f32; 9];
    for i in 0..3 {
        for j in 0..3 {
            o[i * 3 + j] = r[(i, j)] as f32;
        }
    }
    o
}

fn v3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn dist2_f64(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    (a - b).norm_squared()
}

/// A primitive in the base frame (f64), before conversion.
enum Prim {
    Box {
        pose: Transform,
        h: [f64; 3],
    },
    Cyl {
        pose: Transform,
        r: f64,
        hl: f64,
    },
    Sph {
        c: Vector3<f64>,
        r: f64,
    },
    /// Up to [`CLUSTER_SIZE`] spheres (a fixed mesh link's).
    Set(Vec<Sphere>),
}

impl Prim {
    /// Centre and radius of a sphere containing the primitive.
    fn bounding_sphere(&self) -> (Vector3<f64>, f64) {
        match self {
            Prim::Box { pose, h } => (pose.trans, Vector3::from(*h).norm()),
            Prim::Cyl { pose, r, hl } => (pose.trans, r.hypot(*hl)),
            Prim::Sph { c, r } => (*c, *r),
            Prim::Set(set) => bounding_sphere(set).map_or((Vector3::zeros(), 0.0), |b| {
                (Vector3::from(b.center), b.radius)
            }),
        }
    }

    /// Closed-form sphere test in f64 (construction-time checks).
    fn hits_sphere(&self, c: &Vector3<f64>, r: f64) -> bool {
        match self {
            Prim::Box { pose, h } => {
                let l = pose.rot.transpose() * (c - pose.trans);
                let e = |x: f64, hh: f64| (x.abs() - hh).max(0.0);
                let (ex, ey, ez) = (e(l.x, h[0]), e(l.y, h[1]), e(l.z, h[2]));
                ex * ex + ey * ey + ez * ez <= r * r
            }
            Prim::Cyl { pose, r: cr, hl } => {
                let l = pose.rot.transpose() * (c - pose.trans);
                let er = (l.x.hypot(l.y) - cr).max(0.0);
                let ea = (l.z.abs() - hl).max(0.0);
                er * er + ea * ea <= r * r
            }
            Prim::Sph { c: sc, r: sr } => dist2_f64(c, sc) <= (r + sr) * (r + sr),
            Prim::Set(set) => set
                .iter()
                .any(|s| dist2_f64(c, &Vector3::from(s.center)) <= (r + s.radius) * (r + s.radius)),
        }
    }
}

fn scene_prim(obj: &arcade_core::scene::SceneObject) -> Result<Prim, FastError> {
    let bad = |reason: String| FastError::InvalidObstacle {
        object: obj.name.clone(),
        reason,
    };
    let [w, x, y, z] = obj.orientation_wxyz;
    let qn = (w * w + x * x + y * y + z * z).sqrt();
    if !qn.is_finite() || qn < 1e-9 {
        return Err(bad(format!(
            "orientation {:?} is not a rotation",
            obj.orientation_wxyz
        )));
    }
    if obj.position.iter().any(|v| !v.is_finite()) {
        return Err(bad(format!("non-finite position {:?}", obj.position)));
    }
    let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
        .to_rotation_matrix()
        .into_inner();
    let pose = Transform {
        rot,
        trans: Vector3::from(obj.position),
    };
    let nonneg = |what: &str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(bad(format!("{what} = {v}")))
        }
    };
    Ok(match &obj.shape {
        SceneShape::Box { size } => Prim::Box {
            pose,
            h: [
                0.5 * nonneg("size x", size[0])?,
                0.5 * nonneg("size y", size[1])?,
                0.5 * nonneg("size z", size[2])?,
            ],
        },
        SceneShape::Cylinder { radius, length } => Prim::Cyl {
            pose,
            r: nonneg("radius", *radius)?,
            hl: 0.5 * nonneg("length", *length)?,
        },
        SceneShape::Sphere { radius } => Prim::Sph {
            c: pose.trans,
            r: nonneg("radius", *radius)?,
        },
        SceneShape::Mesh { vertices, .. } => {
            if vertices.is_empty() {
                return Err(bad("mesh without vertices".to_owned()));
            }
            let mut lo = Vector3::repeat(f64::INFINITY);
            let mut hi = Vector3::repeat(f64::NEG_INFINITY);
            for v in vertices {
                let p = Vector3::from(*v);
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(bad(format!("non-finite mesh vertex {v:?}")));
                }
                lo = lo.inf(&p);
                hi = hi.sup(&p);
            }
            let centre = 0.5 * (lo + hi);
            let h = 0.5 * (hi - lo);
            Prim::Box {
                pose: Transform {
                    rot,
                    trans: pose.transform_point(&centre),
                },
                h: [h.x, h.y, h.z],
            }
        }
    })
}

/// The exact primitives of a fixed link's shape (None: use its spheres).
fn link_prims(world_from_link: &Transform, shape: &arcade_core::robot::Shape) -> Option<Vec<Prim>> {
    let pose = world_from_link.mul(&shape.origin);
    match shape.geometry {
        Geometry::Box { size } => Some(vec![Prim::Box {
            pose,
            h: [0.5 * size[0], 0.5 * size[1], 0.5 * size[2]],
        }]),
        Geometry::Cylinder { radius, length } => Some(vec![Prim::Cyl {
            pose,
            r: radius,
            hl: 0.5 * length,
        }]),
        Geometry::Sphere { radius } => Some(vec![Prim::Sph {
            c: pose.trans,
            r: radius,
        }]),
        Geometry::Capsule { radius, length } => {
            let axis = pose.rot.column(2).into_owned();
            Some(vec![
                Prim::Cyl {
                    pose,
                    r: radius,
                    hl: 0.5 * length,
                },
                Prim::Sph {
                    c: pose.trans + axis * (0.5 * length),
                    r: radius,
                },
                Prim::Sph {
                    c: pose.trans - axis * (0.5 * length),
                    r: radius,
                },
            ])
        }
        Geometry::Mesh { .. } => None,
    }
}

fn principal(axis: &Vector3<f64>) -> Option<(u8, f32)> {
    for k in 0..3u8 {
        for s in [1.0f64, -1.0] {
            let mut e = Vector3::zeros();
            e[k as usize] = s;
            if (axis - e).norm() < 1e-12 {
                return Some((k, s as f32));
            }
        }
    }
    None
}

impl FastChecker {
    /// Builds the checker for `chain` of `robot` (spheres from `model`)
    /// against every object of `scene` (filter the scene first to leave
    /// objects out). `allowed` lists pairs that are never checked: two link
    /// names, or a link and a scene object; the scene's own
    /// `allowed_collisions` are added to it. Names that are neither are
    /// ignored (logged at debug level).
    pub fn new(
        robot: &Robot,
        chain: &KinematicChain,
        model: &SphereModel,
        scene: &Scene,
        allowed: &[(String, String)],
        options: &FastOptions,
    ) -> Result<Self, FastError> {
        if !(options.resolution_rad > 0.0) || !options.resolution_rad.is_finite() {
            return Err(FastError::InvalidOption {
                name: "resolution_rad",
                value: options.resolution_rad,
                reason: "must be positive and finite",
            });
        }
        if !(options.padding_m >= 0.0) || !options.padding_m.is_finite() {
            return Err(FastError::InvalidOption {
                name: "padding_m",
                value: options.padding_m,
                reason: "must be non-negative and finite",
            });
        }
        let kernel = options.kernel.unwrap_or_else(Kernel::best);
        if !kernel.is_available() {
            return Err(FastError::KernelUnavailable { kernel });
        }
        if model.links.len() != robot.links.len() {
            return Err(FastError::ModelMismatch {
                robot: robot.name.clone(),
                model: model.links.len(),
                links: robot.links.len(),
            });
        }
        if !scene.frame.is_empty() && scene.frame != chain.base_link {
            return Err(FastError::FrameMismatch {
                scene_frame: scene.frame.clone(),
                base_link: chain.base_link.clone(),
            });
        }
        let dof = chain.dof();
        if dof > MAX_DOF {
            return Err(FastError::TooManyJoints {
                group: chain.name.clone(),
                dof,
                max: MAX_DOF,
            });
        }
        let pad = options.padding_m;
        let allowed_set: HashSet<(&str, &str)> = allowed
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_str()))
            .chain(
                scene
                    .allowed_collisions
                    .iter()
                    .map(|[a, b]| (a.as_str(), b.as_str())),
            )
            .flat_map(|(a, b)| [(a, b), (b, a)])
            .collect();
        for (a, b) in allowed {
            for n in [a, b] {
                if robot.link_index(n).is_err() && !scene.objects.iter().any(|o| &o.name == n) {
                    tracing::debug!("allowed-collision entry names unknown '{n}'; ignored");
                }
            }
        }
        let is_allowed = |a: &str, b: &str| allowed_set.contains(&(a, b));

        // Link poses at q = 0 in the base frame.
        let mut full = vec![0.0; robot.joints.len()];
        let mut poses0 = vec![Transform::IDENTITY; robot.links.len()];
        chain.link_poses(robot, &vec![0.0; dof], &mut full, &mut poses0)?;
        let var_of_joint = |ji: usize| chain.joints().iter().position(|j| j.robot_joint == ji);
        // Nearest variable carrying each link.
        let link_var: Vec<Option<usize>> = (0..robot.links.len())
            .map(|mut l| {
                while let Some(ji) = robot.links.get(l).and_then(|x| x.parent_joint) {
                    if let Some(k) = var_of_joint(ji) {
                        return Some(k);
                    }
                    l = robot.joints[ji].parent;
                }
                None
            })
            .collect();
        let var_frame0: Vec<Transform> = chain
            .joints()
            .iter()
            .map(|j| poses0[robot.joints[j.robot_joint].child])
            .collect();
        let mut vars = Vec::with_capacity(dof);
        // Per variable, in f64, for the clearance tables.
        let mut table_joints: Vec<TableJoint> = Vec::with_capacity(dof);
        // Per variable: offset from the previous variable's frame, prismatic travel.
        let mut vars_f64: Vec<(Vector3<f64>, f64)> = Vec::with_capacity(dof);
        for (k, j) in chain.joints().iter().enumerate() {
            let prev = if k == 0 {
                Transform::IDENTITY
            } else {
                var_frame0[k - 1]
            };
            let pre = prev.inverse().mul(&var_frame0[k]);
            let axis = j.axis.normalize();
            let motion = match j.kind {
                JointKind::Prismatic => Motion::Prismatic(v3(&axis)),
                _ => match principal(&axis) {
                    Some((a, s)) => Motion::Principal { axis: a, sign: s },
                    None => Motion::Axis(v3(&axis)),
                },
            };
            let travel = if j.kind == JointKind::Prismatic {
                j.limits.lower.abs().max(j.limits.upper.abs())
            } else {
                0.0
            };
            vars_f64.push((
                pre.trans,
                if travel.is_finite() {
                    travel
                } else {
                    f64::INFINITY
                },
            ));
            table_joints.push(TableJoint {
                var: k,
                pre,
                axis,
                prismatic: j.kind == JointKind::Prismatic,
                lower: j.limits.lower,
                upper: j.limits.upper,
            });
            let rot = to_f32_rot(&pre.rot);
            let ident = rot == to_f32_rot(&Matrix3::identity());
            vars.push(Var {
                rot,
                trans: v3(&pre.trans),
                rot_is_identity: ident,
                motion,
                angular: j.kind != JointKind::Prismatic,
            });
        }

        // Obstacles: scene objects, then fixed links.
        // (primitive, name, owning fixed link, whether it is the exact shape)
        let mut prims: Vec<(Prim, String, Option<usize>, bool)> = Vec::new();
        for obj in &scene.objects {
            let exact = !matches!(obj.shape, SceneShape::Mesh { .. });
            prims.push((scene_prim(obj)?, obj.name.clone(), None, exact));
        }
        // Scene objects are known to the exact checker by their index in the scene.
        let source = |i: usize, name: &String, owner: &Option<usize>, exact: bool| Source {
            name: name.clone(),
            other: owner.map_or(Other::Object(i), Other::Link),
            exact,
        };
        let n_scene = prims.len();
        let mut fixed_collisions = Vec::new();
        for (li, link) in robot.links.iter().enumerate() {
            if link_var[li].is_some() || link.collision.is_empty() {
                continue;
            }
            let pose = poses0[li];
            // Fixed link vs scene: its spheres against each scene object.
            for (p, name, _, _) in prims.iter().take(n_scene) {
                let hit = model.links[li].spheres.iter().any(|s| {
                    let c = pose.transform_point(&Vector3::from(s.center));
                    p.hits_sphere(&c, s.radius)
                });
                if hit && !is_allowed(&link.name, name) {
                    fixed_collisions.push(Contact {
                        link: link.name.clone(),
                        other: name.clone(),
                    });
                }
            }
            let mut mesh = false;
            for shape in &link.collision {
                match link_prims(&pose, shape) {
                    Some(ps) => {
                        for p in ps {
                            // A capsule's pieces lie within it.
                            prims.push((p, link.name.clone(), Some(li), true));
                        }
                    }
                    None => mesh = true,
                }
            }
            if mesh {
                // Mesh shapes of fixed links: all the link's spheres (covering its primitives
                // too), in compact sets of up to CLUSTER_SIZE, each one obstacle.
                let mut placed = placed_spheres(&pose, &model.links[li].spheres);
                for g in compact_groups(&mut placed, CLUSTER_SIZE) {
                    prims.push((
                        Prim::Set(placed[g].to_vec()),
                        link.name.clone(),
                        Some(li),
                        false,
                    ));
                }
            }
        }
        let mut boxes = Vec::new();
        let mut cyls = Vec::new();
        let mut sphs = Vec::new();
        let mut sets = Vec::new();
        let (mut box_src, mut cyl_src, mut sph_src) = (Vec::new(), Vec::new(), Vec::new());
        let mut set_src = Vec::new();
        // Per prim: (kind, index).
        let mut prim_index = Vec::with_capacity(prims.len());
        for (pi, (p, name, owner, exact)) in prims.iter().enumerate() {
            match p {
                Prim::Box { pose, h } => {
                    prim_index.push((0u8, boxes.len() as u32));
                    boxes.push(BoxObs {
                        c: v3(&pose.trans),
                        rt: to_f32_rot(&pose.rot.transpose()),
                        h: [h[0] as f32, h[1] as f32, h[2] as f32],
                        br: ((h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt() * (1.0 + 1e-6) + 1e-5)
                            as f32,
                    });
                    box_src.push(source(pi, name, owner, *exact));
                }
                Prim::Cyl { pose, r, hl } => {
                    prim_index.push((1, cyls.len() as u32));
                    cyls.push(CylObs {
                        c: v3(&pose.trans),
                        u: v3(&pose.rot.column(2).into_owned()),
                        r: *r as f32,
                        hl: *hl as f32,
                        br: ((r * r + hl * hl).sqrt() * (1.0 + 1e-6) + 1e-5) as f32,
                    });
                    cyl_src.push(source(pi, name, owner, *exact));
                }
                Prim::Sph { c, r } => {
                    prim_index.push((2, sphs.len() as u32));
                    sphs.push(SphObs {
                        c: v3(c),
                        r: *r as f32,
                    });
                    sph_src.push(source(pi, name, owner, *exact));
                }
                Prim::Set(set) => {
                    let (bc, br) = p.bounding_sphere();
                    let mut members = [[0.0f32; 4]; CLUSTER_SIZE];
                    for (m, s) in members.iter_mut().zip(set) {
                        *m = [
                            s.center[0] as f32,
                            s.center[1] as f32,
                            s.center[2] as f32,
                            s.radius as f32,
                        ];
                    }
                    prim_index.push((3, sets.len() as u32));
                    sets.push(SetObs {
                        c: v3(&bc),
                        br: (br * (1.0 + 1e-6) + 1e-5) as f32,
                        members,
                        n: set.len().min(CLUSTER_SIZE),
                    });
                    set_src.push(source(pi, name, owner, *exact));
                }
            }
        }

        // Reach of each variable's frame origin from the first variable's
        // origin: the sum of the offsets between variables, plus the travel of
        // prismatic variables (unbounded ones: no pruning).
        let origin0 = vars_f64.first().map_or(Vector3::zeros(), |(t, _)| *t);
        let mut reach_before = Vec::with_capacity(dof);
        let mut acc = 0.0f64;
        for (k, (t, travel)) in vars_f64.iter().enumerate() {
            if k > 0 {
                acc += t.norm();
            }
            acc += travel;
            reach_before.push(acc);
        }

        // Moving links, ordered by variable.
        let mut order: Vec<usize> = (0..robot.links.len())
            .filter(|&li| link_var[li].is_some() && !model.links[li].spheres.is_empty())
            .collect();
        if order.len() > MAX_MOVING_LINKS {
            return Err(FastError::TooManyLinks {
                count: order.len(),
                max: MAX_MOVING_LINKS,
            });
        }
        order.sort_by_key(|&li| link_var[li]);
        let mut spheres = Vec::new();
        let mut clusters = Vec::new();
        let mut inner: Vec<[f32; 4]> = Vec::new();
        let mut supers = Vec::new();
        let mut sdfs: Vec<SdfObs> = Vec::new();
        let mut sdf_keys: Vec<u64> = Vec::new();
        let mut sdf_index: std::collections::HashMap<(u64, Option<usize>, Vec<usize>), usize> =
            std::collections::HashMap::new();
        let mut links: Vec<MovingLink> = Vec::with_capacity(order.len());
        // Rigid groups (moving ones; the fixed one with mesh geometry): per link, its
        // shapes in the group's frame (as the exact checker builds them), on one grid
        // per group (see `super::sdf`).
        let mut rigid: std::collections::HashMap<Option<usize>, GroupFields> =
            std::collections::HashMap::new();
        for group in std::iter::once(None).chain((0..dof).map(Some)) {
            let links_of: Vec<usize> = (0..robot.links.len())
                .filter(|&lj| link_var[lj] == group && !robot.links[lj].collision.is_empty())
                .collect();
            let has_mesh = links_of.iter().any(|&lj| {
                robot.links[lj]
                    .collision
                    .iter()
                    .any(|s| matches!(s.geometry, Geometry::Mesh { .. }))
            });
            // Fixed primitives stay exact obstacles (below); a moving group
            // gets its field whatever its geometry.
            if !has_mesh && group.is_none() {
                continue;
            }
            let group_from_base = match group {
                None => Transform::IDENTITY,
                Some(g) => var_frame0[g].inverse(),
            };
            let mut per_link = Vec::new();
            for &lj in &links_of {
                let lname = &robot.links[lj].name;
                let (mut shapes, mut items) = (Vec::new(), Vec::new());
                for shape in &robot.links[lj].collision {
                    let origin = group_from_base.mul(&poses0[lj]).mul(&shape.origin);
                    let (pose, part, _) = super::exact::link_shape(lname, &origin, &shape.geometry)
                        .map_err(|e| FastError::LinkGeometry {
                            link: lname.clone(),
                            reason: e.to_string(),
                        })?;
                    let mut m = [0.0f64; 16];
                    m[..9].copy_from_slice(origin.rot.as_slice());
                    m[9..12].copy_from_slice(origin.trans.as_slice());
                    items.push((format!("{:?}", shape.geometry), m));
                    let surface = part.as_trimesh().is_some();
                    shapes.push(GroupShape {
                        pose,
                        shape: part,
                        surface,
                    });
                }
                per_link.push((lj, shapes, items));
            }
            let all: Vec<&GroupShape> = per_link.iter().flat_map(|(_, s, _)| s).collect();
            let Some(grid) = Grid::around_refs(&all) else {
                continue;
            };
            rigid.insert(group, GroupFields { grid, per_link });
        }
        for &li in &order {
            let Some(k) = link_var[li] else { continue };
            let var_from_link = var_frame0[k].inverse().mul(&poses0[li]);
            let mut local = placed_spheres(&var_from_link, &model.links[li].spheres);
            let Some(b) = bounding_sphere(&local) else {
                continue;
            };
            let placed_inner = placed_spheres(&var_from_link, &model.links[li].inner);
            let istart = inner.len();
            inner.extend(placed_inner.iter().map(|s| {
                let [x, y, z] = s.center.map(|c| c as f32);
                [x, y, z, s.radius as f32]
            }));
            let inner_bound = bounding_sphere(&placed_inner).map_or([0.0; 4], |ib| {
                let [x, y, z] = ib.center.map(|c| c as f32);
                [x, y, z, (ib.radius * (1.0 + 1e-6) + 1e-5) as f32]
            });
            // Clusters: compact groups of up to CLUSTER_SIZE spheres (recursive median
            // splits along the longest extent).
            let groups = compact_groups(&mut local, CLUSTER_SIZE);
            let cstart = clusters.len();
            for group in groups.iter().map(|g| &local[g.clone()]) {
                let Some(cb) = bounding_sphere(group) else {
                    continue;
                };
                let s0 = spheres.len();
                for s in group {
                    spheres.push([
                        s.center[0] as f32,
                        s.center[1] as f32,
                        s.center[2] as f32,
                        (s.radius + pad) as f32,
                    ]);
                }
                clusters.push(Cluster {
                    bound: [
                        cb.center[0] as f32,
                        cb.center[1] as f32,
                        cb.center[2] as f32,
                        (cb.radius + 2.0 * pad + 1e-5) as f32,
                    ],
                    spheres: s0..spheres.len(),
                });
            }
            let name = robot.links[li].name.clone();
            // Reach: the link's bound stays within `reach` of the first
            // variable's origin (triangle inequality along the chain), so
            // obstacles beyond it are never tested.
            let reach = reach_before[k] + Vector3::from(b.center).norm() + b.radius + 1e-3;
            // Rigid groups with mesh geometry (the fixed links; the links of each earlier
            // variable) face this link as a distance field of their exact geometry.
            let mut in_field: HashSet<usize> = HashSet::new();
            let mut lsdf = Vec::new();
            for group in std::iter::once(None).chain((0..k).map(Some)) {
                let members: Vec<usize> = (0..robot.links.len())
                    .filter(|&lj| {
                        lj != li
                            && link_var[lj] == group
                            && !robot.links[lj].collision.is_empty()
                            && !is_allowed(&name, &robot.links[lj].name)
                    })
                    .collect();
                let has_mesh = members.iter().any(|&lj| {
                    robot.links[lj]
                        .collision
                        .iter()
                        .any(|s| matches!(s.geometry, Geometry::Mesh { .. }))
                });
                if !has_mesh && group.is_none() {
                    continue;
                }
                let Some(gf) = rigid.get(&group) else {
                    continue;
                };
                // One field per member link on the group's grid, then their union.
                let mut fields = Vec::new();
                let mut member_keys = Vec::new();
                for (lj, shapes, items) in &gf.per_link {
                    if !members.contains(lj) {
                        continue;
                    }
                    let key = geometry_key(items, &gf.grid);
                    let Some(f) = Sdf::cached(key, shapes, gf.grid) else {
                        continue;
                    };
                    fields.push(f);
                    member_keys.push((format!("{key:x}"), [0.0; 16]));
                }
                let key = geometry_key(&member_keys, &gf.grid);
                let Some(field) = Sdf::union(key, &fields) else {
                    continue;
                };
                let index = *sdf_index
                    .entry((key, group, members.clone()))
                    .or_insert_with(|| {
                        sdfs.push(SdfObs {
                            frame: group,
                            sdf: field,
                            name: members
                                .iter()
                                .map(|&lj| robot.links[lj].name.as_str())
                                .collect::<Vec<_>>()
                                .join("+"),
                            members: members.iter().map(|&lj| Other::Link(lj)).collect(),
                        });
                        sdf_keys.push(key);
                        sdfs.len() - 1
                    });
                lsdf.push(index as u32);
                in_field.extend(members);
            }
            let in_field_names: HashSet<&str> = in_field
                .iter()
                .map(|&lj| robot.links[lj].name.as_str())
                .collect();
            let (mut lb, mut lc, mut ls, mut lset) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for ((prim, oname, owner, _), &(kind, idx)) in prims.iter().zip(&prim_index) {
                if is_allowed(&name, oname) {
                    continue;
                }
                let (pc, pr) = prim.bounding_sphere();
                if (pc - origin0).norm() - pr > reach {
                    continue;
                }
                if owner.is_some_and(|o| o == li || in_field.contains(&o)) {
                    continue;
                }
                match kind {
                    0 => lb.push(idx),
                    1 => lc.push(idx),
                    2 => ls.push(idx),
                    _ => lset.push(idx),
                }
            }
            // Super-clusters: consecutive runs of SUPER_SIZE clusters (neighbours, as the
            // groups come out of the recursive splits in spatial order).
            let sstart = supers.len();
            for run in (cstart..clusters.len())
                .collect::<Vec<_>>()
                .chunks(SUPER_SIZE)
            {
                let (first, last) = (run[0], run[run.len() - 1] + 1);
                let members = &clusters[first..last];
                let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
                for c in members {
                    for d in 0..3 {
                        lo[d] = lo[d].min(c.bound[d] - c.bound[3]);
                        hi[d] = hi[d].max(c.bound[d] + c.bound[3]);
                    }
                }
                let mid = [0, 1, 2].map(|d| 0.5 * (f64::from(lo[d]) + f64::from(hi[d])));
                let r = members
                    .iter()
                    .map(|c| {
                        let d2: f64 = (0..3)
                            .map(|d| (f64::from(c.bound[d]) - mid[d]).powi(2))
                            .sum();
                        d2.sqrt() + f64::from(c.bound[3])
                    })
                    .fold(0.0f64, f64::max);
                supers.push(Cluster {
                    bound: [
                        mid[0] as f32,
                        mid[1] as f32,
                        mid[2] as f32,
                        (r * (1.0 + 1e-6) + 1e-5) as f32,
                    ],
                    spheres: first..last,
                });
            }
            let partners = links
                .iter()
                .enumerate()
                .filter(|(_, other)| {
                    other.var != k
                        && !is_allowed(&name, &other.name)
                        && !in_field_names.contains(other.name.as_str())
                })
                .map(|(i, _)| i as u32)
                .collect();
            links.push(MovingLink {
                name,
                link: li,
                var: k,
                bound: [
                    b.center[0] as f32,
                    b.center[1] as f32,
                    b.center[2] as f32,
                    // Twice the padding: the bound also absorbs the rounding of the sphere centres.
                    (b.radius + 2.0 * pad + 1e-5) as f32,
                ],
                clusters: cstart..clusters.len(),
                supers: sstart..supers.len(),
                boxes: lb,
                cyls: lc,
                sphs: ls,
                sets: lset,
                sdfs: lsdf,
                tables: Vec::new(),
                partners,
                inner: istart..inner.len(),
                inner_bound,
            });
        }
        // Clearance tables of each link against the fields it faces.
        for link in &mut links {
            link.tables = link
                .sdfs
                .iter()
                .map(|&fi| {
                    if !options.clear_tables {
                        return None;
                    }
                    let o = &sdfs[fi as usize];
                    let first = o.frame.map_or(0, |g| g + 1);
                    let joints = table_joints.get(first..=link.var)?;
                    let cover = Cover {
                        bound: link.bound,
                        clusters: clusters[link.clusters.clone()]
                            .iter()
                            .map(|c| (c.bound, spheres[c.spheres.clone()].to_vec()))
                            .collect(),
                    };
                    // The link's shapes in its variable's frame, the group's in its own.
                    let var_from_link = var_frame0[link.var].inverse().mul(&poses0[link.link]);
                    let lname = &robot.links[link.link].name;
                    let link_key = {
                        use std::hash::{Hash, Hasher};
                        let mut h = std::collections::hash_map::DefaultHasher::new();
                        for shape in &robot.links[link.link].collision {
                            let origin = var_from_link.mul(&shape.origin);
                            format!("{:?}", shape.geometry).hash(&mut h);
                            for v in origin.rot.iter().chain(origin.trans.iter()) {
                                v.to_bits().hash(&mut h);
                            }
                        }
                        h.finish()
                    };
                    let exact = || {
                        let mut link_shapes = Vec::new();
                        for shape in &robot.links[link.link].collision {
                            let origin = var_from_link.mul(&shape.origin);
                            let (pose, part, _) =
                                super::exact::link_shape(lname, &origin, &shape.geometry).ok()?;
                            link_shapes.push((pose, part));
                        }
                        let group = rigid
                            .get(&o.frame)?
                            .per_link
                            .iter()
                            .filter(|(lj, _, _)| o.members.contains(&Other::Link(*lj)))
                            .flat_map(|(_, shapes, _)| {
                                shapes.iter().map(|s| (s.pose, s.shape.clone()))
                            })
                            .collect();
                        Some(ExactPair {
                            link: link_shapes,
                            group,
                        })
                    };
                    let t = ClearTable::cached(
                        (sdf_keys[fi as usize], link_key),
                        &o.sdf,
                        joints,
                        &cover,
                        exact,
                    )?;
                    tracing::debug!(
                        "clearance table of {} against {}: {:.1} % of bins clear, delta {:.1} mm",
                        link.name,
                        o.name,
                        100.0 * t.clear_share(),
                        1e3 * t.delta_m()
                    );
                    Some(t)
                })
                .collect();
        }
        let mut var_links = vec![0..0; dof];
        for (k, range) in var_links.iter_mut().enumerate() {
            let s = links.iter().position(|l| l.var == k).unwrap_or(links.len());
            let e = links.iter().rposition(|l| l.var == k).map_or(s, |e| e + 1);
            *range = s..e;
        }
        let scratch_len =
            12 * dof + 3 * spheres.len() + 3 * (clusters.len() + supers.len()) + 3 * links.len();
        Ok(Self {
            dof,
            vars,
            links,
            var_links,
            spheres,
            clusters,
            supers,
            inner,
            boxes,
            cyls,
            sphs,
            sets,
            sdfs,
            box_src,
            cyl_src,
            sph_src,
            set_src,
            pairs_key: pairs_key(robot, chain, scene),
            fixed_collisions,
            resolution: options.resolution_rad,
            kernel,
            motion_kernel: options.kernel.unwrap_or_else(Kernel::best_for_motions),
            scratch_len,
            proofs: ProofStats::default(),
        })
    }

    /// The multi-lane kernel used by [`Self::check_batch`].
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The multi-lane kernel used by motion checks.
    pub fn motion_kernel(&self) -> Kernel {
        self.motion_kernel
    }

    /// The edge resolution (rad).
    pub fn resolution_rad(&self) -> f64 {
        self.resolution
    }

    /// Number of moving-link spheres.
    pub fn moving_sphere_count(&self) -> usize {
        self.spheres.len()
    }

    /// Number of obstacle primitives (scene objects and fixed-link shapes).
    pub fn obstacle_count(&self) -> usize {
        self.boxes.len() + self.cyls.len() + self.sphs.len() + self.sets.len()
    }

    /// Number of (moving link, obstacle primitive) pairs tested per
    /// configuration (after the allowed list and reach pruning).
    pub fn link_obstacle_pair_count(&self) -> usize {
        self.links
            .iter()
            .map(|l| l.boxes.len() + l.cyls.len() + l.sphs.len() + l.sets.len())
            .sum()
    }

    /// Number of self-collision link pairs checked.
    pub fn self_pair_count(&self) -> usize {
        self.links.iter().map(|l| l.partners.len()).sum()
    }

    /// Fixed links found touching scene objects at construction (if any,
    /// every configuration is invalid).
    pub fn fixed_collisions(&self) -> &[Contact] {
        &self.fixed_collisions
    }

    /// Whether each configuration of `qs` (`out.len()` rows of
    /// [`StateValidator::dof`] values) is collision-free, with the
    /// checker's multi-lane kernel.
    pub fn check_batch(&self, qs: &[f64], out: &mut [bool]) -> Result<(), FastError> {
        self.check_batch_with(self.kernel, qs, out)
    }

    /// [`Self::check_batch`] with a chosen kernel.
    pub fn check_batch_with(
        &self,
        kernel: Kernel,
        qs: &[f64],
        out: &mut [bool],
    ) -> Result<(), FastError> {
        if !kernel.is_available() {
            return Err(FastError::KernelUnavailable { kernel });
        }
        if qs.len() != out.len() * self.dof {
            return Err(FastError::DimensionMismatch {
                what: "batch of configurations (out.len() * dof)",
                expected: out.len() * self.dof,
                found: qs.len(),
            });
        }
        let dof = self.dof;
        let lanes = kernel.lanes();
        for (ci, chunk) in out.chunks_mut(lanes).enumerate() {
            let base = ci * lanes * dof;
            let get = |lane: usize| -> Option<&[f64]> {
                (lane < chunk.len()).then(|| &qs[base + lane * dof..base + (lane + 1) * dof])
            };
            let hit = self.run_kernel(kernel, &get, false);
            for (l, o) in chunk.iter_mut().enumerate() {
                *o = hit & (1u32 << l) == 0;
            }
        }
        Ok(())
    }

    /// The raked check of the segment `a -> b` at `resolution_rad` (its
    /// [`EdgePoints`], both ends included, whatever the checker's own edge
    /// resolution), where the sphere model is not the last word: each point
    /// it flags (a possible contact, or a value the kernel cannot take) is
    /// passed to `confirm`, and the motion is valid when every flagged point
    /// is confirmed free. It stops at the first point `confirm` rejects.
    /// Points the sphere model passes are free of the exact geometry too (it
    /// is conservative), so with an exact `confirm` the answer is the exact
    /// checker's on every point at that resolution
    /// ([`crate::world::Confirmed`]). False for ends of the wrong length or
    /// with non-finite values, and for a resolution that is not positive.
    pub fn is_motion_valid_confirmed(
        &self,
        a: &[f64],
        b: &[f64],
        resolution_rad: f64,
        confirm: &mut dyn FnMut(&[f64]) -> bool,
    ) -> bool {
        self.rake(
            a,
            b,
            resolution_rad,
            false,
            false,
            &mut |points, mut flagged| {
                while flagged != 0 {
                    let lane = flagged.trailing_zeros() as usize;
                    flagged &= flagged - 1;
                    if !confirm(&points[lane][..self.dof]) {
                        return false;
                    }
                }
                true
            },
        )
    }

    /// Whether the motion `a -> b` passes the sphere model at every point
    /// at `resolution_rad` (the raked check, stopping at the first flagged
    /// point): [`StateValidator::is_motion_valid`] at another resolution.
    pub fn is_motion_valid_at(&self, a: &[f64], b: &[f64], resolution_rad: f64) -> bool {
        self.rake(a, b, resolution_rad, true, false, &mut |_, _| false)
    }

    /// [`is_motion_valid_at`](Self::is_motion_valid_at) where the caller
    /// found the far end `b` valid (`self.is_valid(b)`), which is then not
    /// tested again. The same answer for such a `b`.
    pub(crate) fn is_motion_valid_at_far_passed(
        &self,
        a: &[f64],
        b: &[f64],
        resolution_rad: f64,
    ) -> bool {
        self.rake(a, b, resolution_rad, true, true, &mut |_, _| false)
    }

    /// [`is_motion_valid_confirmed`](Self::is_motion_valid_confirmed) with
    /// this checker's contact proofs first: of each round's flagged points,
    /// the inscribed spheres try to prove a contact at every one (see
    /// [`flagged_pairs`](Self::flagged_pairs)) before `confirm` gets any, so
    /// that a blocked motion stops at a proven point instead of confirming
    /// the false alarms before it. `confirm(q, proof_tried)` is told whether
    /// the proof was tried at `q` (and failed), so that it need not try it
    /// again. The answer is `is_motion_valid_confirmed`'s with a `confirm`
    /// that finds every contact a proof finds (the exact checker does).
    /// With `far_end_passed` the far end `b` is not tested: the caller found
    /// it valid the way `confirm` would.
    pub(crate) fn is_motion_valid_proving(
        &self,
        a: &[f64],
        b: &[f64],
        resolution_rad: f64,
        far_end_passed: bool,
        confirm: &mut dyn FnMut(&[f64], bool) -> bool,
    ) -> bool {
        self.rake(
            a,
            b,
            resolution_rad,
            false,
            far_end_passed,
            &mut |points, flagged| {
                let tried = flagged != 0 && self.proofs.should_try();
                let mut rest = flagged;
                while tried && rest != 0 {
                    let lane = rest.trailing_zeros() as usize;
                    rest &= rest - 1;
                    let proven = self.proves_contact_at(&points[lane][..self.dof]);
                    self.proofs.record(proven);
                    if proven {
                        return false;
                    }
                }
                let mut rest = flagged;
                while rest != 0 {
                    let lane = rest.trailing_zeros() as usize;
                    rest &= rest - 1;
                    if !confirm(&points[lane][..self.dof], tried) {
                        return false;
                    }
                }
                true
            },
        )
    }

    /// Whether the inscribed spheres prove a contact at `q` (see
    /// [`proves_contact`](Self::proves_contact)); false for a malformed `q`.
    fn proves_contact_at(&self, q: &[f64]) -> bool {
        let mut lanes = [[0.0f64; 16]; MAX_DOF];
        if q.len() != self.dof || !fill_lane(&mut lanes, 0, Some(q)) {
            return false;
        }
        with_scratch(self.scratch_len, |scratch| {
            self.proves_contact(&lanes, scratch.as_chunks_mut::<1>().0)
        })
    }

    /// The raked edge check: the points of `a -> b` at `resolution` dealt to
    /// the lanes, the first round's spread along the whole edge, the
    /// others' in runs of neighbours ([`EdgePoints::spread_first`]);
    /// `on_flagged(points, flagged)` decides each round the kernel
    /// flags points in (`flagged`: a bit per lane; `points[lane]`: that
    /// lane's point, its first `dof` values), false rejecting the motion. With `any`, the kernel
    /// stops at the first flagged lane of a round (the others' bits are then
    /// incomplete): only right when `on_flagged` rejects every point. With
    /// `far_end_passed`, the far end `b` is left out: the caller found it
    /// valid (with the answer this check would give it).
    fn rake(
        &self,
        a: &[f64],
        b: &[f64],
        resolution: f64,
        any: bool,
        far_end_passed: bool,
        on_flagged: &mut dyn FnMut(&RakeRound, u32) -> bool,
    ) -> bool {
        let dof = self.dof;
        if a.len() != dof || b.len() != dof {
            return false;
        }
        let Some(edge) = EdgePoints::new(a, b, resolution) else {
            return false;
        };
        let lanes = self.motion_kernel.lanes();
        // The order (`EdgePoints::spread_first`): a kernel call's worth of
        // points spread along the edge (at least SPREAD: 8 calls with the
        // scalar kernel), where a blocked motion is most often found, then
        // the others from `a` on, consecutive entries filling the kernel's
        // lanes. Neighbours 0.01 rad apart mostly pass or fail the same
        // bounds, so a call of them descends the hierarchies about as far as
        // one lane does, where points spread apart need the union of their
        // descents. The answer does not depend on the kernel or the order.
        let far = edge.steps();
        let mut order = edge
            .spread_first(lanes.max(SPREAD))
            .filter(move |&i| !(far_end_passed && i == far));
        let mut buf = [[0.0f64; MAX_DOF]; 16];
        loop {
            let mut used = 0u32;
            for (lane, slot) in buf.iter_mut().enumerate().take(lanes) {
                let Some(i) = order.next() else { break };
                edge.point(i, &mut slot[..dof]);
                used |= 1 << lane;
            }
            if used == 0 {
                break;
            }
            let get = |lane: usize| -> Option<&[f64]> {
                (lane < 16 && (used >> lane) & 1 != 0).then(|| &buf[lane][..dof])
            };
            let flagged = self.run_kernel(self.motion_kernel, &get, any) & used;
            if flagged != 0 && !on_flagged(&buf, flagged) {
                return false;
            }
        }
        true
    }

    /// The fingerprint of the robot, group and scene (see [`pairs_key`]).
    pub(crate) fn pairs_key(&self) -> u64 {
        self.pairs_key
    }

    /// Every (moving link, other) pair the sphere model flags at `q`, one at
    /// a time: `visit(link, others)` gets the moving link (its index in the
    /// robot) and what the flagged obstacle stands for (one scene object or
    /// fixed link; the links of a rigid group's distance field; another
    /// moving link), and returns true to stop (a contact confirmed). Returns
    /// whether it stopped at a contact: a visit returned true, or, before any
    /// visit, the moving links' inscribed spheres proved a contact with an
    /// obstacle that is an exact shape (a scene primitive, a fixed link's
    /// primitive; see the module docs), which the exact checker would find
    /// too; `None` when `q` is malformed or a fixed link touches the scene
    /// (every configuration is then in collision).
    ///
    /// The sphere model is conservative pair by pair: a pair it does not
    /// flag is free of the exact geometry too, so the exact checker need
    /// only decide the pairs visited here ([`crate::world::Confirmed`]).
    /// Pairs that cannot move relative to each other are never visited.
    ///
    /// With `try_proof` false the proof is not tried (the caller tried it at
    /// `q` already, [`is_motion_valid_proving`](Self::is_motion_valid_proving)).
    pub(crate) fn flagged_pairs(
        &self,
        q: &[f64],
        try_proof: bool,
        visit: &mut dyn FnMut(usize, &[Other]) -> bool,
    ) -> Option<bool> {
        let mut lanes = [[0.0f64; 16]; MAX_DOF];
        if q.len() != self.dof
            || !fill_lane(&mut lanes, 0, Some(q))
            || !self.fixed_collisions.is_empty()
        {
            return None;
        }
        let mut stopped = false;
        with_scratch(self.scratch_len, |scratch| {
            let (chunks, _) = scratch.as_chunks_mut::<1>();
            // A contact the inscribed spheres prove needs no exact test
            // (most configurations a planner's trees reach into are deep in
            // an obstacle), and their pass is cheaper than the report pass.
            if try_proof && self.proofs.should_try() {
                let proven = self.proves_contact(&lanes, chunks);
                self.proofs.record(proven);
                if proven {
                    stopped = true;
                    return;
                }
            }
            let mut hit = 0u32;
            self.run::<1, true, 0>(&lanes, &mut hit, false, chunks, &mut |li, _, others| {
                stopped = visit(self.links[li].link, others);
                stopped
            });
        });
        Some(stopped)
    }

    /// Every (moving link, other) contact at `q`, for diagnostics and for
    /// building allowed-collision lists (scalar, allocates).
    pub fn collisions(&self, q: &[f64]) -> Result<Vec<Contact>, FastError> {
        if q.len() != self.dof {
            return Err(FastError::DimensionMismatch {
                what: "configuration",
                expected: self.dof,
                found: q.len(),
            });
        }
        let mut lanes = [[0.0f64; 16]; MAX_DOF];
        let mut hit = 0u32;
        if !fill_lane(&mut lanes, 0, Some(q)) {
            return Ok(vec![Contact {
                link: String::new(),
                other: "non-finite configuration".to_owned(),
            }]);
        }
        let mut out = Vec::new();
        let mut scratch = vec![[0.0f32; 1]; self.scratch_len];
        self.run::<1, true, 0>(
            &lanes,
            &mut hit,
            false,
            &mut scratch,
            &mut |li, other, _| {
                out.push(Contact {
                    link: self.links[li].name.clone(),
                    other: other.to_owned(),
                });
                false
            },
        );
        out.sort();
        out.dedup();
        out.extend(self.fixed_collisions.iter().cloned());
        Ok(out)
    }

    /// Runs one call of `kernel` on the configurations `get(lane)` (None: unused lane).
    /// Returns a bit mask: bit `l` set when lane `l` is in collision (unused lanes: set).
    /// With `any`, only "no lane collides" (no bit of a used lane set) is exact.
    fn run_kernel<'a>(
        &self,
        kernel: Kernel,
        get: &dyn Fn(usize) -> Option<&'a [f64]>,
        any: bool,
    ) -> u32 {
        let lanes = kernel.lanes();
        let mut q = [[0.0f64; 16]; MAX_DOF];
        let mut hit = u32::MAX;
        for lane in 0..lanes {
            if fill_lane(&mut q, lane, get(lane)) {
                hit &= !(1u32 << lane);
            }
        }
        if !self.fixed_collisions.is_empty() || hit == u32::MAX {
            return u32::MAX;
        }
        with_scratch(self.scratch_len * lanes, |scratch| {
            self.dispatch(kernel, &q, hit, any, scratch)
        })
    }

    fn dispatch(&self, kernel: Kernel, q: &Lanes, hit: u32, any: bool, scratch: &mut [f32]) -> u32 {
        match kernel {
            Kernel::Scalar => self.lanes_generic::<1, 0>(q, hit, any, scratch),
            Kernel::Portable => self.lanes_generic::<8, 0>(q, hit, any, scratch),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a kernel is only run after `Kernel::is_available` found
            // AVX2 and FMA on this CPU (checked in `new` and `check_batch_with`).
            Kernel::Avx2 => unsafe { self.lanes_avx2(q, hit, any, scratch) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above, AVX-512F was detected.
            Kernel::Avx512 => unsafe { self.lanes_avx512(q, hit, any, scratch) },
            #[cfg(not(target_arch = "x86_64"))]
            Kernel::Avx2 | Kernel::Avx512 => self.lanes_generic::<8, 0>(q, hit, any, scratch),
        }
    }

    #[inline(always)]
    fn lanes_generic<const L: usize, const W: u8>(
        &self,
        q: &Lanes,
        hit: u32,
        any: bool,
        scratch: &mut [f32],
    ) -> u32 {
        let full = lane_mask::<L>();
        let mut h = hit & full;
        let (chunks, _) = scratch.as_chunks_mut::<L>();
        if chunks.len() < self.scratch_len {
            return u32::MAX;
        }
        self.run::<L, false, W>(q, &mut h, any, chunks, &mut |_, _, _| false);
        h | !full
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn lanes_avx2(&self, q: &Lanes, hit: u32, any: bool, scratch: &mut [f32]) -> u32 {
        self.lanes_generic::<8, 1>(q, hit, any, scratch)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn lanes_avx512(&self, q: &Lanes, hit: u32, any: bool, scratch: &mut [f32]) -> u32 {
        self.lanes_generic::<16, 2>(q, hit, any, scratch)
    }

    /// The kernel: FK fused with the tests. Bit `l` of `hit` starts set for
    /// unused or invalid lanes and ends set for lanes in collision. With
    /// `REPORT` (one lane), every contact is pushed to `report` and nothing
    /// exits early. With `any`, it returns as soon as one lane collides (the
    /// other lanes' bits are then incomplete): raked motions need no more.
    #[inline(always)]
    fn run<const L: usize, const REPORT: bool, const W: u8>(
        &self,
        q: &Lanes,
        hit: &mut u32,
        any: bool,
        scratch: &mut [[f32; L]],
        report: &mut dyn FnMut(usize, &str, &[Other]) -> bool,
    ) {
        let (frames, rest) = scratch.split_at_mut(12 * self.dof);
        let (world, rest) = rest.split_at_mut(3 * self.spheres.len());
        let (cworld, rest) = rest.split_at_mut(3 * (self.clusters.len() + self.supers.len()));
        let bounds = &mut rest[..3 * self.links.len()];
        let mut ws = World {
            frames,
            world,
            cworld,
            sdone: [0; CACHED_CLUSTERS / 64],
            udone: [0; CACHED_CLUSTERS / 64 / SUPER_SIZE],
            cdone: 0,
            gdone: 0,
        };
        let full = lane_mask::<L>();
        let initial = *hit;
        // Kinematics first: every variable's frame and every link's bound.
        let mut f = [[0.0f32; L]; 12];
        for (k, var) in self.vars.iter().enumerate() {
            advance_frame::<L>(&mut f, k, var, &q[k]);
            ws.frames[12 * k..12 * k + 12].copy_from_slice(&f);
            for li in self.var_links[k].clone() {
                let link = &self.links[li];
                let b = xform::<L>(&f, link.bound[0], link.bound[1], link.bound[2]);
                bounds[3 * li] = b[0];
                bounds[3 * li + 1] = b[1];
                bounds[3 * li + 2] = b[2];
            }
        }
        // Then the tests, the last links of the chain first (where a
        // configuration most often collides, so the first hit comes
        // sooner); in chain order when reporting, so that contacts are
        // listed in the same order as before.
        let n = self.links.len();
        for step in 0..n {
            let li = if REPORT { step } else { n - 1 - step };
            let link = &self.links[li];
            let b = [bounds[3 * li], bounds[3 * li + 1], bounds[3 * li + 2]];
            // Scene objects and fixed links.
            if !self.obstacles::<L, REPORT, W, BoxObs>(
                li,
                (&link.boxes, &self.boxes, &self.box_src),
                &b,
                (hit, initial, any),
                &mut ws,
                report,
            ) {
                return;
            }
            if !self.obstacles::<L, REPORT, W, CylObs>(
                li,
                (&link.cyls, &self.cyls, &self.cyl_src),
                &b,
                (hit, initial, any),
                &mut ws,
                report,
            ) {
                return;
            }
            if !self.obstacles::<L, REPORT, W, SphObs>(
                li,
                (&link.sphs, &self.sphs, &self.sph_src),
                &b,
                (hit, initial, any),
                &mut ws,
                report,
            ) {
                return;
            }
            if !self.obstacles::<L, REPORT, W, SetObs>(
                li,
                (&link.sets, &self.sets, &self.set_src),
                &b,
                (hit, initial, any),
                &mut ws,
                report,
            ) {
                return;
            }
            // Rigid groups as distance fields: bound, clusters, spheres.
            for (&fi, table) in link.sdfs.iter().zip(&link.tables) {
                let o = &self.sdfs[fi as usize];
                // Lanes in a clear bin of the link's table skip the field.
                let open = match table {
                    Some(t) => full & !t.clear_lanes::<L>(&q[..]),
                    None => full,
                };
                if !needs::<REPORT>(open, *hit) {
                    continue;
                }
                let g = o.frame;
                let frame: Option<[[f32; L]; 12]> = g.and_then(|g| {
                    ws.frames
                        .get(12 * g..12 * g + 12)
                        .and_then(|f| <[[f32; L]; 12]>::try_from(f).ok())
                });
                // The link's bound and its clusters against the coarse level
                // first (it stays in the cache), then the fine one.
                let m = open
                    & pack::<L, W>(&sdf_lanes::<L, true, W>(
                        o,
                        frame.as_ref(),
                        &b[0],
                        &b[1],
                        &b[2],
                        link.bound[3],
                    ));
                if !needs::<REPORT>(m, *hit) {
                    continue;
                }
                let before = *hit;
                let act = m & !*hit;
                if !REPORT && L > 1 && act.count_ones() <= LANE_BY_LANE_MAX {
                    // Few lanes go on: one at a time, from their own frames.
                    let mut rest = act;
                    while rest != 0 {
                        let l = rest.trailing_zeros() as usize;
                        rest &= rest - 1;
                        if self.field_lane::<L>(li, o, ws.frames, l) {
                            *hit |= 1 << l;
                        }
                    }
                } else {
                    self.field_lanes::<L, REPORT, W>(li, o, frame.as_ref(), m, hit, &mut ws);
                }
                if REPORT && *hit & 1 != 0 && before & 1 == 0 {
                    if report(li, &o.name, &o.members) {
                        *hit = full;
                        return;
                    }
                    *hit &= !1;
                } else if *hit == full || (any && *hit & !initial != 0) {
                    return;
                }
            }
            // Self-collision against earlier links of other variables.
            for &pi in &link.partners {
                let pi = pi as usize;
                let other = &self.links[pi];
                let pb = [&bounds[3 * pi], &bounds[3 * pi + 1], &bounds[3 * pi + 2]];
                let m =
                    pair_test::<L, W>([&b[0], &b[1], &b[2]], pb, link.bound[3] + other.bound[3]);
                if !needs::<REPORT>(m, *hit) {
                    continue;
                }
                self.ensure_clusters(li, &mut ws);
                self.ensure_clusters(pi, &mut ws);
                let before = *hit;
                for ci in link.clusters.clone() {
                    let cr = self.clusters[ci].bound[3];
                    let cv = [
                        ws.cworld[3 * ci],
                        ws.cworld[3 * ci + 1],
                        ws.cworld[3 * ci + 2],
                    ];
                    let ca = [&cv[0], &cv[1], &cv[2]];
                    let mc = m & pair_test::<L, W>(ca, pb, cr + other.bound[3]);
                    if !needs::<REPORT>(mc, *hit) {
                        continue;
                    }
                    let one = other.supers.len() == 1;
                    for sj in other.supers.clone() {
                        let ms = if one {
                            mc
                        } else {
                            let o = 3 * (self.clusters.len() + sj);
                            let sb = [&ws.cworld[o], &ws.cworld[o + 1], &ws.cworld[o + 2]];
                            mc & pair_test::<L, W>(ca, sb, cr + self.supers[sj].bound[3])
                        };
                        if !needs::<REPORT>(ms, *hit) {
                            continue;
                        }
                        for cj in self.supers[sj].spheres.clone() {
                            let crj = self.clusters[cj].bound[3];
                            let cb = [
                                &ws.cworld[3 * cj],
                                &ws.cworld[3 * cj + 1],
                                &ws.cworld[3 * cj + 2],
                            ];
                            let mcc = ms & pair_test::<L, W>(ca, cb, cr + crj);
                            if !needs::<REPORT>(mcc, *hit) {
                                continue;
                            }
                            self.ensure_cluster(li, ci, &mut ws);
                            self.ensure_cluster(pi, cj, &mut ws);
                            let mut acc = [f32::INFINITY; L];
                            for si in self.clusters[ci].spheres.clone() {
                                let r = self.spheres[si][3];
                                let sa = [
                                    &ws.world[3 * si],
                                    &ws.world[3 * si + 1],
                                    &ws.world[3 * si + 2],
                                ];
                                for sj in self.clusters[cj].spheres.clone() {
                                    let rj = self.spheres[sj][3];
                                    let sb = [
                                        &ws.world[3 * sj],
                                        &ws.world[3 * sj + 1],
                                        &ws.world[3 * sj + 2],
                                    ];
                                    let t = pair_lanes::<L>(sa, sb, r + rj);
                                    min_lanes(&mut acc, &t);
                                }
                            }
                            *hit |= mcc & pack::<L, W>(&acc);
                        }
                    }
                }
                if REPORT && *hit & 1 != 0 && before & 1 == 0 {
                    if report(
                        li,
                        &other.name,
                        std::slice::from_ref(&Other::Link(other.link)),
                    ) {
                        *hit = full;
                        return;
                    }
                    *hit &= !1;
                } else if *hit == full || (any && *hit & !initial != 0) {
                    return;
                }
            }
        }
    }

    /// Link `li` against the field `o` in all lanes below its bound (`m`:
    /// the lanes whose bound the field did not clear; `f`: the field's
    /// variable frame, if it moves): super-clusters, clusters, then spheres,
    /// marking the flagged lanes in `hit`.
    #[inline(always)]
    fn field_lanes<const L: usize, const REPORT: bool, const W: u8>(
        &self,
        li: usize,
        o: &SdfObs,
        f: Option<&[[f32; L]; 12]>,
        m: u32,
        hit: &mut u32,
        ws: &mut World<'_, L>,
    ) {
        let link = &self.links[li];
        self.ensure_supers(li, ws);
        let one = link.supers.len() == 1;
        let nc = self.clusters.len();
        for sj in link.supers.clone() {
            let ms = if one {
                m
            } else {
                let w = &ws.cworld[3 * (nc + sj)..3 * (nc + sj) + 3];
                let r = self.supers[sj].bound[3];
                m & pack::<L, W>(&sdf_lanes::<L, true, W>(o, f, &w[0], &w[1], &w[2], r))
            };
            if !needs::<REPORT>(ms, *hit) {
                continue;
            }
            self.ensure_super(li, sj, ws);
            for ci in self.supers[sj].spheres.clone() {
                let c = &self.clusters[ci];
                let (cx, cy, cz) = (
                    &ws.cworld[3 * ci],
                    &ws.cworld[3 * ci + 1],
                    &ws.cworld[3 * ci + 2],
                );
                let mc = ms & pack::<L, W>(&sdf_lanes::<L, true, W>(o, f, cx, cy, cz, c.bound[3]));
                if !needs::<REPORT>(mc, *hit) {
                    continue;
                }
                let mc = mc & pack::<L, W>(&sdf_lanes::<L, false, W>(o, f, cx, cy, cz, c.bound[3]));
                if !needs::<REPORT>(mc, *hit) {
                    continue;
                }
                self.ensure_cluster(li, ci, ws);
                let mut acc = [f32::INFINITY; L];
                for si in c.spheres.clone() {
                    let t = sdf_lanes::<L, false, W>(
                        o,
                        f,
                        &ws.world[3 * si],
                        &ws.world[3 * si + 1],
                        &ws.world[3 * si + 2],
                        self.spheres[si][3],
                    );
                    min_lanes(&mut acc, &t);
                }
                *hit |= mc & pack::<L, W>(&acc);
            }
        }
    }

    /// Lane `l` of a call (`frames`: the call's variable frames) against
    /// the field `o`: link `li`'s super-clusters, clusters and spheres as
    /// the lanes' descent tests them, for this lane alone and from its own
    /// frames (the same positions and bounds in the same arithmetic, so the
    /// same answer). When few lanes of a call reach a link's clusters, this
    /// costs less than the descent in all lanes, which places the clusters
    /// and reads the field in every lane. True when the lane is flagged.
    #[inline(always)]
    fn field_lane<const L: usize>(
        &self,
        li: usize,
        o: &SdfObs,
        frames: &[[f32; L]],
        l: usize,
    ) -> bool {
        let lane = |k: usize| -> Option<[[f32; 1]; 12]> {
            let f = frames.get(12 * k..12 * k + 12)?;
            Some(std::array::from_fn(|j| [f[j][l]]))
        };
        let link = &self.links[li];
        let Some(fl) = lane(link.var) else {
            return true;
        };
        let g = match o.frame.map(lane) {
            Some(None) => return true,
            g => g.flatten(),
        };
        let g = g.as_ref();
        let one = link.supers.len() == 1;
        for sj in link.supers.clone() {
            let su = &self.supers[sj];
            if !one {
                let p = xform::<1>(&fl, su.bound[0], su.bound[1], su.bound[2]);
                let t = sdf_lanes::<1, true, 0>(o, g, &p[0], &p[1], &p[2], su.bound[3]);
                if pack::<1, 0>(&t) == 0 {
                    continue;
                }
            }
            for ci in su.spheres.clone() {
                let c = &self.clusters[ci];
                let p = xform::<1>(&fl, c.bound[0], c.bound[1], c.bound[2]);
                let (x, y, z, r) = (&p[0], &p[1], &p[2], c.bound[3]);
                if pack::<1, 0>(&sdf_lanes::<1, true, 0>(o, g, x, y, z, r)) == 0
                    || pack::<1, 0>(&sdf_lanes::<1, false, 0>(o, g, x, y, z, r)) == 0
                {
                    continue;
                }
                let mut acc = [f32::INFINITY; 1];
                for si in c.spheres.clone() {
                    let s = self.spheres[si];
                    let p = xform::<1>(&fl, s[0], s[1], s[2]);
                    min_lanes(
                        &mut acc,
                        &sdf_lanes::<1, false, 0>(o, g, &p[0], &p[1], &p[2], s[3]),
                    );
                }
                if pack::<1, 0>(&acc) != 0 {
                    return true;
                }
            }
        }
        false
    }

    /// Link `li` (bounding centre `b`) against its obstacles of one kind
    /// (`list` indexes `obstacles` and `sources`), reporting each one lane 0
    /// newly touches (REPORT). False when the kernel is done: every lane in
    /// collision, one lane newly in collision with `any`, or a report
    /// confirmed (then every lane is marked).
    #[inline(always)]
    fn obstacles<const L: usize, const REPORT: bool, const W: u8, O: Obstacle>(
        &self,
        li: usize,
        (list, obstacles, sources): (&[u32], &[O], &[Source]),
        b: &[[f32; L]; 3],
        (hit, initial, any): (&mut u32, u32, bool),
        ws: &mut World<'_, L>,
        report: &mut dyn FnMut(usize, &str, &[Other]) -> bool,
    ) -> bool {
        let full = lane_mask::<L>();
        for &oi in list {
            let o = &obstacles[oi as usize];
            let src = &sources[oi as usize];
            if self.obstacle::<L, REPORT, W, O>(li, o, b, hit, ws) {
                if report(li, &src.name, std::slice::from_ref(&src.other)) {
                    *hit = full;
                    return false;
                }
            } else if *hit == full || (any && *hit & !initial != 0) {
                return false;
            }
        }
        true
    }

    /// Link `li` (bounding centre `b`) against one obstacle: bound, then
    /// clusters, then spheres. Returns true (REPORT only) when lane 0 newly
    /// touches it; the lane's bit is then cleared again to go on.
    #[inline(always)]
    fn obstacle<const L: usize, const REPORT: bool, const W: u8, O: Obstacle>(
        &self,
        li: usize,
        o: &O,
        b: &[[f32; L]; 3],
        hit: &mut u32,
        ws: &mut World<'_, L>,
    ) -> bool {
        let link = &self.links[li];
        // Bounding sphere against bounding sphere first: 8 flops.
        let (oc, or) = o.bounding_sphere();
        let pre = sph_test::<L, W>(oc, or, &b[0], &b[1], &b[2], link.bound[3]);
        if !needs::<REPORT>(pre, *hit) {
            return false;
        }
        let m = pre & o.test::<L, W>(&b[0], &b[1], &b[2], link.bound[3]);
        if !needs::<REPORT>(m, *hit) {
            return false;
        }
        self.ensure_supers(li, ws);
        let before = *hit;
        let one = link.supers.len() == 1;
        let nc = self.clusters.len();
        for sj in link.supers.clone() {
            let ms = if one {
                m
            } else {
                let w = &ws.cworld[3 * (nc + sj)..3 * (nc + sj) + 3];
                m & o.test::<L, W>(&w[0], &w[1], &w[2], self.supers[sj].bound[3])
            };
            if !needs::<REPORT>(ms, *hit) {
                continue;
            }
            self.ensure_super(li, sj, ws);
            for ci in self.supers[sj].spheres.clone() {
                let c = &self.clusters[ci];
                let mc = ms
                    & o.test::<L, W>(
                        &ws.cworld[3 * ci],
                        &ws.cworld[3 * ci + 1],
                        &ws.cworld[3 * ci + 2],
                        c.bound[3],
                    );
                if !needs::<REPORT>(mc, *hit) {
                    continue;
                }
                self.ensure_cluster(li, ci, ws);
                // Accumulate per lane; pack into bits once per cluster.
                let mut acc = [f32::INFINITY; L];
                for si in c.spheres.clone() {
                    let r = self.spheres[si][3];
                    let t = o.lanes::<L>(
                        &ws.world[3 * si],
                        &ws.world[3 * si + 1],
                        &ws.world[3 * si + 2],
                        r,
                    );
                    min_lanes(&mut acc, &t);
                }
                *hit |= mc & pack::<L, W>(&acc);
            }
        }
        if REPORT && *hit & 1 != 0 && before & 1 == 0 {
            *hit &= !1;
            return true;
        }
        false
    }

    /// Whether the inscribed spheres of a moving link prove it in contact
    /// with a scene object or fixed link whose primitive is the exact shape
    /// (one configuration, `q` lane 0; `scratch` must hold the variable
    /// frames): a sphere inside the link's exact shape by
    /// [`INNER_MARGIN_M`](super::spheres::INNER_MARGIN_M) that meets such an
    /// obstacle in single precision means the exact shapes overlap.
    fn proves_contact(&self, q: &Lanes, scratch: &mut [[f32; 1]]) -> bool {
        if self.inner.is_empty() || scratch.len() < 12 * self.dof {
            return false;
        }
        let mut f = [[0.0f32; 1]; 12];
        for (k, var) in self.vars.iter().enumerate() {
            advance_frame::<1>(&mut f, k, var, &q[k]);
            for li in self.var_links[k].clone() {
                let link = &self.links[li];
                if link.inner.is_empty() {
                    continue;
                }
                let ib = link.inner_bound;
                let b = xform::<1>(&f, ib[0], ib[1], ib[2]);
                if self.inner_meets(li, (&link.boxes, &self.boxes, &self.box_src), &b, &f)
                    || self.inner_meets(li, (&link.cyls, &self.cyls, &self.cyl_src), &b, &f)
                    || self.inner_meets(li, (&link.sphs, &self.sphs, &self.sph_src), &b, &f)
                {
                    return true;
                }
            }
        }
        false
    }

    /// Whether one of link `li`'s inscribed spheres (variable frame `f`, the
    /// centre of their bound `b`) meets one of its obstacles of a kind that
    /// is an exact shape.
    #[inline(always)]
    fn inner_meets<O: Obstacle>(
        &self,
        li: usize,
        (list, obstacles, sources): (&[u32], &[O], &[Source]),
        b: &[[f32; 1]; 3],
        f: &[[f32; 1]; 12],
    ) -> bool {
        let link = &self.links[li];
        let r = link.inner_bound[3];
        list.iter().any(|&oi| {
            let (o, src) = (&obstacles[oi as usize], &sources[oi as usize]);
            let (oc, or) = o.bounding_sphere();
            src.exact
                && sph_test::<1, 0>(oc, or, &b[0], &b[1], &b[2], r) & 1 != 0
                && o.test::<1, 0>(&b[0], &b[1], &b[2], r) & 1 != 0
                && self.inner[link.inner.clone()].iter().any(|s| {
                    let p = xform::<1>(f, s[0], s[1], s[2]);
                    o.lanes::<1>(&p[0], &p[1], &p[2], s[3])[0] < 0.0
                })
        })
    }

    /// Computes the world positions of the spheres of cluster `ci` (of link
    /// `li`) once per call (clusters beyond the first [`CACHED_CLUSTERS`]:
    /// each time). Only the clusters that reach something need them: on
    /// Fetch's meshes a link has hundreds of spheres, and placing them all
    /// when one cluster reaches the torso cost more than every test.
    #[inline(always)]
    fn ensure_cluster<const L: usize>(&self, li: usize, ci: usize, ws: &mut World<'_, L>) {
        if let Some(word) = ws.sdone.get_mut(ci / 64) {
            let bit = 1u64 << (ci % 64);
            if *word & bit != 0 {
                return;
            }
            *word |= bit;
        }
        let k = self.links[li].var;
        let Some(f) = ws.frames.get(12 * k..12 * k + 12) else {
            return;
        };
        for si in self.clusters[ci].spheres.clone() {
            let s = self.spheres[si];
            let p = xform_slice::<L>(f, s[0], s[1], s[2]);
            ws.world[3 * si..3 * si + 3].copy_from_slice(&p);
        }
    }

    /// Computes the world centres of link `li`'s super-clusters once per call.
    #[inline(always)]
    fn ensure_supers<const L: usize>(&self, li: usize, ws: &mut World<'_, L>) {
        if ws.gdone & (1u64 << li) != 0 {
            return;
        }
        ws.gdone |= 1u64 << li;
        let link = &self.links[li];
        let k = link.var;
        let Some(f) = ws.frames.get(12 * k..12 * k + 12) else {
            return;
        };
        let n = self.clusters.len();
        for si in link.supers.clone() {
            let c = self.supers[si].bound;
            let p = xform_slice::<L>(f, c[0], c[1], c[2]);
            ws.cworld[3 * (n + si)..3 * (n + si) + 3].copy_from_slice(&p);
        }
    }

    /// Computes the world centres of the clusters of super-cluster `sj` (of
    /// link `li`) once per call (unless all the link's are).
    #[inline(always)]
    fn ensure_super<const L: usize>(&self, li: usize, sj: usize, ws: &mut World<'_, L>) {
        if ws.cdone & (1u64 << li) != 0 {
            return;
        }
        if let Some(word) = ws.udone.get_mut(sj / 64) {
            let bit = 1u64 << (sj % 64);
            if *word & bit != 0 {
                return;
            }
            *word |= bit;
        }
        let k = self.links[li].var;
        let Some(f) = ws.frames.get(12 * k..12 * k + 12) else {
            return;
        };
        for ci in self.supers[sj].spheres.clone() {
            let c = self.clusters[ci].bound;
            let p = xform_slice::<L>(f, c[0], c[1], c[2]);
            ws.cworld[3 * ci..3 * ci + 3].copy_from_slice(&p);
        }
    }

    /// Computes the world centres of link `li`'s clusters once per call.
    #[inline(always)]
    fn ensure_clusters<const L: usize>(&self, li: usize, ws: &mut World<'_, L>) {
        if ws.cdone & (1u64 << li) != 0 {
            return;
        }
        ws.cdone |= 1u64 << li;
        ws.gdone |= 1u64 << li;
        let link = &self.links[li];
        let k = link.var;
        let Some(f) = ws.frames.get(12 * k..12 * k + 12) else {
            return;
        };
        for ci in link.clusters.clone() {
            let c = self.clusters[ci].bound;
            let p = xform_slice::<L>(f, c[0], c[1], c[2]);
            ws.cworld[3 * ci..3 * ci + 3].copy_from_slice(&p);
        }
        let n = self.clusters.len();
        for si in link.supers.clone() {
            let c = self.supers[si].bound;
            let p = xform_slice::<L>(f, c[0], c[1], c[2]);
            ws.cworld[3 * (n + si)..3 * (n + si) + 3].copy_from_slice(&p);
        }
    }
}

/// Per-call world positions: variable frames, spheres and cluster centres
/// (computed on demand; cluster centres flagged per link, spheres per
/// cluster).
struct World<'a, const L: usize> {
    frames: &'a mut [[f32; L]],
    world: &'a mut [[f32; L]],
    cworld: &'a mut [[f32; L]],
    /// Clusters whose spheres are placed (bit per cluster).
    sdone: [u64; CACHED_CLUSTERS / 64],
    /// Super-clusters whose clusters are placed (bit per super-cluster).
    udone: [u64; CACHED_CLUSTERS / 64 / SUPER_SIZE],
    /// Links whose clusters (and super-clusters) are placed.
    cdone: u64,
    /// Links whose super-clusters are placed.
    gdone: u64,
}

/// Clusters whose placed spheres one call keeps.
const CACHED_CLUSTERS: usize = 4096;

/// A group of up to [`CLUSTER_SIZE`] neighbouring spheres of a link, with its bound.
#[derive(Clone, Debug)]
struct Cluster {
    /// Bounding sphere in the variable frame (padded).
    bound: [f32; 4],
    spheres: std::ops::Range<usize>,
}

/// Spheres per cluster: the middle level between a link's bound and its spheres.
const CLUSTER_SIZE: usize = 8;
/// Clusters per super-cluster: the level between a link's bound and its
/// clusters in self-collision tests (a mesh torso has about 100 clusters).
const SUPER_SIZE: usize = 8;

/// A closed-form sphere test against an obstacle primitive.
trait Obstacle {
    /// Bit mask of the lanes whose sphere (centre `x, y, z`, radius `r`) touches the obstacle.
    #[inline(always)]
    fn test<const L: usize, const W: u8>(
        &self,
        x: &[f32; L],
        y: &[f32; L],
        z: &[f32; L],
        r: f32,
    ) -> u32 {
        pack::<L, W>(&self.lanes::<L>(x, y, z, r))
    }
    /// Per lane: the test's margin, `<= 0` where the sphere touches the obstacle.
    fn lanes<const L: usize>(&self, x: &[f32; L], y: &[f32; L], z: &[f32; L], r: f32) -> [f32; L];
    /// Centre and radius of a sphere containing the obstacle.
    fn bounding_sphere(&self) -> ([f32; 3], f32);
}

impl Obstacle for BoxObs {
    #[inline(always)]
    fn lanes<const L: usize>(&self, x: &[f32; L], y: &[f32; L], z: &[f32; L], r: f32) -> [f32; L] {
        box_lanes::<L>(self, x, y, z, r)
    }

    #[inline(always)]
    fn bounding_sphere(&self) -> ([f32; 3], f32) {
        (self.c, self.br)
    }
}

impl Obstacle for CylObs {
    #[inline(always)]
    fn lanes<const L: usize>(&self, x: &[f32; L], y: &[f32; L], z: &[f32; L], r: f32) -> [f32; L] {
        cyl_lanes::<L>(self, x, y, z, r)
    }

    #[inline(always)]
    fn bounding_sphere(&self) -> ([f32; 3], f32) {
        (self.c, self.br)
    }
}

impl Obstacle for SphObs {
    #[inline(always)]
    fn lanes<const L: usize>(&self, x: &[f32; L], y: &[f32; L], z: &[f32; L], r: f32) -> [f32; L] {
        sph_lanes::<L>(self.c, self.r, x, y, z, r)
    }

    #[inline(always)]
    fn bounding_sphere(&self) -> ([f32; 3], f32) {
        (self.c, self.r)
    }
}

impl Obstacle for SetObs {
    #[inline(always)]
    fn lanes<const L: usize>(&self, x: &[f32; L], y: &[f32; L], z: &[f32; L], r: f32) -> [f32; L] {
        let mut acc = [f32::INFINITY; L];
        for m in &self.members[..self.n] {
            let t = sph_lanes::<L>([m[0], m[1], m[2]], m[3], x, y, z, r);
            min_lanes(&mut acc, &t);
        }
        acc
    }

    #[inline(always)]
    fn bounding_sphere(&self) -> ([f32; 3], f32) {
        (self.c, self.br)
    }
}

/// `spheres` moved by `pose`.
fn placed_spheres(pose: &Transform, spheres: &[Sphere]) -> Vec<Sphere> {
    spheres
        .iter()
        .map(|s| {
            let c = pose.transform_point(&Vector3::from(s.center));
            Sphere {
                center: [c.x, c.y, c.z],
                radius: s.radius,
            }
        })
        .collect()
}

/// Splits `spheres` (reordered in place) into compact groups of at most
/// `size`: recursive median splits of the centres along their longest
/// extent, so each group's bounding sphere is small (a chunk of a list
/// sorted along one axis spans the whole cross-section of a bulky link).
fn compact_groups(spheres: &mut [Sphere], size: usize) -> Vec<std::ops::Range<usize>> {
    fn split(s: &mut [Sphere], size: usize, at: usize, out: &mut Vec<std::ops::Range<usize>>) {
        if s.len() <= size {
            if !s.is_empty() {
                out.push(at..at + s.len());
            }
            return;
        }
        let extent = |k: usize| {
            let (lo, hi) = s
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                    (lo.min(x.center[k]), hi.max(x.center[k]))
                });
            hi - lo
        };
        let axis = (0..3)
            .max_by(|&x, &y| extent(x).total_cmp(&extent(y)))
            .unwrap_or(0);
        s.sort_by(|x, y| x.center[axis].total_cmp(&y.center[axis]));
        let mid = (s.len().div_ceil(size) / 2).max(1) * size;
        let (left, right) = s.split_at_mut(mid.min(s.len()));
        split(left, size, at, out);
        split(right, size, at + mid, out);
    }
    let mut out = Vec::new();
    split(spheres, size.max(1), 0, &mut out);
    out
}

thread_local! {
    static SCRATCH: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Runs `f` on `len` values of this thread's scratch buffer (grown once and
/// kept, so checks do not allocate), or of a fresh buffer when the thread's
/// is in use (a check called from inside another).
fn with_scratch<R>(len: usize, f: impl FnOnce(&mut [f32]) -> R) -> R {
    SCRATCH.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buf) => {
            if buf.len() < len {
                buf.resize(len, 0.0);
            }
            f(&mut buf[..len])
        }
        Err(_) => f(&mut vec![0.0; len]),
    })
}

/// Writes configuration `q` into lane `lane`; false (lane left at zeros) when
/// it is missing, of the wrong length, non-finite or out of range.
fn fill_lane(lanes: &mut Lanes, lane: usize, q: Option<&[f64]>) -> bool {
    let Some(q) = q else { return false };
    if q.len() > MAX_DOF
        || !q
            .iter()
            .all(|v| v.is_finite() && v.abs() <= MAX_ABS_JOINT_VALUE)
    {
        return false;
    }
    for (row, &v) in lanes.iter_mut().zip(q) {
        row[lane] = v;
    }
    true
}

/// Joint values of up to 16 lanes, one row per variable.
type Lanes = [[f64; 16]; MAX_DOF];

/// The bits of the first `L` lanes.
#[inline(always)]
fn lane_mask<const L: usize>() -> u32 {
    if L >= 32 { u32::MAX } else { (1u32 << L) - 1 }
}

/// Whether mask `m` selects a lane not yet in collision (REPORT: lane 0
/// only, whose bit is cleared again after each pair it touches).
#[inline(always)]
fn needs<const REPORT: bool>(m: u32, hit: u32) -> bool {
    if REPORT {
        m & !hit & 1 != 0
    } else {
        m & !hit != 0
    }
}

/// A fingerprint of what the pairs of a checker refer to: the robot's links
/// with their collision geometry, the group's joints and the scene's objects
/// (names and order). The fast and the exact checker of one world have the
/// same one (see [`FastChecker::flagged_pairs`]).
pub(crate) fn pairs_key(robot: &Robot, chain: &KinematicChain, scene: &Scene) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    robot.name.hash(&mut h);
    for l in &robot.links {
        (&l.name, l.collision.len()).hash(&mut h);
    }
    (&chain.name, &chain.base_link).hash(&mut h);
    for j in chain.joints() {
        (&j.name, j.robot_joint).hash(&mut h);
    }
    for o in &scene.objects {
        o.name.hash(&mut h);
    }
    h.finish()
}

/// Packs per-lane margins into a bit mask: bit `l` set where `margin[l] <= 0`.
/// `W` names the instruction set the caller is compiled for: 0 portable,
/// 1 AVX2 (`L = 8`), 2 AVX-512F (`L = 16`), which use one compare and
/// move-mask instead of a shift-and-or reduction. All give the same bits.
#[inline(always)]
fn pack<const L: usize, const W: u8>(margin: &[f32; L]) -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        if W == 1 && L == 8 {
            // SAFETY: W = 1 is only instantiated inside `lanes_avx2`, compiled
            // with AVX2 and run only where it was detected; the array holds 8 f32s.
            return unsafe {
                let v = _mm256_loadu_ps(margin.as_ptr());
                _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(v, _mm256_setzero_ps())) as u32
            };
        }
        if W == 2 && L == 16 {
            // SAFETY: W = 2 is only instantiated inside `lanes_avx512`, compiled
            // with AVX-512F and run only where it was detected; 16 f32s.
            return unsafe {
                let v = _mm512_loadu_ps(margin.as_ptr());
                u32::from(_mm512_cmp_ps_mask::<_CMP_LE_OQ>(v, _mm512_setzero_ps()))
            };
        }
    }
    let mut m = 0u32;
    for (l, &v) in margin.iter().enumerate() {
        m |= u32::from(v <= 0.0) << l;
    }
    m
}

/// `f = f * pre` for a frame `[r00..r22 row-major, tx, ty, tz]`.
/// The frame of variable `k` from that of variable `k - 1` (`f`, unused
/// for `k = 0`) and the variable's values `q` (lanes).
#[inline(always)]
fn advance_frame<const L: usize>(f: &mut [[f32; L]; 12], k: usize, var: &Var, q: &[f64; 16]) {
    if k == 0 {
        for (fi, &v) in f.iter_mut().zip(var.rot.iter().chain(&var.trans)) {
            *fi = [v; L];
        }
    } else {
        compose::<L>(f, var);
    }
    let (s, c) = sin_cos_lanes::<L>(q, var);
    apply_motion::<L>(f, var, q, &s, &c);
}

#[inline(always)]
fn compose<const L: usize>(f: &mut [[f32; L]; 12], var: &Var) {
    let p = &var.rot;
    let t = &var.trans;
    let mut nt = [[0.0f32; L]; 3];
    for i in 0..3 {
        for l in 0..L {
            nt[i][l] =
                f[3 * i][l] * t[0] + f[3 * i + 1][l] * t[1] + f[3 * i + 2][l] * t[2] + f[9 + i][l];
        }
    }
    if !var.rot_is_identity {
        let mut nr = [[0.0f32; L]; 9];
        for i in 0..3 {
            for j in 0..3 {
                for l in 0..L {
                    nr[3 * i + j][l] = f[3 * i][l] * p[j]
                        + f[3 * i + 1][l] * p[3 + j]
                        + f[3 * i + 2][l] * p[6 + j];
                }
            }
        }
        f[..9].copy_from_slice(&nr);
    }
    f[9..].copy_from_slice(&nt);
}

const SIN: [f32; 5] = [
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
];
const COS: [f32; 6] = [
    -0.5,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
];

/// `sin`, `cos` of each lane's value (for angular variables; zeros otherwise).
#[inline(always)]
fn sin_cos_lanes<const L: usize>(q: &[f64; 16], var: &Var) -> ([f32; L], [f32; L]) {
    let mut s = [0.0f32; L];
    let mut c = [1.0f32; L];
    if !var.angular {
        return (s, c);
    }
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52: adding it rounds to an integer.
    const TAU: f64 = std::f64::consts::TAU;
    const PI: f32 = std::f32::consts::PI;
    const HALF_PI: f32 = std::f32::consts::FRAC_PI_2;
    let sign = match var.motion {
        Motion::Principal { sign, .. } => sign,
        _ => 1.0,
    };
    for l in 0..L {
        let x = q[l];
        let k = (x * (1.0 / TAU) + MAGIC) - MAGIC;
        let y = (x - k * TAU) as f32 * sign;
        let hi = y > HALF_PI;
        let lo = y < -HALF_PI;
        let yf = if hi {
            PI - y
        } else if lo {
            -PI - y
        } else {
            y
        };
        let csign = if hi || lo { -1.0 } else { 1.0 };
        let y2 = yf * yf;
        let ps = SIN[0] + y2 * (SIN[1] + y2 * (SIN[2] + y2 * (SIN[3] + y2 * SIN[4])));
        let pc =
            COS[0] + y2 * (COS[1] + y2 * (COS[2] + y2 * (COS[3] + y2 * (COS[4] + y2 * COS[5]))));
        s[l] = yf + yf * y2 * ps;
        c[l] = csign * (1.0 + y2 * pc);
    }
    (s, c)
}

/// Right-multiplies the frame's rotation by the variable's motion.
#[inline(always)]
fn apply_motion<const L: usize>(
    f: &mut [[f32; L]; 12],
    var: &Var,
    q: &[f64; 16],
    s: &[f32; L],
    c: &[f32; L],
) {
    match var.motion {
        Motion::Principal { axis, .. } => {
            // Columns (a, b) rotate: a' = a c + b s, b' = b c - a s, with
            // (a, b) = (y, z) for x, (z, x) for y, (x, y) for z.
            let (a, b) = match axis {
                0 => (1, 2),
                1 => (2, 0),
                _ => (0, 1),
            };
            for i in 0..3 {
                // Both columns copied out first: with `a` and `b` known only
                // at run time, updating them in place kept the compiler from
                // vectorising the lanes.
                let (ca, cb) = (f[3 * i + a], f[3 * i + b]);
                let (mut na, mut nb) = ([0.0f32; L], [0.0f32; L]);
                for l in 0..L {
                    na[l] = ca[l] * c[l] + cb[l] * s[l];
                    nb[l] = cb[l] * c[l] - ca[l] * s[l];
                }
                f[3 * i + a] = na;
                f[3 * i + b] = nb;
            }
        }
        Motion::Axis(u) => {
            let mut nr = [[0.0f32; L]; 9];
            for l in 0..L {
                let (sl, cl) = (s[l], c[l]);
                let t = 1.0 - cl;
                let g = [
                    cl + t * u[0] * u[0],
                    t * u[0] * u[1] - sl * u[2],
                    t * u[0] * u[2] + sl * u[1],
                    t * u[1] * u[0] + sl * u[2],
                    cl + t * u[1] * u[1],
                    t * u[1] * u[2] - sl * u[0],
                    t * u[2] * u[0] - sl * u[1],
                    t * u[2] * u[1] + sl * u[0],
                    cl + t * u[2] * u[2],
                ];
                for i in 0..3 {
                    for j in 0..3 {
                        nr[3 * i + j][l] = f[3 * i][l] * g[j]
                            + f[3 * i + 1][l] * g[3 + j]
                            + f[3 * i + 2][l] * g[6 + j];
                    }
                }
            }
            f[..9].copy_from_slice(&nr);
        }
        Motion::Prismatic(u) => {
            for i in 0..3 {
                for l in 0..L {
                    let d = q[l] as f32;
                    f[9 + i][l] +=
                        (f[3 * i][l] * u[0] + f[3 * i + 1][l] * u[1] + f[3 * i + 2][l] * u[2]) * d;
                }
            }
        }
    }
}

#[inline(always)]
fn xform<const L: usize>(f: &[[f32; L]; 12], x: f32, y: f32, z: f32) -> [[f32; L]; 3] {
    xform_slice::<L>(f, x, y, z)
}

#[inline(always)]
fn xform_slice<const L: usize>(f: &[[f32; L]], x: f32, y: f32, z: f32) -> [[f32; L]; 3] {
    let mut o = [[0.0f32; L]; 3];
    if f.len() < 12 {
        return o;
    }
    for (i, oi) in o.iter_mut().enumerate() {
        for l in 0..L {
            oi[l] = f[3 * i][l] * x + f[3 * i + 1][l] * y + f[3 * i + 2][l] * z + f[9 + i][l];
        }
    }
    o
}

#[inline(always)]
fn box_lanes<const L: usize>(
    o: &BoxObs,
    x: &[f32; L],
    y: &[f32; L],
    z: &[f32; L],
    r: f32,
) -> [f32; L] {
    let mut m = [0.0f32; L];
    let rr = r * r;
    for l in 0..L {
        let dx = x[l] - o.c[0];
        let dy = y[l] - o.c[1];
        let dz = z[l] - o.c[2];
        let lx = o.rt[0] * dx + o.rt[1] * dy + o.rt[2] * dz;
        let ly = o.rt[3] * dx + o.rt[4] * dy + o.rt[5] * dz;
        let lz = o.rt[6] * dx + o.rt[7] * dy + o.rt[8] * dz;
        let ex = (lx.abs() - o.h[0]).max(0.0);
        let ey = (ly.abs() - o.h[1]).max(0.0);
        let ez = (lz.abs() - o.h[2]).max(0.0);
        m[l] = ex * ex + ey * ey + ez * ez - rr;
    }
    m
}

#[inline(always)]
fn cyl_lanes<const L: usize>(
    o: &CylObs,
    x: &[f32; L],
    y: &[f32; L],
    z: &[f32; L],
    r: f32,
) -> [f32; L] {
    let mut m = [0.0f32; L];
    let rr = r * r;
    for l in 0..L {
        let dx = x[l] - o.c[0];
        let dy = y[l] - o.c[1];
        let dz = z[l] - o.c[2];
        let a = o.u[0] * dx + o.u[1] * dy + o.u[2] * dz;
        let px = dx - a * o.u[0];
        let py = dy - a * o.u[1];
        let pz = dz - a * o.u[2];
        let rho = (px * px + py * py + pz * pz).sqrt();
        let er = (rho - o.r).max(0.0);
        let ea = (a.abs() - o.hl).max(0.0);
        m[l] = er * er + ea * ea - rr;
    }
    m
}

#[inline(always)]
fn sph_lanes<const L: usize>(
    c: [f32; 3],
    ro: f32,
    x: &[f32; L],
    y: &[f32; L],
    z: &[f32; L],
    r: f32,
) -> [f32; L] {
    let mut m = [0.0f32; L];
    let rr = (r + ro) * (r + ro);
    for l in 0..L {
        let dx = x[l] - c[0];
        let dy = y[l] - c[1];
        let dz = z[l] - c[2];
        m[l] = dx * dx + dy * dy + dz * dz - rr;
    }
    m
}

/// `acc = min(acc, t)` lane by lane (a select, which the compiler turns into
/// one vector minimum; a conditional store per lane stayed scalar).
#[inline(always)]
fn min_lanes<const L: usize>(acc: &mut [f32; L], t: &[f32; L]) {
    for l in 0..L {
        acc[l] = if t[l] < acc[l] { t[l] } else { acc[l] };
    }
}

/// Margins of spheres (centres `x, y, z` in the base frame, radius `r`)
/// against a distance field in the frame `frame` (`[r00..r22, tx, ty, tz]`
/// lanes; `None`: the base frame): the field's lower bound less `r`.
#[inline(always)]
fn sdf_lanes<const L: usize, const COARSE: bool, const W: u8>(
    o: &SdfObs,
    frame: Option<&[[f32; L]; 12]>,
    x: &[f32; L],
    y: &[f32; L],
    z: &[f32; L],
    r: f32,
) -> [f32; L] {
    let mut m = match frame {
        Some(f) => {
            let (mut px, mut py, mut pz) = ([0.0f32; L], [0.0f32; L], [0.0f32; L]);
            for l in 0..L {
                let (dx, dy, dz) = (x[l] - f[9][l], y[l] - f[10][l], z[l] - f[11][l]);
                px[l] = f[0][l] * dx + f[3][l] * dy + f[6][l] * dz;
                py[l] = f[1][l] * dx + f[4][l] * dy + f[7][l] * dz;
                pz[l] = f[2][l] * dx + f[5][l] * dy + f[8][l] * dz;
            }
            if COARSE {
                o.sdf.coarse_bounds::<L, W>(&px, &py, &pz, r)
            } else {
                o.sdf.lower_bounds::<L, W>(&px, &py, &pz, r)
            }
        }
        None if COARSE => o.sdf.coarse_bounds::<L, W>(x, y, z, r),
        None => o.sdf.lower_bounds::<L, W>(x, y, z, r),
    };
    for v in &mut m {
        *v -= r;
    }
    m
}

#[inline(always)]
fn pair_lanes<const L: usize>(a: [&[f32; L]; 3], b: [&[f32; L]; 3], r: f32) -> [f32; L] {
    let mut m = [0.0f32; L];
    let rr = r * r;
    for l in 0..L {
        let dx = a[0][l] - b[0][l];
        let dy = a[1][l] - b[1][l];
        let dz = a[2][l] - b[2][l];
        m[l] = dx * dx + dy * dy + dz * dz - rr;
    }
    m
}

/// One round of a raked edge check: a point per lane.
type RakeRound = [[f64; MAX_DOF]; 16];

impl StateValidator for FastChecker {
    fn dof(&self) -> usize {
        self.dof
    }

    fn is_valid(&self, q: &[f64]) -> bool {
        if q.len() != self.dof {
            return false;
        }
        let get = |lane: usize| (lane == 0).then_some(q);
        self.run_kernel(Kernel::Scalar, &get, false) & 1 == 0
    }

    fn is_motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        self.rake(a, b, self.resolution, true, false, &mut |_, _| false)
    }

    fn motion_resolution(&self) -> Option<f64> {
        Some(self.resolution)
    }
}

#[inline(always)]
fn sph_test<const L: usize, const W: u8>(
    c: [f32; 3],
    ro: f32,
    x: &[f32; L],
    y: &[f32; L],
    z: &[f32; L],
    r: f32,
) -> u32 {
    pack::<L, W>(&sph_lanes::<L>(c, ro, x, y, z, r))
}

#[inline(always)]
fn pair_test<const L: usize, const W: u8>(a: [&[f32; L]; 3], b: [&[f32; L]; 3], r: f32) -> u32 {
    pack::<L, W>(&pair_lanes::<L>(a, b, r))
}

#[cfg(test)]
#[allow(clippy::expect_used, clippy::unwrap_used)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The embedded Fetch's torso (primitives only) moves with the first
    /// variable of `arm_with_torso`: the arm's links face it as distance
    /// fields (in the torso's frame), never as sphere pairs.
    #[test]
    fn a_moving_group_of_primitives_is_a_distance_field() {
        let robot = arcade_core::fetch::fetch().unwrap();
        let chain = arcade_core::group::load_group(
            &robot,
            "arm_with_torso",
            None,
            &std::collections::HashMap::new(),
        )
        .unwrap();
        let world = crate::world::World::new(&robot, &chain, &Scene::default(), None).unwrap();
        let fast = &world.fast;
        let torso = robot.link_index("torso_lift_link").unwrap();
        let torso_field = |fi: &u32| {
            fast.sdfs
                .get(*fi as usize)
                .is_some_and(|o| o.frame == Some(0) && o.members.contains(&Other::Link(torso)))
        };
        let mut facing = 0;
        for link in &fast.links {
            assert!(
                link.partners
                    .iter()
                    .all(|&p| fast.links[p as usize].link != torso),
                "{} tests the torso's spheres",
                link.name
            );
            facing += usize::from(link.sdfs.iter().any(torso_field));
        }
        assert!(facing >= 5, "{facing} links face the torso's field");
    }

    /// A pair the inscribed spheres prove in contact (no visit needed) is in
    /// contact for the exact checker too, and most configurations in contact
    /// over a table are proven so.
    #[test]
    fn inscribed_spheres_prove_only_contacts_the_exact_checker_finds() {
        let robot = arcade_core::fetch::fetch().unwrap();
        let held = std::collections::HashMap::from([("torso_lift_joint".to_owned(), 0.15)]);
        let chain = arcade_core::group::load_group(&robot, "arm", None, &held).unwrap();
        let scene = Scene::embedded("pick_and_place").unwrap();
        let world = crate::world::World::new(&robot, &chain, &scene, None).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let limits = chain.joints().iter().map(|j| &j.limits);
        let bounds = crate::planner::Bounds::from_joint_limits(limits).unwrap();
        let (mut proven, mut contact) = (0, 0);
        for _ in 0..4000 {
            let q: Vec<f64> = (bounds.lower().iter().zip(bounds.upper()))
                .map(|(&lo, &hi)| rng.random_range(lo..=hi))
                .collect();
            let free = world.exact.is_valid(&q);
            contact += usize::from(!free);
            // Visits that never confirm: only a proof stops the pass.
            if world.fast.flagged_pairs(&q, true, &mut |_, _| false) == Some(true) {
                proven += 1;
                assert!(!free, "proven in contact but exactly free: {q:?}");
            }
        }
        println!("{proven} of {contact} configurations in contact proven by the inscribed spheres");
        assert!(
            proven >= 200 && 2 * proven >= contact,
            "{proven} of {contact}"
        );
    }

    #[test]
    fn sin_cos_is_accurate() {
        let var = Var {
            rot: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            trans: [0.0; 3],
            rot_is_identity: true,
            motion: Motion::Principal { axis: 2, sign: 1.0 },
            angular: true,
        };
        let mut worst = 0.0f64;
        for i in 0..20_000 {
            let x = -40.0 + 80.0 * i as f64 / 20_000.0;
            let mut q = [0.0; 16];
            q[0] = x;
            let (s, c) = sin_cos_lanes::<1>(&q, &var);
            worst = worst
                .max((s[0] as f64 - x.sin()).abs())
                .max((c[0] as f64 - x.cos()).abs());
        }
        assert!(worst < 1e-6, "{worst}");
    }
}
