//! The planning benchmark (issue 4): MotionBenchMaker Fetch problems, table-top
//! problems like ARCADE's waypoints, and collision checks per second.
//!
//! ```sh
//! cargo run --release -p arcade-plan --example mbm_bench -- --mbm-dir DIR [options]
//! ```
//!
//! `DIR` holds one folder per problem set, each with `sceneNNNN.yaml` (a MoveIt
//! PlanningScene) and `requestNNNN.yaml` (a MotionPlanRequest: start state and
//! joint goal of group `arm_with_torso`). Every problem is planned with our
//! RRT-Connect (by default on `World::planning_validator`: the fast sphere
//! checker confirmed by the exact one where it reports contact, or the exact
//! checker alone where timing finds that faster), shortcut, and the returned
//! path re-validated independently
//! by the exact checker (`ExactChecker::check_path`), by default at the
//! planning validator's motion resolution: the confirmed validator checks
//! every point of an edge at that resolution (the exact checker deciding the
//! points the spheres flag), so a disagreement there would be a bug (a sphere
//! model that is not conservative, or sampling that differs). Planning time is the
//! wall-clock time of `Planner::plan_lazy_staged` (start and goal checks, direct edge,
//! RRT with the trees' motions checked every `--coarse-resolution` rad, each far end first
//! (`Confirmed::with_far_end_first`), by the spheres of the approximate model alone
//! (`World::approximate_spheres`, not conservative; with `--conservative-first-stage`, the
//! planning model's spheres alone, `Confirmed::spheres_only`) for the first
//! `--first-stage-iterations` iterations and confirmed after them, the path's edges and
//! waypoints checked at the planning resolution and any that fail re-planned),
//! shortcutting (at the planning resolution) reported apart. A second table says where
//! the lazy plans' time went, set by set (`PlanStats::phases`: the direct edge, the trees,
//! the path's check at the planning resolution, the repairs; the last of the `--repeat`
//! plans of each solved problem, summed), and `--json` gives each problem's phases
//! (`phases_s`).
//!
//! Options:
//! - `--mbm-dir DIR`: the MotionBenchMaker problems (the MBM part is skipped without it).
//! - `--sets a,b`: only these sets (folder names); `--limit N`: first N problems per set.
//! - `--urdf FILE` / `--package-dir DIR` / `--srdf FILE`: another robot description
//!   (e.g. the official Fetch) and its allowed-collision matrix.
//! - `--time-limit-ms MS` (default 1000): per-plan limit; `--seed S` (default 0).
//! - `--repeat N` (default 1): plan each MBM problem N times with the same seed (the same
//!   plan every time) and report the least of the N times: for comparing two builds on a
//!   machine whose run-to-run noise exceeds the difference (the later plans of a problem
//!   find its data in the caches, so the times are lower than single plans).
//! - `--planning-resolution RAD` (default 0.01, the exact checker's motion
//!   resolution): the joint step of the confirmed (and exact) validator's motion checks.
//! - `--coarse-resolution RAD|off` (default 0.1): the joint step of the trees' motion
//!   checks in lazy plans (with `--validator auto|confirmed`); `off` plans with
//!   `Planner::plan_staged` at the planning resolution throughout.
//! - `--first-stage-iterations N` (default: `PlannerOptions`' default, 5000): how many
//!   iterations the spheres alone grow the trees before the confirmed validator takes over
//!   (with `--validator auto|confirmed`); 0 checks with the confirmed validator throughout.
//!   `--conservative-first-stage`: the planning model's spheres in that stage instead of the
//!   approximate model's (`World::approximate_checker`, built before the plans are timed).
//! - `--range R`, `--opening-scale S`, `--opening-iterations N` (defaults: `PlannerOptions`'
//!   defaults, 0.75, 5/3 and 150): the extension step, and the step of the first N
//!   iterations as a multiple of it (0: none).
//! - `--resolution RAD` (default: the planning validator's motion resolution, i.e.
//!   `--planning-resolution`, or the fast checker's edge resolution with `--validator fast`):
//!   the exact re-validation's joint step.
//! - `--validator auto|confirmed|fast|exact` (default auto): what the planner checks with:
//!   `auto` is `World::planning_validator` (spheres first or the exact checker alone,
//!   whichever its timing finds faster in that world; same answers), `confirmed` always the
//!   spheres first, `exact` the exact checker alone, `fast` the spheres alone;
//!   `--fast-resolution RAD`: the fast checker's own edge resolution (used by `--validator fast`);
//!   `--kernel scalar|portable|avx2|avx512`: the fast checker's kernel for motions and batches
//!   (default: the widest this CPU runs; answers are the same for every kernel);
//!   `--no-clear-tables`: the fast checker without its clearance tables (links near a rigid
//!   group always look the group's distance field up).
//! - `--tabletop N` (default 100; 0 skips): table-top problems from the embedded task scenes.
//! - `--rates` / `--no-rates`: collision checks per second (on by default), the
//!   approximate model of the lazy plans' first stage on the same configurations too.
//! - `--conservatism N` (default 0: off): how conservative the fast checker is in the worlds
//!   of each section: N uniform random configurations per world, each checked by both checkers; the
//!   share of the exactly free ones the spheres flag, and the (link, other) pairs they flag.
//! - `--json FILE`: every problem (start, goal, held joints, scene) and result, for
//!   `scripts/bench_planning.py`, which runs OMPL on the same problems.
#![allow(missing_docs, clippy::print_stdout, clippy::print_stderr)]

use std::collections::{BTreeMap, HashMap};
use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[path = "../tests/common/mod.rs"]
mod common;

use arcade_core::ik::{IkOptions, IkSolver, IkTarget};
use arcade_core::package::PackageResolver;
use arcade_core::scene::Scene;
use arcade_core::{KinematicChain, LoadOptions, Robot, Transform};
use arcade_plan::StateValidator;
use arcade_plan::collision::exact::DEFAULT_MOTION_RESOLUTION_RAD;
use arcade_plan::collision::fast::{FastChecker, FastOptions, Kernel};
use arcade_plan::collision::{AcmOptions, AllowedCollisionMatrix};
use arcade_plan::planner::{
    Bounds, DynamicDomain, LazyPhases, PlanError, Planner, PlannerOptions, ShortcutOptions,
};
use arcade_plan::world::World;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use serde_json::{Value, json};

