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

/// What a robot's collider overlaps among the rigid bodies.
#[derive(Clone, Copy)]
enum RigidBody {
    /// `objects[i]`.
    Object(usize),
    /// Collider `c` of `robots[r]`.
    Link(usize, usize),
}

/// One of a robot's colliders overlapping a rigid body.
struct RigidOverlap {
    collider: usize,
    other: RigidBody,
    /// Positive inside; negative is the gap, m.
    depth_m: f64,
}

impl Plant {
    /// The rigid objects and other robots' links that robot `id`'s links
    /// touch now (closer than `gap_m`, or inside), each once:
    /// `link 'pad' on object 'pedestal' (fixed)`.
    pub fn touching(&self, id: super::RobotId, gap_m: f64) -> Vec<String> {
        let ri = id.index();
        if ri >= self.robots.len() {
            return Vec::new();
        }
        let mut found: Vec<String> = Vec::new();
        for o in self.rigid_overlaps(ri, |rj| rj != ri, -gap_m) {
            let other = match o.other {
                RigidBody::Object(i) if self.objects[i].fixed => {
                    format!("{} (fixed)", self.body_name(o.other))
                }
                _ => self.body_name(o.other),
            };
            let entry = format!("link '{}' on {other}", self.link_name(ri, o.collider));
            if !found.contains(&entry) {
                found.push(entry);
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
        for (ri, robot) in self.robots.iter().enumerate() {
            // Each pair of robots once.
            let rigid = self.rigid_overlaps(ri, |rj| rj > ri, tolerance_m);
            for (ci, c) in robot.colliders.iter().enumerate() {
                // The sponge: its deepest node inside the collider.
                if let Some(sponge) = &self.sponge {
                    let col = &self.world.colliders[c.handle];
                    let depth = sponge
                        .state
                        .pos
                        .iter()
                        .map(|x| {
                            let p = vec_to_glam(x);
                            let proj = col.shape().project_point(col.position(), p, false);
                            if proj.is_inside {
                                (proj.point - p).length()
                            } else {
                                0.0
                            }
                        })
                        .fold(0.0, f64::max);
                    if depth > tolerance_m {
                        found.push(Interpenetration {
                            robot_body: self.body_name(RigidBody::Link(ri, ci)),
                            other: "the sponge".into(),
                            depth_m: depth,
                        });
                    }
                }
                for o in rigid.iter().filter(|o| o.collider == ci) {
                    found.push(Interpenetration {
                        robot_body: self.body_name(RigidBody::Link(ri, ci)),
                        other: self.body_name(o.other),
                        depth_m: o.depth_m,
                    });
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

    /// The overlaps of robot `ri`'s colliders deeper than `depth_m`
    /// (negative: closer than that gap) with the rigid objects and the
    /// links of the robots `with_robot` accepts.
    fn rigid_overlaps(
        &self,
        ri: usize,
        with_robot: impl Fn(usize) -> bool,
        depth_m: f64,
    ) -> Vec<RigidOverlap> {
        let prediction_m = (-depth_m).max(0.0);
        let mut others: Vec<(RigidBody, rapier3d_f64::prelude::ColliderHandle)> =
            (0..self.objects.len())
                .map(|i| (RigidBody::Object(i), self.objects[i].collider))
                .collect();
        for (rj, other) in self
            .robots
            .iter()
            .enumerate()
            .filter(|(rj, _)| with_robot(*rj))
        {
            for (cj, oc) in other.colliders.iter().enumerate() {
                others.push((RigidBody::Link(rj, cj), oc.handle));
            }
        }
        let mut found = Vec::new();
        for (ci, c) in self.robots[ri].colliders.iter().enumerate() {
            let col = &self.world.colliders[c.handle];
            for &(other, handle) in &others {
                let o = &self.world.colliders[handle];
                if let Ok(Some(contact)) = query::contact(
                    col.position(),
                    col.shape(),
                    o.position(),
                    o.shape(),
                    prediction_m,
                ) && -contact.dist > depth_m
                {
                    found.push(RigidOverlap {
                        collider: ci,
                        other,
                        depth_m: -contact.dist,
                    });
                }
            }
        }
        found
    }

    /// The link collider `ci` of robot `ri` belongs to.
    fn link_name(&self, ri: usize, ci: usize) -> &str {
        let r = &self.robots[ri];
        r.link_names
            .get(r.colliders[ci].link)
            .map_or("?", String::as_str)
    }

    /// `object 'pedestal'`, `robot 'slave1' link 'pad'`.
    fn body_name(&self, b: RigidBody) -> String {
        match b {
            RigidBody::Object(i) => format!("object '{}'", self.objects[i].name),
            RigidBody::Link(r, c) => {
                format!(
                    "robot '{}' link '{}'",
                    self.robots[r].name,
                    self.link_name(r, c)
                )
            }
        }
    }
}
