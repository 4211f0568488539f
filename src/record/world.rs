//! What the 3D view shows: robot geometry, link poses, the sponge, contact
//! arrows, free objects, and the embedded blueprint.

use super::rerun_api as rerun;
use super::{RecordError, Recorder, layout};
use crate::model::{RobotModel, ShapeKind};
use nalgebra::{Isometry3, Vector3};
use rerun::blueprint::{Blueprint, Horizontal, Spatial3DView, Tabs, TimeSeriesView, Vertical};

fn err(rec: &Recorder, e: impl std::fmt::Display) -> RecordError {
    RecordError::Sdk {
        path: rec.label.clone(),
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

/// Static styling of the sponge nodes, springs and contact arrows (their
/// positions are batched at the pose rate by the runner).
pub fn log_sponge_style(rec: &Recorder, node_radius_m: f64) -> Result<(), RecordError> {
    let s = rec.stream();
    s.log_static(
        layout::SPONGE_NODES,
        &rerun::Points3D::update_fields()
            .with_radii([node_radius_m as f32])
            .with_colors([rerun::Color::from_rgb(240, 220, 80)]),
    )
    .map_err(|e| err(rec, e))?;
    s.log_static(
        layout::SPONGE_SPRINGS,
        &rerun::LineStrips3D::update_fields()
            .with_radii([0.0008f32])
            .with_colors([rerun::Color::from_rgb(200, 180, 60)]),
    )
    .map_err(|e| err(rec, e))
}

/// Static styling of a robot's contact arrows.
pub fn log_arrow_style(rec: &Recorder, robot: &str) -> Result<(), RecordError> {
    rec.stream()
        .log_static(
            layout::contact_arrows(robot).as_str(),
            &rerun::Arrows3D::update_fields().with_colors([rerun::Color::from_rgb(230, 60, 60)]),
        )
        .map_err(|e| err(rec, e))
}

/// Contact arrows are drawn at this length per newton, m/N.
pub const ARROW_M_PER_N: f64 = 0.01;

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

/// An entity path as a blueprint query (rooted), with `/**` for a subtree.
fn root(path: &str) -> String {
    format!("/{path}")
}

fn subtree(path: &str) -> String {
    format!("/{path}/**")
}

/// The embedded layout: the 3D scene beside time series of torques, joint
/// and end-effector positions, and grasp forces. Every path comes from
/// [`layout`], as the recorder writes them.
pub fn send_blueprint(rec: &Recorder, figures: Vec<TimeSeriesView>) -> Result<(), RecordError> {
    let robots = root(&layout::group(layout::ROBOTS));
    let series = vec![
        TimeSeriesView::new("Joint torques")
            .with_origin(robots.as_str())
            .with_contents([subtree(&layout::joint_tau("*"))]),
        TimeSeriesView::new("Joint positions")
            .with_origin(robots.as_str())
            .with_contents([subtree(&layout::joint_q("*"))]),
        TimeSeriesView::new("End-effector positions")
            .with_origin(robots.as_str())
            .with_contents([subtree(&layout::ee_position("*"))]),
        TimeSeriesView::new("Grasp forces").with_origin(root(&layout::group(layout::GRASP))),
        TimeSeriesView::new("Sponge").with_origin(root(&layout::group(layout::SPONGE))),
    ];
    let right: rerun::blueprint::ContainerLike = if figures.is_empty() {
        Vertical::new(series.into_iter().map(Into::into)).into()
    } else {
        // The paper's figures in one tab strip, the generic views in another.
        Vertical::new([
            Tabs::new(figures.into_iter().map(Into::into)).into(),
            Tabs::new(series.into_iter().map(Into::into)).into(),
        ])
        .into()
    };
    let blueprint = Blueprint::new(Horizontal::new([
        Spatial3DView::new("Scene")
            .with_origin(root(layout::WORLD))
            .into(),
        right,
    ]));
    blueprint
        .send(rec.stream(), Default::default())
        .map_err(|e| err(rec, e))
}

/// Views of the paper's figures (section 6) for a teleoperation run:
/// `slaves` and `master` name the robots; `device_master` says the master
/// is an external device (no joints), `device_link` that the scene has a
/// device link (its force and safe flag get a view).
pub fn figure_views(
    master: &str,
    device_master: bool,
    device_link: bool,
    slaves: &[String],
) -> Vec<TimeSeriesView> {
    let group = |g: &str| root(&layout::group(g));
    let mut v = vec![
        TimeSeriesView::new("Fig. 4 operator force").with_origin(group(layout::OPERATOR)),
        TimeSeriesView::new("Fig. 5 master and locked positions")
            .with_origin(root(layout::SIGNALS))
            .with_contents([
                subtree(&layout::teleop(layout::MASTER, "x_m")),
                subtree(&layout::teleop(layout::LOCKED, "x_l")),
                subtree(&layout::teleop(layout::LOCKED, "x_d")),
            ]),
        TimeSeriesView::new("Fig. 6 shape and set point").with_origin(group(layout::SHAPE)),
        TimeSeriesView::new("Fig. 7 locked error")
            .with_origin(root(&layout::teleop(layout::ERRORS, "locked"))),
        TimeSeriesView::new("Fig. 8 shape error")
            .with_origin(root(&layout::teleop(layout::ERRORS, "shape"))),
        if device_master {
            // No joints: what the device was told to render.
            TimeSeriesView::new("Fig. 9 device force (F_m sent)")
                .with_origin(root(layout::DEVICE_FORCE))
        } else {
            TimeSeriesView::new("Fig. 9 master torques")
                .with_origin(root(&layout::joint_tau(master)))
        },
    ];
    for (i, s) in slaves.iter().enumerate() {
        v.push(
            TimeSeriesView::new(format!("Fig. {} {s} torques", 10 + i))
                .with_origin(root(&layout::joint_tau(s))),
        );
    }
    v.push(
        TimeSeriesView::new("Master error")
            .with_origin(root(&layout::teleop(layout::ERRORS, "master"))),
    );
    v.push(TimeSeriesView::new("Delays").with_origin(group(layout::CHANNEL)));
    v.push(TimeSeriesView::new("Channel energy").with_origin(group(layout::PASSIVITY)));
    v.push(
        TimeSeriesView::new("Environment force F_L (against F_h)")
            .with_origin(group(layout::CONTACT)),
    );
    if device_link {
        v.push(TimeSeriesView::new("Device link").with_origin(group(layout::DEVICE)));
    }
    v.push(TimeSeriesView::new("Sliding variables").with_origin(group(layout::CONTROL)));
    v
}