type BoxError = Box<dyn std::error::Error>;

/// The motion step of the trees of lazy plans (`Planner::plan_lazy`), 10x
/// the planning resolution: a sweep of `--coarse-resolution` over 60
/// official-mesh problems put the median lowest between 6x and 20x.
const DEFAULT_COARSE_RESOLUTION_RAD: f64 = 0.1;

/// Command-line options.
struct Args {
    mbm_dir: Option<PathBuf>,
    sets: Option<Vec<String>>,
    limit: usize,
    urdf: Option<PathBuf>,
    package_dirs: Vec<PathBuf>,
    srdf: Option<PathBuf>,
    time_limit: Duration,
    seed: u64,
    repeat: usize,
    resolution: Option<f64>,
    planning_resolution: f64,
    tabletop: usize,
    rates: bool,
    json: Option<PathBuf>,
    validator: String,
    fast_resolution: Option<f64>,
    kernel: Option<Kernel>,
    coarse_resolution: Option<f64>,
    first_stage_iterations: usize,
    range: Option<f64>,
    balance_trees: bool,
    batch_extensions: bool,
    dynamic_domain: Option<DynamicDomain>,
    far_end_first: bool,
    conservative_first_stage: bool,
    opening_scale: Option<f64>,
    opening_iterations: Option<usize>,
    conservatism: usize,
    clear_tables: bool,
}

/// How the checkers of every world are built.
struct Checkers {
    fast_resolution: Option<f64>,
    planning_resolution: f64,
    kernel: Option<Kernel>,
    clear_tables: bool,
}

impl Args {
    fn checkers(&self) -> Checkers {
        Checkers {
            fast_resolution: self.fast_resolution,
            planning_resolution: self.planning_resolution,
            kernel: self.kernel,
            clear_tables: self.clear_tables,
        }
    }
}

fn parse_args() -> Result<Args, BoxError> {
    let mut a = Args {
        mbm_dir: None,
        sets: None,
        limit: usize::MAX,
        urdf: None,
        package_dirs: Vec::new(),
        srdf: None,
        time_limit: Duration::from_millis(1000),
        seed: 0,
        repeat: 1,
        resolution: None,
        planning_resolution: DEFAULT_MOTION_RESOLUTION_RAD,
        tabletop: 100,
        rates: true,
        json: None,
        validator: "auto".into(),
        fast_resolution: None,
        kernel: None,
        coarse_resolution: Some(DEFAULT_COARSE_RESOLUTION_RAD),
        first_stage_iterations: PlannerOptions::default().first_stage_iterations,
        range: None,
        balance_trees: PlannerOptions::default().balance_trees,
        batch_extensions: PlannerOptions::default().batch_extensions,
        dynamic_domain: PlannerOptions::default().dynamic_domain,
        far_end_first: true,
        conservative_first_stage: false,
        opening_scale: None,
        opening_iterations: None,
        conservatism: 0,
        clear_tables: true,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--mbm-dir" => a.mbm_dir = Some(value()?.into()),
            "--sets" => a.sets = Some(value()?.split(',').map(str::to_owned).collect()),
            "--limit" => a.limit = value()?.parse()?,
            "--urdf" => a.urdf = Some(value()?.into()),
            "--package-dir" => a.package_dirs.push(value()?.into()),
            "--srdf" => a.srdf = Some(value()?.into()),
            "--time-limit-ms" => {
                a.time_limit = Duration::from_secs_f64(value()?.parse::<f64>()? / 1e3)
            }
            "--seed" => a.seed = value()?.parse()?,
            "--repeat" => {
                a.repeat = value()?.parse()?;
                if a.repeat == 0 {
                    return Err("--repeat must be at least 1".into());
                }
            }
            "--resolution" => a.resolution = Some(positive(&flag, value()?.parse()?)?),
            "--planning-resolution" => a.planning_resolution = positive(&flag, value()?.parse()?)?,
            "--tabletop" => a.tabletop = value()?.parse()?,
            "--coarse-resolution" => {
                a.coarse_resolution = match value()?.as_str() {
                    "off" => None,
                    v => Some(positive(&flag, v.parse()?)?),
                }
            }
            "--range" => a.range = Some(positive(&flag, value()?.parse()?)?),
            "--opening-scale" => a.opening_scale = Some(positive(&flag, value()?.parse()?)?),
            "--opening-iterations" => a.opening_iterations = Some(value()?.parse()?),
            "--no-balance" => a.balance_trees = false,
            "--no-batch-extensions" => a.batch_extensions = false,
            "--no-dynamic-domain" => a.dynamic_domain = None,
            "--dd-radius" => {
                let radius = positive(&flag, value()?.parse()?)?;
                let dd = a.dynamic_domain.get_or_insert_with(DynamicDomain::default);
                dd.radius = radius;
                dd.min_radius = dd.min_radius.min(radius);
            }
            "--no-far-end-first" => a.far_end_first = false,
            "--conservative-first-stage" => a.conservative_first_stage = true,
            "--no-clear-tables" => a.clear_tables = false,
            "--first-stage-iterations" => a.first_stage_iterations = value()?.parse()?,
            "--conservatism" => a.conservatism = value()?.parse()?,
            "--rates" => a.rates = true,
            "--no-rates" => a.rates = false,
            "--json" => a.json = Some(value()?.into()),
            "--validator" => {
                a.validator = value()?;
                if !["auto", "confirmed", "fast", "exact"].contains(&a.validator.as_str()) {
                    return Err("--validator is auto, confirmed, fast or exact".into());
                }
            }
            "--kernel" => {
                let k = match value()?.as_str() {
                    "scalar" => Kernel::Scalar,
                    "portable" => Kernel::Portable,
                    "avx2" => Kernel::Avx2,
                    "avx512" => Kernel::Avx512,
                    other => {
                        return Err(format!(
                            "--kernel is scalar, portable, avx2 or avx512, not '{other}'"
                        )
                        .into());
                    }
                };
                if !k.is_available() {
                    return Err(format!("--kernel {k:?} is not available on this CPU").into());
                }
                a.kernel = Some(k);
            }
            "--fast-resolution" => a.fast_resolution = Some(positive(&flag, value()?.parse()?)?),
            "-h" | "--help" => {
                println!(
                    "mbm_bench [--mbm-dir DIR] [--sets a,b] [--limit N] [--urdf FILE] [--package-dir DIR] \
                     [--srdf FILE] [--time-limit-ms MS] [--seed S] [--repeat N] [--planning-resolution RAD] \
                     [--resolution RAD] [--validator auto|confirmed|fast|exact] [--fast-resolution RAD] \
                     [--kernel scalar|portable|avx2|avx512] [--coarse-resolution RAD|off] [--range R] [--opening-scale S] [--opening-iterations N] [--no-balance] [--no-batch-extensions] [--no-dynamic-domain] [--dd-radius R] [--no-far-end-first] [--conservative-first-stage] [--no-clear-tables] [--first-stage-iterations N] \
                     [--tabletop N] [--no-rates] [--conservatism N] [--json FILE]\n\
                     --repeat: plan each MBM problem N times and report the least time (default 1); \
                     --planning-resolution: motion-check joint step of the confirmed/exact validator \
                     (default {DEFAULT_MOTION_RESOLUTION_RAD} rad); --resolution: joint step of the \
                     exact re-validation of every returned path (default: the planning validator's); \
                     --coarse-resolution: motion step of the trees of lazy plans (default \
                     {DEFAULT_COARSE_RESOLUTION_RAD} rad; off: plan at the planning resolution); --range: \
                     the planner's longest extension step (default: PlannerOptions' default); --opening-scale, \
                     --opening-iterations: the step of the first iterations (times the range) and how many (default: \
                     PlannerOptions' defaults; --opening-iterations 0: none); --no-balance: \
                     the trees take turns instead of the smaller one extending; --no-batch-extensions: \
                     the first stage's extensions one at a time throughout; --no-dynamic-domain: plain \
                     RRT-Connect sampling; --dd-radius: the dynamic-domain radius of a node whose extension \
                     failed (default: DynamicDomain's default); --no-far-end-first: the trees' \
                     motions do not test their far end before the other points; --no-clear-tables: the fast \
                     checker without its clearance tables; --first-stage-iterations: \
                     how many iterations the spheres alone grow the trees before the confirmed \
                     validator takes over (default: PlannerOptions' default; 0: confirmed throughout); \
                     --conservative-first-stage: the planning model's spheres in that stage instead of \
                     the approximate model's"
                );
                std::process::exit(0);
            }
            other => return Err(format!("unknown option '{other}' (see --help)").into()),
        }
    }
    Ok(a)
}

