//! What overlaps at the start: a robot's colliders inside the sponge, a
//! rigid object or another robot deeper than a tolerance. A scene whose
//! pads start inside something runs, but nothing it measures means what it
//! should, so the scene's compile turns these into warnings. And what a
//! robot's links touch at the end, which names what a saturated arm was
//! pushing against.

use super::Plant;
use super::convert::vec_to_glam;
use rapier3d_f64::parry::query;

/// Two bodies that overlap at the start.
#[derive(Debug, Clone, PartialEq)]
pub struct Interpenetration {
    /// The robot's body: `robot 'slave1' link 'pad'`.
    pub robot_body: String,
    /// What it is inside: `the sponge`, `object 'pedestal'`, another
    /// robot's link.
    pub other: String,
    /// How deep, m.
    pub depth_m: f64,
}

impl std::fmt::Display for Interpenetration {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} starts {:.1} mm inside {}",
            self.robot_body,
            self.depth_m * 1e3,
            self.other
        )
    }
}

impl Plant {
    /// The rigid objects and other robots' links that robot `id`'s links
    /// touch now (closer than `gap_m`, or inside), each once:
    /// `link 'pad' on object 'pedestal' (fixed)`.
    pub fn touching(&self, id: super::RobotId, gap_m: f64) -> Vec<String> {
        let Some(robot) = self.robots.get(id.index()) else {
            return Vec::new();
        };
        let link_name = |r: &super::robot::PlantRobot, ci: usize| {
            r.link_names
                .get(r.colliders[ci].link)
                .map_or("?", String::as_str)
                .to_string()
        };
        let mut found: Vec<String> = Vec::new();
        for (ci, c) in robot.colliders.iter().enumerate() {
            let col = &self.world.colliders[c.handle];
            let near = |handle: rapier3d_f64::prelude::ColliderHandle| {
                let o = &self.world.colliders[handle];
                matches!(
                    query::contact(col.position(), col.shape(), o.position(), o.shape(), gap_m),
                    Ok(Some(contact)) if contact.dist < gap_m
                )
            };
            let mut add = |what: String| {
                let entry = format!("link '{}' on {what}", link_name(robot, ci));
                if !found.contains(&entry) {
                    found.push(entry);
                }
            };
            for object in &self.objects {
                if near(object.collider) {
                    let fixed = if object.fixed { " (fixed)" } else { "" };
                    add(format!("object '{}'{fixed}", object.name));
                }
            }
            for other in self.robots.iter().filter(|o| o.name != robot.name) {
                for (cj, oc) in other.colliders.iter().enumerate() {
                    if near(oc.handle) {
                        add(format!(
                            "robot '{}' link '{}'",
                            other.name,
                            link_name(other, cj)
                        ));
                    }
                }
            }
        }
        found
    }

    /// Every overlap deeper than `tolerance_m` now, between a robot's links
    /// and the sponge (its nodes: a lattice coarser than the overlap may
    /// miss it), a rigid object, or another robot's links (a robot's own
    /// links may touch at their joints), the deepest per pair of bodies.
    pub fn interpenetrations(&self, tolerance_m: f64) -> Vec<Interpenetration> {
        let mut found = Vec::new();
        let body = |ri: usize, ci: usize| {
            let r = &self.robots[ri];
            let link = r.colliders[ci].link;
            format!(
                "robot '{}' link '{}'",
                r.name,
                r.link_names.get(link).map_or("?", String::as_str)
            )
        };
        for (ri, robot) in self.robots.iter().enumerate() {
            for (ci, c) in robot.colliders.iter().enumerate() {
                let col = &self.world.colliders[c.handle];
                let (shape, pose) = (col.shape(), col.position());
                // The sponge: its deepest node inside the collider.
                if let Some(sponge) = &self.sponge {
                    let depth = sponge
                        .state
                        .pos
                        .iter()
                        .map(|x| {
                            let p = vec_to_glam(x);
                            let proj = shape.project_point(pose, p, false);
                            if proj.is_inside {
                                (proj.point - p).length()
                            } else {
                                0.0
                            }
                        })
                        .fold(0.0, f64::max);
                    if depth > tolerance_m {
                        found.push(Interpenetration {
                            robot_body: body(ri, ci),
                            other: "the sponge".into(),
                            depth_m: depth,
                        });
                    }
                }
                let mut against = |other: String, handle: rapier3d_f64::prelude::ColliderHandle| {
                    let o = &self.world.colliders[handle];
                    if let Ok(Some(contact)) =
                        query::contact(pose, shape, o.position(), o.shape(), 0.0)
                        && -contact.dist > tolerance_m
                    {
                        found.push(Interpenetration {
                            robot_body: body(ri, ci),
                            other,
                            depth_m: -contact.dist,
                        });
                    }
                };
                for object in &self.objects {
                    against(format!("object '{}'", object.name), object.collider);
                }
                // Each pair of robots once.
                for (rj, other) in self.robots.iter().enumerate().skip(ri + 1) {
                    for (cj, oc) in other.colliders.iter().enumerate() {
                        against(body(rj, cj), oc.handle);
                    }
                }
            }
        }
        // A link may have several colliders: its deepest, once.
        let mut deepest: Vec<Interpenetration> = Vec::new();
        for f in found {
            match deepest
                .iter_mut()
                .find(|d| d.robot_body == f.robot_body && d.other == f.other)
            {
                Some(d) => d.depth_m = d.depth_m.max(f.depth_m),
                None => deepest.push(f),
            }
        }
        deepest
    }
}
