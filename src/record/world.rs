//! What the 3D view shows: robot geometry, link poses, the sponge, contact
//! arrows, free objects, and the embedded blueprint.

use super::{RecordError, Recorder, layout};
use crate::model::{RobotModel, ShapeKind};
use nalgebra::{Isometry3, Vector3};
use rerun::blueprint::{Blueprint, Horizontal, Spatial3DView, TimeSeriesView, Vertical};

fn err(rec: &Recorder, e: impl std::fmt::Display) -> RecordError {
    RecordError::Sdk {
        path: rec.final_path.clone(),
        message: e.to_string(),
    }
}

fn transform(iso: &Isometry3<f64>) -> rerun::Transform3D {
    let t = iso.translation.vector;
    let q = iso.rotation;
    rerun::Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
    )
}

/// Colour of a robot's geometry by role.
fn color(master: bool) -> rerun::Color {
    if master {
        rerun::Color::from_rgb(90, 140, 220)
    } else {
        rerun::Color::from_rgb(220, 140, 60)
    }
}

/// Static shapes of every link (visuals, or collisions where a link has no
/// visual) and of an extra pad.
pub fn log_robot_geometry(
    rec: &Recorder,
    name: &str,
    model: &RobotModel,
    master: bool,
    extra_pad: Option<(Vector3<f64>, Isometry3<f64>)>,
) -> Result<(), RecordError> {
    let s = rec.stream();
    for (li, link) in model.links.iter().enumerate() {
        let mut shapes: Vec<(ShapeKind, Isometry3<f64>)> = if link.visuals.is_empty() {
            link.collisions
                .iter()
                .map(|c| (c.kind.clone(), c.link_from_shape))
                .collect()
        } else {
            link.visuals
                .iter()
                .map(|c| (c.kind.clone(), c.link_from_shape))
                .collect()
        };
        if li == model.ee_link
            && let Some((size, pose)) = extra_pad
        {
            shapes.push((ShapeKind::Box { size }, pose));
        }
        for (i, (kind, pose)) in shapes.iter().enumerate() {
            let path = layout::link_shape(name, &link.name, i);
            s.log_static(path.as_str(), &transform(pose))
                .map_err(|e| err(rec, e))?;
            let c = color(master);
            let r = match kind {
                ShapeKind::Box { size } => s.log_static(
                    path.as_str(),
                    &rerun::Boxes3D::from_half_sizes([[
                        size.x as f32 / 2.0,
                        size.y as f32 / 2.0,
                        size.z as f32 / 2.0,
                    ]])
                    .with_colors([c]),
                ),
                ShapeKind::Sphere { radius } => s.log_static(
                    path.as_str(),
                    &rerun::Ellipsoids3D::from_radii([*radius as f32]).with_colors([c]),
                ),
                ShapeKind::Cylinder { radius, length } => s.log_static(
                    path.as_str(),
                    &rerun::Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                        .with_colors([c]),
                ),
                ShapeKind::Capsule { radius, length } => s.log_static(
                    path.as_str(),
                    &rerun::Capsules3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                        .with_translations([[0.0, 0.0, -(*length as f32) / 2.0]])
                        .with_colors([c]),
                ),
                ShapeKind::Mesh { path: mesh, .. } => match &mesh.resolved {
                    Some(file) => match rerun::Asset3D::from_file_path(file) {
                        Ok(asset) => s.log_static(path.as_str(), &asset),
                        Err(_) => Ok(()), // not a format the viewer reads: leave it out
                    },
                    None => Ok(()),
                },
            };
            r.map_err(|e| err(rec, e))?;
        }
    }
    Ok(())
}

/// A link frame's pose at the current time.
pub fn log_link_pose(
    rec: &Recorder,
    robot: &str,
    link: &str,
    world_from_link: &Isometry3<f64>,
) -> Result<(), RecordError> {
    rec.stream()
        .log(
            layout::link(robot, link).as_str(),
            &transform(world_from_link),
        )
        .map_err(|e| err(rec, e))
}

/// A free box: static shape, pose over time.
pub fn log_object_shape(
    rec: &Recorder,
    name: &str,
    size: &Vector3<f64>,
) -> Result<(), RecordError> {
    rec.stream()
        .log_static(
            format!("{}/shape", layout::object(name)).as_str(),
            &rerun::Boxes3D::from_half_sizes([[
                size.x as f32 / 2.0,
                size.y as f32 / 2.0,
                size.z as f32 / 2.0,
            ]])
            .with_colors([rerun::Color::from_rgb(120, 200, 120)]),
        )
        .map_err(|e| err(rec, e))
}