fn positive(flag: &str, v: f64) -> Result<f64, BoxError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{flag} must be positive, not {v}").into())
    }
}

/// The joint step of the exact re-validation: `--resolution`, else the
/// planning validator's motion resolution.
fn recheck_resolution(args: &Args, validator: &dyn StateValidator) -> f64 {
    args.resolution
        .or_else(|| validator.motion_resolution())
        .unwrap_or(args.planning_resolution)
}

// --- MotionPlanRequest YAML (the fields the benchmark needs) ---

#[derive(Deserialize)]
struct Request {
    start_state: StartState,
    goal_constraints: Vec<GoalConstraints>,
    #[serde(default)]
    group_name: Option<String>,
}

#[derive(Deserialize)]
struct StartState {
    joint_state: JointState,
}

#[derive(Deserialize)]
struct JointState {
    name: Vec<String>,
    position: Vec<f64>,
}

#[derive(Deserialize)]
struct GoalConstraints {
    #[serde(default)]
    joint_constraints: Vec<JointConstraint>,
}

#[derive(Deserialize)]
struct JointConstraint {
    joint_name: String,
    position: f64,
}

/// One problem, ready to plan.
struct Problem {
    set: String,
    id: String,
    scene_file: Option<PathBuf>,
    scene: Scene,
    group: String,
    tip: String,
    held: BTreeMap<String, f64>,
    start: Vec<f64>,
    goal: Vec<f64>,
}

/// What happened to one problem.
struct Outcome {
    status: String,
    /// Whether the planning validator asked the spheres first, and how long choosing took.
    spheres_first: bool,
    choice_s: f64,
    plan_s: Option<f64>,
    shortcut_s: Option<f64>,
    waypoints: usize,
    valid: Option<bool>,
    fault: Option<String>,
    direct: bool,
    iterations: usize,
    nodes: usize,
    /// Where the time of the last of the `--repeat` plans went, and that
    /// plan's time (s).
    phases: LazyPhases,
    last_s: f64,
}

fn load_mbm_problem(
    robot: &Robot,
    set: &str,
    scene_file: &Path,
    request_file: &Path,
) -> Result<Problem, BoxError> {
    let scene = Scene::from_file(scene_file)?;
    let text = std::fs::read_to_string(request_file)?;
    let req: Request =
        serde_norway::from_str(&text).map_err(|e| format!("{}: {e}", request_file.display()))?;
    let group = req.group_name.unwrap_or_else(|| "arm_with_torso".into());
    let js = &req.start_state.joint_state;
    if js.name.len() != js.position.len() {
        return Err(format!(
            "{}: start state names and positions differ in length",
            request_file.display()
        )
        .into());
    }
    let start_map: HashMap<&str, f64> = js
        .name
        .iter()
        .map(String::as_str)
        .zip(js.position.iter().copied())
        .collect();
    let goal_map: HashMap<&str, f64> = req
        .goal_constraints
        .first()
        .ok_or("no goal constraints")?
        .joint_constraints
        .iter()
        .map(|c| (c.joint_name.as_str(), c.position))
        .collect();
    // MotionBenchMaker goals put wrist_roll_link on the target.
    let tip = "wrist_roll_link".to_owned();
    let probe = arcade_core::group::load_group(robot, &group, Some(&tip), &HashMap::new())?;
    let names = probe.joint_names();
    // Held joints: the start state's values of every robot joint outside the group.
    let held: BTreeMap<String, f64> = js
        .name
        .iter()
        .zip(&js.position)
        .filter(|(n, _)| !names.contains(n) && robot.joint_index(n).is_ok())
        .map(|(n, v)| (n.clone(), *v))
        .collect();
    let pick = |m: &HashMap<&str, f64>, what: &str| -> Result<Vec<f64>, BoxError> {
        names
            .iter()
            .map(|n| {
                m.get(n.as_str())
                    .copied()
                    .ok_or_else(|| -> BoxError { format!("{what} lacks joint {n}").into() })
            })
            .collect()
    };
    let id = request_file
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("?")
        .trim_start_matches("request")
        .to_owned();
    Ok(Problem {
        set: set.to_owned(),
        id,
        scene_file: Some(scene_file.to_owned()),
        scene,
        group,
        tip,
        held,
        start: pick(&start_map, "the start state")?,
        goal: pick(&goal_map, "the goal")?,
    })
}

