//! Errors of `arcade-core`.

use std::path::PathBuf;

/// Everything that can go wrong in `arcade-core`.
///
/// Messages are one line, say what is wrong first and put the file (if any) last.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("cannot {action} {}", path.display())]
    Io {
        /// What was being done ("read", "write", "rename").
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The URDF text is not valid XML or not a valid URDF.
    #[error("malformed URDF ({message}) in {origin}")]
    UrdfParse {
        /// What the parser said, on one line.
        message: String,
        /// The file or description the text came from.
        origin: String,
    },
    /// A joint type we do not support (floating, planar, spherical).
    #[error("joint '{joint}' has unsupported type '{kind}' in {origin}")]
    UnsupportedJointType {
        /// The joint.
        joint: String,
        /// Its type as written.
        kind: String,
        /// Where the robot came from.
        origin: String,
    },
    /// Mimic joints are not supported.
    #[error("joint '{joint}' mimics '{mimicked}': mimic joints are not supported, in {origin}")]
    MimicJoint {
        /// The mimicking joint.
        joint: String,
        /// The joint it follows.
        mimicked: String,
        /// Where the robot came from.
        origin: String,
    },
    /// The links and joints do not form a tree.
    #[error("invalid kinematic tree: {reason}, in {origin}")]
    InvalidTree {
        /// Why.
        reason: String,
        /// Where the robot came from.
        origin: String,
    },
    /// A link name that the robot does not have.
    #[error("unknown link '{link}' (robot '{robot}' has: {available})")]
    UnknownLink {
        /// The name asked for.
        link: String,
        /// The robot's name.
        robot: String,
        /// Some of the robot's links, comma separated.
        available: String,
    },
    /// A joint name that the robot or group does not have.
    #[error("unknown joint '{joint}' (expected one of: {available})")]
    UnknownJoint {
        /// The name asked for.
        joint: String,
        /// The joints that exist, comma separated.
        available: String,
    },
    /// A planning group name that is not defined.
    #[error("unknown planning group '{group}' (robot '{robot}' has: {available})")]
    UnknownGroup {
        /// The name asked for.
        group: String,
        /// The robot.
        robot: String,
        /// The defined groups.
        available: String,
    },
    /// There is no kinematic path from the base link down to the tip link.
    #[error("no kinematic path from base link '{base}' to tip link '{tip}' in robot '{robot}'")]
    NoPath {
        /// The base link.
        base: String,
        /// The tip link.
        tip: String,
        /// The robot.
        robot: String,
    },
    /// A joint is listed in a group but is not on its chain, or not movable.
    #[error("joint '{joint}' is not a movable joint on the chain from '{base}' to '{tip}'")]
    JointNotOnChain {
        /// The joint.
        joint: String,
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
    },
    /// A vector has the wrong number of entries.
    #[error("{what}: expected {expected} values, got {found}")]
    DimensionMismatch {
        /// What the vector is.
        what: String,
        /// Expected length.
        expected: usize,
        /// Actual length.
        found: usize,
    },
    /// A value is NaN or infinite.
    #[error("{what}: entry {index} is not finite ({value})")]
    NonFinite {
        /// What the vector is.
        what: String,
        /// Index of the bad entry.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A joint value lies outside the joint's limits.
    #[error("joint '{joint}' value {position} is outside its limits [{lower}, {upper}]")]
    OutOfLimits {
        /// The joint.
        joint: String,
        /// The value.
        position: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// IK found no configuration within tolerance.
    #[error(
        "IK failed after {attempts} attempts: best residual {position_residual_m:.3e} m, {rotation_residual_rad:.3e} rad (tolerance {position_tolerance_m:.1e} m, {rotation_tolerance_rad:.1e} rad)"
    )]
    IkFailed {
        /// Attempts made (the seed plus restarts).
        attempts: usize,
        /// Best position error reached.
        position_residual_m: f64,
        /// Best orientation error reached (0 for position-only targets).
        rotation_residual_rad: f64,
        /// The position tolerance asked for.
        position_tolerance_m: f64,
        /// The orientation tolerance asked for.
        rotation_tolerance_rad: f64,
    },
    /// A `package://` URI could not be resolved.
    #[error("cannot resolve '{uri}': package '{package}' not found (searched: {searched})")]
    PackageNotFound {
        /// The URI.
        uri: String,
        /// The package name.
        package: String,
        /// Directories searched.
        searched: String,
    },
    /// An invalid option value.
    #[error("invalid {what}: {reason}")]
    InvalidArgument {
        /// The option.
        what: String,
        /// Why it is invalid.
        reason: String,
    },
    /// A dataset or bag file (MCAP) is malformed, incomplete, or not what was expected.
    #[error("{reason}, in {}", path.display())]
    Dataset {
        /// What is wrong, on one line.
        reason: String,
        /// The file.
        path: PathBuf,
    },
    /// A CDR-encoded message is malformed (truncated, garbage, wrong encapsulation).
    #[error("malformed CDR data: {reason}")]
    Cdr {
        /// What is wrong, with the byte offset.
        reason: String,
    },
    /// A scene file (ARCADE scene or MoveIt PlanningScene YAML) or a mesh file it
    /// names is malformed or holds an invalid value.
    #[error("invalid scene: {reason}, in {origin}")]
    Scene {
        /// What is wrong, on one line, with the field (`objects[2].shape.size`) where known.
        reason: String,
        /// The file (or description) the scene or mesh came from.
        origin: String,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Returns an error naming the first non-finite value of `values`.
pub fn check_finite(what: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(Error::NonFinite {
            what: what.to_owned(),
            index,
            value: values[index],
        }),
    }
}

/// Returns an error when `values` does not have `expected` entries.
pub fn check_len(what: &str, expected: usize, found: usize) -> Result<()> {
    if expected == found {
        Ok(())
    } else {
        Err(Error::DimensionMismatch {
            what: what.to_owned(),
            expected,
            found,
        })
    }
}