/// A free box's pose at the current time.
pub fn log_object_pose(
    rec: &Recorder,
    name: &str,
    pose: &Isometry3<f64>,
) -> Result<(), RecordError> {
    rec.stream()
        .log(layout::object(name).as_str(), &transform(pose))
        .map_err(|e| err(rec, e))
}

/// Sponge nodes and springs at the current time.
pub fn log_sponge(
    rec: &Recorder,
    pos: &[Vector3<f64>],
    springs: &[(usize, usize)],
    radius: f64,
) -> Result<(), RecordError> {
    let s = rec.stream();
    let pts: Vec<[f32; 3]> = pos
        .iter()
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    s.log(
        layout::SPONGE_NODES,
        &rerun::Points3D::new(pts.iter().copied())
            .with_radii([radius as f32])
            .with_colors([rerun::Color::from_rgb(240, 220, 80)]),
    )
    .map_err(|e| err(rec, e))?;
    let strips: Vec<[[f32; 3]; 2]> = springs.iter().map(|&(a, b)| [pts[a], pts[b]]).collect();
    s.log(
        layout::SPONGE_SPRINGS,
        &rerun::LineStrips3D::new(strips)
            .with_radii([0.0008f32])
            .with_colors([rerun::Color::from_rgb(200, 180, 60)]),
    )
    .map_err(|e| err(rec, e))
}

/// Contact-force arrows on a robot's pad (N, drawn at 1 cm per N).
pub fn log_contact_arrows(
    rec: &Recorder,
    robot: &str,
    points: &[Vector3<f64>],
    force: &Vector3<f64>,
) -> Result<(), RecordError> {
    let scale = 0.01f32;
    let origin = points.last().copied().unwrap_or_default();
    let arrows = if force.norm() > 0.0 && !points.is_empty() {
        rerun::Arrows3D::from_vectors([[
            force.x as f32 * scale,
            force.y as f32 * scale,
            force.z as f32 * scale,
        ]])
        .with_origins([[origin.x as f32, origin.y as f32, origin.z as f32]])
    } else {
        rerun::Arrows3D::from_vectors(Vec::<[f32; 3]>::new())
    };
    rec.stream()
        .log(
            layout::contact_arrows(robot).as_str(),
            &arrows.with_colors([rerun::Color::from_rgb(230, 60, 60)]),
        )
        .map_err(|e| err(rec, e))
}

/// A ground plane tile.
pub fn log_ground(rec: &Recorder) -> Result<(), RecordError> {
    rec.stream()
        .log_static(
            layout::GROUND,
            &rerun::Boxes3D::from_centers_and_half_sizes(
                [[0.0f32, 0.0, -0.005]],
                [[1.5f32, 1.5, 0.005]],
            )
            .with_colors([rerun::Color::from_unmultiplied_rgba(160, 160, 160, 80)]),
        )
        .map_err(|e| err(rec, e))
}

/// The embedded layout: the 3D scene beside time series of torques, joint
/// and end-effector positions, and grasp forces.
pub fn send_blueprint(rec: &Recorder, extra: Vec<TimeSeriesView>) -> Result<(), RecordError> {
    let mut series = vec![
        TimeSeriesView::new("Joint torques")
            .with_origin("/signals/robots")
            .with_contents(["/signals/robots/*/tau/**"]),
        TimeSeriesView::new("Joint positions")
            .with_origin("/signals/robots")
            .with_contents(["/signals/robots/*/q/**"]),
        TimeSeriesView::new("End-effector positions")
            .with_origin("/signals/robots")
            .with_contents(["/signals/robots/*/ee/**"]),
        TimeSeriesView::new("Grasp forces").with_origin("/signals/grasp"),
        TimeSeriesView::new("Sponge").with_origin("/signals/sponge"),
    ];
    series.extend(extra);
    let blueprint = Blueprint::new(Horizontal::new([
        Spatial3DView::new("Scene").with_origin("/world").into(),
        Vertical::new(series.into_iter().map(Into::into)).into(),
    ]));
    blueprint
        .send(rec.stream(), Default::default())
        .map_err(|e| err(rec, e))
}