fn load_mbm(robot: &Robot, args: &Args, dir: &Path) -> Result<Vec<Problem>, BoxError> {
    let mut sets: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    sets.sort();
    let mut out = Vec::new();
    for set_dir in sets {
        let set = set_dir
            .file_name()
            .and_then(|s| s.to_str())
            .unwrap_or("?")
            .to_owned();
        if let Some(only) = &args.sets
            && !only.contains(&set)
        {
            continue;
        }
        let mut requests: Vec<PathBuf> = std::fs::read_dir(&set_dir)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|s| s.to_str())
                    .is_some_and(|s| s.starts_with("request") && s.ends_with(".yaml"))
            })
            .collect();
        requests.sort();
        for req in requests.into_iter().take(args.limit) {
            let name = req.file_name().and_then(|s| s.to_str()).unwrap_or_default();
            let scene_file = set_dir.join(name.replacen("request", "scene", 1));
            out.push(load_mbm_problem(robot, &set, &scene_file, &req)?);
        }
    }
    Ok(out)
}

/// Table-top problems: the gripper (pointing down, random yaw) at random
/// poses 6-30 cm above the table of each embedded task scene, by IK; pairs of
/// exactly-valid configurations.
fn tabletop_problems(
    robot: &Robot,
    acm: &Option<AllowedCollisionMatrix>,
    cfg: &Checkers,
    count: usize,
    seed: u64,
) -> Result<Vec<Problem>, BoxError> {
    let scenes = ["reach", "push", "pick_and_place", "pouring"];
    let held = BTreeMap::from([(
        "torso_lift_joint".to_owned(),
        arcade_core::task::TORSO_HEIGHT_M,
    )]);
    let held_map: HashMap<String, f64> = held.clone().into_iter().collect();
    let chain = arcade_core::group::load_group(robot, "arm", Some("gripper_link"), &held_map)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7ab1e);
    let mut out = Vec::with_capacity(count);
    for (k, name) in scenes.iter().enumerate() {
        let per = count / scenes.len() + usize::from(k < count % scenes.len());
        let scene = Scene::embedded(name)?;
        let world = make_world(robot, &chain, &scene, acm, cfg)?;
        let table = scene
            .object("table")
            .ok_or("embedded scene without a table")?;
        let (cx, cy, top, hx, hy) = match table.shape {
            arcade_core::scene::SceneShape::Box { size } => (
                table.position[0],
                table.position[1],
                table.position[2] + size[2] / 2.0,
                size[0] / 2.0,
                size[1] / 2.0,
            ),
            _ => return Err("the table is not a box".into()),
        };
        let mut solver = IkSolver::new(&chain);
        let ik = IkOptions::default();
        let home = vec![0.0; chain.dof()];
        let mut configs: Vec<Vec<f64>> = Vec::new();
        let mut tries = 0;
        while configs.len() < 2 * per && tries < 200 * per.max(1) {
            tries += 1;
            // Within reach: the near half of the table, inside its width.
            let x = rng.random_range((cx - hx + 0.05)..(cx - hx + 0.40).min(cx + hx));
            let y = rng.random_range((cy - hy + 0.1).max(-0.45)..(cy + hy - 0.1).min(0.45));
            let z = top + rng.random_range(0.06..0.30);
            let yaw = rng.random_range(-FRAC_PI_2..FRAC_PI_2);
            let target = Transform::from_xyz_rpy([x, y, z], [0.0, FRAC_PI_2, yaw]);
            let Ok(sol) = solver.solve(&IkTarget::Pose(target), Some(&home), &ik, &mut rng) else {
                continue;
            };
            if world.exact.is_valid(&sol.q) {
                configs.push(sol.q);
            }
        }
        for pair in configs.chunks_exact(2) {
            out.push(Problem {
                set: "table_top".into(),
                id: format!("{name}_{:03}", out.len()),
                scene_file: None,
                scene: scene.clone(),
                group: "arm".into(),
                tip: "gripper_link".into(),
                held: held.clone(),
                start: pair[0].clone(),
                goal: pair[1].clone(),
            });
        }
    }
    Ok(out)
}

/// The planning world, as [`World::new`] builds it (meshes included: the
/// sphere model reads them), except that
/// the fast checker's edge resolution is `fast_resolution` when given; the
/// exact checker's motion resolution (and so the planning validator's) is
/// `planning_resolution`.
fn make_world(
    robot: &Robot,
    chain: &KinematicChain,
    scene: &Scene,
    acm: &Option<AllowedCollisionMatrix>,
    cfg: &Checkers,
) -> Result<World, BoxError> {
    let mut world = make_world_at_default(robot, chain, scene, acm, cfg)?;
    world.exact = world
        .exact
        .with_motion_resolution(cfg.planning_resolution)?;
    Ok(world)
}

fn make_world_at_default(
    robot: &Robot,
    chain: &KinematicChain,
    scene: &Scene,
    acm: &Option<AllowedCollisionMatrix>,
    cfg: &Checkers,
) -> Result<World, BoxError> {
    let options = FastOptions {
        resolution_rad: cfg
            .fast_resolution
            .unwrap_or(FastOptions::default().resolution_rad),
        kernel: cfg.kernel,
        clear_tables: cfg.clear_tables,
        ..FastOptions::default()
    };
    let acm = match acm {
        Some(a) => a.clone(),
        None if arcade_core::fetch::is_fetch_like(robot) => AllowedCollisionMatrix::fetch()?,
        None => AllowedCollisionMatrix::compute(robot, &AcmOptions::default())?,
    };
    // Meshes (a user-supplied description such as the official Fetch one) are read and covered
    // by `SphereModel::from_robot` inside `World`.
    Ok(World::with_fast_options(
        robot,
        chain,
        scene,
        Some(acm),
        &options,
    )?)
}

