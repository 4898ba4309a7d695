//! Planning groups: named chains of a robot.

use std::collections::HashMap;

use crate::chain::{GroupSpec, KinematicChain};
use crate::error::{Error, Result};
use crate::fetch::{fetch_group, is_fetch_like};
use crate::robot::Robot;

/// The groups a robot offers: Fetch's `arm` and `arm_with_torso` for a robot
/// with Fetch's joints; otherwise one group `chain` from the root link to the
/// link with the most movable joints above it.
pub fn planning_groups(robot: &Robot) -> Vec<GroupSpec> {
    if is_fetch_like(robot) {
        return ["arm", "arm_with_torso"]
            .iter()
            .filter_map(|g| fetch_group(g, "gripper_link"))
            .collect();
    }
    let depth = |mut l: usize| {
        let mut n = 0;
        while let Some(j) = robot.links[l].parent_joint {
            if robot.joints[j].kind.is_movable() {
                n += 1;
            }
            l = robot.joints[j].parent;
        }
        n
    };
    let tip = (0..robot.links.len()).max_by_key(|&l| (depth(l), std::cmp::Reverse(l)));
    match tip {
        Some(t) if t != 0 => vec![GroupSpec {
            name: "chain".to_owned(),
            base_link: robot.links[0].name.clone(),
            tip_link: robot.links[t].name.clone(),
            joints: None,
        }],
        _ => Vec::new(),
    }
}

/// Builds group `name` of `robot`, optionally with another tip link, holding the
/// joints outside the group at `held` (0 where not given).
pub fn load_group(
    robot: &Robot,
    name: &str,
    tip: Option<&str>,
    held: &HashMap<String, f64>,
) -> Result<KinematicChain> {
    let groups = planning_groups(robot);
    let mut spec = groups
        .iter()
        .find(|g| g.name == name)
        .cloned()
        .ok_or_else(|| Error::UnknownGroup {
            group: name.to_owned(),
            robot: robot.name.clone(),
            available: groups
                .iter()
                .map(|g| g.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })?;
    if let Some(t) = tip {
        spec.tip_link = t.to_owned();
    }
    KinematicChain::new(robot, &spec, held)
}