fn plan_one(
    robot: &Robot,
    acm: &Option<AllowedCollisionMatrix>,
    p: &Problem,
    planners: &mut HashMap<(String, String), Planner>,
    args: &Args,
    seed: u64,
) -> Result<Outcome, BoxError> {
    let held: HashMap<String, f64> = p.held.clone().into_iter().collect();
    let chain: KinematicChain =
        arcade_core::group::load_group(robot, &p.group, Some(&p.tip), &held)?;
    let world = make_world(robot, &chain, &p.scene, acm, &args.checkers())?;
    // Lazy plans: the trees at a coarser step than the confirmed validator's
    // (the exact checker's motion resolution).
    let lazy = ["auto", "confirmed"].contains(&args.validator.as_str())
        && args
            .coarse_resolution
            .is_some_and(|c| c > world.exact.motion_resolution_rad());
    // The approximate checker of the lazy plans' first stage is built with
    // the world, before the validator's timing: built just before a plan, it
    // left the planning checker's data out of the caches (the table-top
    // plans, direct edges that never reach the first stage, took 38-42 us
    // at the median instead of 21-23).
    if lazy && !args.conservative_first_stage {
        world.approximate_checker()?;
    }
    let t_choice = Instant::now();
    let confirmed = match args.validator.as_str() {
        "auto" => world.planning_validator(),
        _ => world.validator(true),
    };
    let choice_s = t_choice.elapsed().as_secs_f64();
    let validator: &dyn StateValidator = match args.validator.as_str() {
        "fast" => &world.fast,
        "exact" => &world.exact,
        _ => &confirmed,
    };
    let spheres_first = confirmed.spheres_first();
    let planner = match planners.entry((p.group.clone(), p.tip.clone())) {
        std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
        std::collections::hash_map::Entry::Vacant(e) => {
            let bounds = Bounds::from_joint_limits(chain.joints().iter().map(|j| &j.limits))?;
            let options = PlannerOptions {
                time_limit: Some(args.time_limit),
                range: args.range.unwrap_or(PlannerOptions::default().range),
                balance_trees: args.balance_trees,
                batch_extensions: args.batch_extensions,
                dynamic_domain: args.dynamic_domain,
                first_stage_iterations: args.first_stage_iterations,
                opening_scale: args
                    .opening_scale
                    .unwrap_or(PlannerOptions::default().opening_scale),
                opening_iterations: args
                    .opening_iterations
                    .unwrap_or(PlannerOptions::default().opening_iterations),
                ..PlannerOptions::default()
            };
            e.insert(Planner::new(bounds, options)?)
        }
    };
    let trees = match args.coarse_resolution {
        Some(c) if lazy => Some(
            confirmed
                .with_resolution(c)?
                .with_far_end_first(args.far_end_first),
        ),
        _ => None,
    };
    // The first stage's spheres: the approximate model's (built above)
    // unless `--conservative-first-stage`.
    let first = match &trees {
        Some(trees) if !args.conservative_first_stage => Some(world.approximate_spheres(trees)?),
        Some(trees) => Some(trees.spheres_only()),
        None => None,
    };
    let mut plan_once = || {
        planner.set_seed(seed);
        let t0 = Instant::now();
        let result = match (&trees, &first) {
            // The spheres alone grow the trees first (none with
            // `--first-stage-iterations 0`).
            (Some(trees), Some(first)) => {
                planner.plan_lazy_staged(&p.start, &p.goal, first, trees, validator)
            }
            _ if ["auto", "confirmed"].contains(&args.validator.as_str()) => {
                planner.plan_staged(&p.start, &p.goal, &confirmed.spheres_only(), validator)
            }
            _ => planner.plan(&p.start, &p.goal, validator),
        };
        (result, t0.elapsed().as_secs_f64())
    };
    // The least of `--repeat` times (the same seed, so the same plan).
    let (mut result, mut plan_s) = plan_once();
    for _ in 1..args.repeat {
        let (again, s) = plan_once();
        result = again;
        plan_s = plan_s.min(s);
    }
    let mut sol = match result {
        Ok(s) => s,
        Err(e) => {
            let status = match e {
                PlanError::InvalidStart(_) => "invalid_start",
                PlanError::InvalidGoal(_) => "invalid_goal",
                PlanError::Timeout { .. } => "timeout",
                PlanError::IterationCap { .. } => "iteration_cap",
                _ => "error",
            };
            let fault = match e {
                PlanError::InvalidStart(_) => world.explain(&p.start),
                PlanError::InvalidGoal(_) => world.explain(&p.goal),
                _ => None,
            };
            return Ok(Outcome {
                status: status.into(),
                spheres_first,
                choice_s,
                plan_s: None,
                shortcut_s: None,
                waypoints: 0,
                valid: None,
                fault: fault.or_else(|| Some(e.to_string())),
                direct: false,
                iterations: 0,
                nodes: 0,
                phases: LazyPhases::default(),
                last_s: 0.0,
            });
        }
    };
    let direct = sol.stats.direct;
    let t1 = Instant::now();
    if sol.path.len() > 2 {
        let options = ShortcutOptions {
            seed,
            ..ShortcutOptions::default()
        };
        arcade_plan::planner::shortcut(&mut sol.path, validator, &options)?;
    }
    let shortcut_s = t1.elapsed().as_secs_f64();
    // Independent exact re-validation of the returned path.
    let path: Vec<Vec<f64>> = sol.path.waypoints().map(<[f64]>::to_vec).collect();
    let check = world
        .exact
        .check_path(&path, recheck_resolution(args, validator));
    let ends_ok = path.first() == Some(&p.start) && path.last() == Some(&p.goal);
    let valid = check.is_ok() && ends_ok;
    let fault = match check {
        Err(e) => {
            // Which checker let the segment through (for the report).
            let (a, b) = (&path[e.segment], &path[e.segment + 1]);
            Some(format!(
                "segment {} at {:.3}: {:?}; fast motion check {}, exact motion check at {} rad {}",
                e.segment,
                e.fraction,
                e.fault,
                if world.fast.is_motion_valid(a, b) {
                    "passes"
                } else {
                    "fails"
                },
                world.exact.motion_resolution_rad(),
                if world.exact.is_motion_valid(a, b) {
                    "passes"
                } else {
                    "fails"
                },
            ))
        }
        Ok(()) if !ends_ok => Some("the path does not run from the start to the goal".into()),
        Ok(()) => None,
    };
    Ok(Outcome {
        status: "solved".into(),
        spheres_first,
        choice_s,
        plan_s: Some(plan_s),
        shortcut_s: Some(shortcut_s),
        waypoints: path.len(),
        valid: Some(valid),
        fault,
        direct,
        iterations: sol.stats.iterations,
        nodes: sol.stats.start_tree_nodes + sol.stats.goal_tree_nodes,
        phases: sol.stats.phases,
        last_s: sol.stats.elapsed.as_secs_f64(),
    })
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn fmt_time(s: f64) -> String {
    if !s.is_finite() {
        "-".into()
    } else if s < 1e-3 {
        format!("{:.0} us", s * 1e6)
    } else if s < 1.0 {
        format!("{:.2} ms", s * 1e3)
    } else {
        format!("{s:.2} s")
    }
}

fn summarize(problems: &[Problem], outcomes: &[Outcome]) {
    let mut sets: Vec<&str> = problems.iter().map(|p| p.set.as_str()).collect();
    sets.dedup();
    println!(
        "| set | problems | solved | invalid start/goal (exact) | median plan | p95 plan | median shortcut | direct | exact re-validation |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut all: Vec<usize> = Vec::new();
    let mut rows = sets.clone();
    if sets.len() > 1 && sets.iter().all(|s| *s != "table_top") {
        rows.push("all");
    }
    for set in rows {
        let idx: Vec<usize> = (0..problems.len())
            .filter(|&i| set == "all" || problems[i].set == set)
            .collect();
        if set != "all" {
            all.extend(&idx);
        }
        let solved: Vec<&Outcome> = idx
            .iter()
            .map(|&i| &outcomes[i])
            .filter(|o| o.plan_s.is_some())
            .collect();
        let invalid = idx
            .iter()
            .filter(|&&i| outcomes[i].status.starts_with("invalid"))
            .count();
        let mut t: Vec<f64> = solved.iter().filter_map(|o| o.plan_s).collect();
        t.sort_by(f64::total_cmp);
        let mut sc: Vec<f64> = solved.iter().filter_map(|o| o.shortcut_s).collect();
        sc.sort_by(f64::total_cmp);
        let ok = solved.iter().filter(|o| o.valid == Some(true)).count();
        let direct = solved.iter().filter(|o| o.direct).count();
        println!(
            "| {set} | {} | {} | {invalid} | {} | {} | {} | {direct} | {ok}/{} valid |",
            idx.len(),
            solved.len(),
            fmt_time(percentile(&t, 0.5)),
            fmt_time(percentile(&t, 0.95)),
            fmt_time(percentile(&sc, 0.5)),
            solved.len()
        );
    }
    for (p, o) in problems.iter().zip(outcomes) {
        if o.valid == Some(false) {
            println!(
                "  INVALID PATH {}/{}: {}",
                p.set,
                p.id,
                o.fault.as_deref().unwrap_or("?")
            );
        }
    }
}

/// Where the lazy plans' time went ([`LazyPhases`]), per set: the phases of
/// the last of the `--repeat` plans of each solved problem, summed, and their
/// share of those plans' summed time (the rest: the checks of the
/// arguments and the options' bookkeeping; the start and goal checks are in
/// the direct edge's phase). Nothing without lazy plans.
fn phases_table(problems: &[Problem], outcomes: &[Outcome]) {
    if outcomes.iter().all(|o| o.phases == LazyPhases::default()) {
        return;
    }
    println!(
        "\nWhere the lazy plans' time goes (the last plan of each solved problem, summed; \
         share of the plans' time):\n"
    );
    println!(
        "| set | solved | plans | direct edge (fine) | trees | path check (fine) | repair | rest |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut sets: Vec<&str> = problems.iter().map(|p| p.set.as_str()).collect();
    sets.dedup();
    if sets.len() > 1 {
        sets.push("all");
    }
    for set in sets {
        let solved: Vec<&Outcome> = problems
            .iter()
            .zip(outcomes)
            .filter(|(p, o)| (set == "all" || p.set == set) && o.plan_s.is_some())
            .map(|(_, o)| o)
            .collect();
        let total: f64 = solved.iter().map(|o| o.last_s).sum();
        let sum = |f: &dyn Fn(&LazyPhases) -> Duration| -> f64 {
            solved.iter().map(|o| f(&o.phases).as_secs_f64()).sum()
        };
        let parts = [
            sum(&|p| p.direct),
            sum(&|p| p.trees),
            sum(&|p| p.path_check),
            sum(&|p| p.repair),
        ];
        let rest = total - parts.iter().sum::<f64>();
        let cell = |t: f64| format!("{} ({:.0} %)", fmt_time(t), 100.0 * t / total.max(1e-12));
        println!(
            "| {set} | {} | {} | {} | {} | {} | {} | {} |",
            solved.len(),
            fmt_time(total),
            cell(parts[0]),
            cell(parts[1]),
            cell(parts[2]),
            cell(parts[3]),
            cell(rest)
        );
    }
}

/// On-CPU time of this thread (ns), from Linux's schedstat; wall time elsewhere.
fn cpu_ns(start: Instant) -> u128 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u128>().ok())
        .unwrap_or_else(|| start.elapsed().as_nanos())
}

/// Configurations per CPU-second and per wall-second of `f` (which checks `n`).
fn rate(f: &mut dyn FnMut() -> usize, n: usize, min_ms: u128) -> (f64, f64) {
    let t0 = Instant::now();
    let (c0, w0) = (cpu_ns(t0), Instant::now());
    let mut reps = 0usize;
    let mut sink = 0usize;
    while w0.elapsed().as_millis() < min_ms || reps < 2 {
        sink += f();
        reps += 1;
    }
    let cpu = (cpu_ns(t0) - c0).max(1) as f64 * 1e-9;
    let wall = w0.elapsed().as_secs_f64();
    black_box(sink);
    let total = (n * reps) as f64;
    (total / cpu, total / wall)
}

/// Collision checks per second: the fast checker one at a time and batched,
/// and the exact checker, on uniform ("mixed") and collision-free ("free")
/// configurations of one group in one scene.
fn rates(label: &str, world: &World, chain: &KinematicChain, seed: u64) -> Value {
    let dof = chain.dof();
    let n = 4096;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut mixed = Vec::with_capacity(n * dof);
    for _ in 0..n {
        mixed.extend(common::random_q(chain, &mut rng));
    }
    let mut free = Vec::with_capacity(n * dof);
    let mut guard = 0;
    while free.len() < n * dof && guard < 200 * n {
        guard += 1;
        let q = common::random_q(chain, &mut rng);
        if world.fast.is_valid(&q) {
            free.extend(q);
        }
    }
    let mut rows = Vec::new();
    let fixed = world.fast.fixed_collisions();
    println!(
        "{label}: fast checker {} moving spheres, {} obstacles; {} of {} uniform samples found \
         free by it; contacts of fixed links (every configuration invalid): {}",
        world.fast.moving_sphere_count(),
        world.fast.obstacle_count(),
        free.len() / dof,
        guard,
        if fixed.is_empty() {
            "none".to_owned()
        } else {
            format!(
                "{} (first: '{}' - '{}')",
                fixed.len(),
                fixed[0].link,
                fixed[0].other
            )
        }
    );
    println!(
        "| scene, group | set | checker | M configs per CPU-second | M configs per wall-second |"
    );
    println!("|---|---|---|---|---|");
    for (set, qs) in [("mixed", &mixed), ("free", &free)] {
        let m = qs.len() / dof;
        if m == 0 {
            continue;
        }
        let fast = &world.fast;
        let mut entries: Vec<(String, (f64, f64))> = Vec::new();
        entries.push((
            "fast, one at a time".into(),
            rate(
                &mut || qs.chunks(dof).filter(|q| fast.is_valid(q)).count(),
                m,
                600,
            ),
        ));
        let mut out = vec![false; m];
        let mut batched = |name: &str, checker: &FastChecker| {
            (
                format!(
                    "{name}, batched ({:?} x{})",
                    checker.kernel(),
                    checker.kernel().lanes()
                ),
                rate(
                    &mut || {
                        let _ = checker.check_batch(qs, &mut out);
                        usize::from(out[0])
                    },
                    m,
                    600,
                ),
            )
        };
        entries.push(batched("fast", fast));
        // The approximate model of the lazy plans' first stage (not
        // conservative), on the same configurations.
        if let Ok(approximate) = world.approximate_checker() {
            entries.push(batched("approximate model (first stage)", approximate));
        }
        let k = 256.min(m);
        let exact = &world.exact;
        entries.push((
            "exact (parry3d), one at a time".into(),
            rate(
                &mut || {
                    qs[..k * dof]
                        .chunks(dof)
                        .filter(|q| exact.is_valid(q))
                        .count()
                },
                k,
                400,
            ),
        ));
        for (name, (c, w)) in entries {
            println!(
                "| {label} | {set} | {name} | {:.3} | {:.3} |",
                c / 1e6,
                w / 1e6
            );
            rows.push(json!({"scene": label, "set": set, "checker": name, "per_cpu_s": c, "per_wall_s": w}));
        }
    }
    Value::Array(rows)
}

fn problem_json(p: &Problem, o: &Outcome, chain_names: &[String]) -> Value {
    json!({
        "set": p.set,
        "id": p.id,
        "scene_file": p.scene_file.as_ref().map(|f| f.display().to_string()),
        "embedded_scene": if p.scene_file.is_none() { Some(p.scene.name.clone()) } else { None },
        "group": p.group,
        "tip": p.tip,
        "held": p.held,
        "joint_names": chain_names,
        "start": p.start,
        "goal": p.goal,
        "status": o.status,
        "spheres_first": o.spheres_first,
        "plan_s": o.plan_s,
        "shortcut_s": o.shortcut_s,
        "waypoints": o.waypoints,
        "valid": o.valid,
        "direct": o.direct,
        "iterations": o.iterations,
        "nodes": o.nodes,
        "phases_s": o.plan_s.map(|_| json!({
            "direct": o.phases.direct.as_secs_f64(),
            "trees": o.phases.trees.as_secs_f64(),
            "path_check": o.phases.path_check.as_secs_f64(),
            "repair": o.phases.repair.as_secs_f64(),
            "plan": o.last_s,
        })),
        "fault": o.fault,
    })
}

fn run() -> Result<(), BoxError> {
    let args = parse_args()?;
    let robot = match &args.urdf {
        None => arcade_core::fetch::fetch()?,
        Some(path) => {
            let mut packages = PackageResolver::new();
            for d in &args.package_dirs {
                packages = packages.with_search_dir(d);
            }
            if args.package_dirs.is_empty()
                && let Some(up) = path.parent().and_then(Path::parent).and_then(Path::parent)
            {
                // <dir>/<package>/robots/robot.urdf: <dir> holds the package.
                packages = packages.with_search_dir(up);
            }
            arcade_core::fetch::load_robot(Some(path), &LoadOptions { packages })?
        }
    };
    let acm = match &args.srdf {
        Some(f) => Some(AllowedCollisionMatrix::from_srdf_file(f)?),
        None => None,
    };
    let recheck = args.resolution.unwrap_or(match args.validator.as_str() {
        "fast" => args
            .fast_resolution
            .unwrap_or(FastOptions::default().resolution_rad),
        _ => args.planning_resolution,
    });
    println!(
        "robot: {} ({}), ACM: {}, planner time limit {:?}, validator {} (motions every {} rad; \
         {}), exact re-validation every {} rad",
        robot.name,
        robot.origin,
        args.srdf
            .as_ref()
            .map_or("default (embedded Fetch's, or computed)".into(), |p| p
                .display()
                .to_string()),
        args.time_limit,
        args.validator,
        if args.validator == "fast" {
            args.fast_resolution
                .unwrap_or(FastOptions::default().resolution_rad)
        } else {
            args.planning_resolution
        },
        match args.coarse_resolution {
            Some(c) if ["auto", "confirmed"].contains(&args.validator.as_str()) => format!(
                "lazy plans: trees every {c} rad, their first stage on the {} model's spheres, \
                     path edges at the planning resolution",
                if args.conservative_first_stage {
                    "planning"
                } else {
                    "approximate"
                }
            ),
            _ => "no lazy plans".to_owned(),
        },
        recheck
    );
    let mut report = serde_json::Map::new();
    report.insert(
        "config".into(),
        json!({
            "urdf": args.urdf.as_ref().map(|p| p.display().to_string()),
            "package_dirs": args.package_dirs.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "srdf": args.srdf.as_ref().map(|p| p.display().to_string()),
            "time_limit_s": args.time_limit.as_secs_f64(),
            "resolution": recheck,
            "planning_resolution": args.planning_resolution,
            "coarse_resolution": args.coarse_resolution,
            "range": args.range.unwrap_or(PlannerOptions::default().range),
            "opening_scale": args.opening_scale.unwrap_or(PlannerOptions::default().opening_scale),
            "opening_iterations": args.opening_iterations.unwrap_or(PlannerOptions::default().opening_iterations),
            "balance_trees": args.balance_trees,
            "batch_extensions": args.batch_extensions,
            "dynamic_domain": args.dynamic_domain.map(|d| json!({"radius": d.radius, "alpha": d.alpha, "min_radius": d.min_radius})),
            "far_end_first": args.far_end_first,
            "conservative_first_stage": args.conservative_first_stage,
            "validator": args.validator,
            "seed": args.seed,
        }),
    );
    let mut planners = HashMap::new();
    let mut sections: Vec<(&str, Vec<Problem>)> = Vec::new();
    if let Some(dir) = &args.mbm_dir {
        sections.push(("mbm", load_mbm(&robot, &args, dir)?));
    }
    if args.tabletop > 0 {
        sections.push((
            "tabletop",
            tabletop_problems(&robot, &acm, &args.checkers(), args.tabletop, args.seed)?,
        ));
    }
    for (key, problems) in &sections {
        println!("\n## {key}: {} problems", problems.len());
        let mut outcomes = Vec::with_capacity(problems.len());
        let mut rows = Vec::with_capacity(problems.len());
        for (i, p) in problems.iter().enumerate() {
            let o = plan_one(
                &robot,
                &acm,
                p,
                &mut planners,
                &args,
                args.seed.wrapping_add(i as u64),
            )?;
            let held: HashMap<String, f64> = p.held.clone().into_iter().collect();
            let names = arcade_core::group::load_group(&robot, &p.group, Some(&p.tip), &held)?
                .joint_names();
            rows.push(problem_json(p, &o, &names));
            outcomes.push(o);
        }
        summarize(problems, &outcomes);
        phases_table(problems, &outcomes);
        if args.validator == "auto" {
            let mut choice: Vec<f64> = outcomes.iter().map(|o| o.choice_s).collect();
            choice.sort_by(f64::total_cmp);
            println!(
                "\nauto validator: spheres first in {} of {} worlds, the exact checker alone in the \
                 others; timing the choice took {} (median, per world, not in the plan times)",
                outcomes.iter().filter(|o| o.spheres_first).count(),
                outcomes.len(),
                fmt_time(percentile(&choice, 0.5))
            );
        }
        report.insert((*key).into(), Value::Array(rows));
        if args.conservatism > 0 {
            let c = conservatism(&robot, &acm, problems, &args)?;
            report.insert(format!("{key}_conservatism"), c);
        }
    }
    if args.rates {
        println!("\n## collision checks per second (one thread)");
        let held = HashMap::from([(
            "torso_lift_joint".to_owned(),
            arcade_core::task::TORSO_HEIGHT_M,
        )]);
        let chain = arcade_core::group::load_group(&robot, "arm", Some("gripper_link"), &held)?;
        let scene = Scene::embedded("pick_and_place")?;
        let world = make_world(&robot, &chain, &scene, &acm, &args.checkers())?;
        let mut rows = match rates("pick_and_place, arm", &world, &chain, 1) {
            Value::Array(r) => r,
            _ => Vec::new(),
        };
        if let Some((_, problems)) = sections.iter().find(|(k, _)| *k == "mbm")
            && let Some(p) = problems.first()
        {
            let held: HashMap<String, f64> = p.held.clone().into_iter().collect();
            let chain = arcade_core::group::load_group(&robot, &p.group, Some(&p.tip), &held)?;
            let world = make_world(&robot, &chain, &p.scene, &acm, &args.checkers())?;
            let label = format!("{}/{}, {}", p.set, p.id, p.group);
            if let Value::Array(r) = rates(&label, &world, &chain, 2) {
                rows.extend(r);
            }
        }
        report.insert("rates".into(), Value::Array(rows));
    }
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string(&Value::Object(report))?)?;
        println!("\nwrote {}", path.display());
    }
    Ok(())
}

/// How conservative the fast checker is in these worlds: `--conservatism N`
/// random configurations per world (uniform within the joint limits), each
/// checked by both checkers; the share the spheres flag among the exactly
/// free ones, and which (link, other) contacts the spheres report there.
fn conservatism(
    robot: &Robot,
    acm: &Option<AllowedCollisionMatrix>,
    problems: &[Problem],
    args: &Args,
) -> Result<Value, BoxError> {
    let (mut free, mut flagged, mut missed) = (0usize, 0usize, 0usize);
    let mut pairs: BTreeMap<(String, String), usize> = BTreeMap::new();
    for (i, p) in problems.iter().enumerate() {
        let held: HashMap<String, f64> = p.held.clone().into_iter().collect();
        let chain = arcade_core::group::load_group(robot, &p.group, Some(&p.tip), &held)?;
        let world = make_world(robot, &chain, &p.scene, acm, &args.checkers())?;
        let mut rng = ChaCha8Rng::seed_from_u64(args.seed.wrapping_add(i as u64));
        for _ in 0..args.conservatism {
            let q = common::random_q(&chain, &mut rng);
            let (exact, fast) = (world.exact.is_valid(&q), world.fast.is_valid(&q));
            missed += usize::from(fast && !exact);
            if exact {
                free += 1;
                if !fast {
                    flagged += 1;
                    for c in world.fast.collisions(&q)? {
                        *pairs.entry((c.link, c.other)).or_default() += 1;
                    }
                }
            }
        }
    }
    println!(
        "\nfast checker conservatism: of {free} exactly free random configurations the spheres \
         flag {flagged} ({:.1}%); spheres free where the exact checker is not: {missed}",
        100.0 * flagged as f64 / free.max(1) as f64
    );
    let mut top: Vec<_> = pairs.into_iter().collect();
    top.sort_by_key(|e| std::cmp::Reverse(e.1));
    println!("| link | other | flagged configurations |\n|---|---|---|");
    for ((l, o), n) in top.iter().take(15) {
        println!("| {l} | {o} | {n} |");
    }
    Ok(json!({
        "free": free,
        "flagged": flagged,
        "missed": missed,
        "pairs": top.iter().map(|((l, o), n)| json!([l, o, n])).collect::<Vec<_>>(),
    }))
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mbm_bench: {e}");
            ExitCode::from(2)
        }
    }
}
