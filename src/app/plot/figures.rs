//! The paper's figures (Figs. 4 to 11) and the run's other signals, as
//! [`Figure`]s built from a recording's series. Entity paths come from
//! [`crate::record::layout`], the same the recorder writes.

use super::chart::{Figure, Line, Panel};
use super::recording::{RecordingData, Series};
use crate::record::layout;

/// A figure the recording cannot give, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    /// The figure's name.
    pub figure: String,
    /// Why it is not drawn.
    pub reason: String,
}

/// The run's robots: the master and the slaves, in scene order.
#[derive(Debug, Clone, Default)]
pub struct Robots {
    /// The master's name, if the run has one.
    pub master: Option<String>,
    /// The slaves' names.
    pub slaves: Vec<String>,
}

impl Robots {
    /// From the recording's run description (roles in scene order); for a
    /// recording without one (an older coteleop), a robot named `master` is
    /// the master and the others, in name order, are slaves.
    pub fn of(data: &RecordingData) -> Self {
        if let Some(list) = data
            .run_info
            .as_ref()
            .and_then(|s| s.get("robots"))
            .and_then(|r| r.as_array())
        {
            let mut r = Robots::default();
            for entry in list {
                let name = entry.get("name").and_then(|n| n.as_str()).unwrap_or("");
                match entry.get("role").and_then(|n| n.as_str()) {
                    Some("master") => r.master = Some(name.to_string()),
                    Some("slave") => r.slaves.push(name.to_string()),
                    _ => {}
                }
            }
            return r;
        }
        let robots: Vec<String> = data
            .series
            .keys()
            .filter_map(|k| k.strip_prefix("/signals/robots/")?.strip_suffix("/tau"))
            .map(str::to_string)
            .collect();
        Robots {
            master: robots.iter().find(|n| n.as_str() == "master").cloned(),
            slaves: robots.into_iter().filter(|n| n != "master").collect(),
        }
    }
}

/// The unit of task axis `axis` (`rx`, `ry`, `rz` are rotations): the
/// linear unit, or the angular one.
fn axis_unit<'a>(axis: &str, linear: &'a str, angular: &'a str) -> &'a str {
    if axis.starts_with('r') && axis.len() == 2 {
        angular
    } else {
        linear
    }
}

/// The caption of task axis `name`, the `k`th of `count`: on a planar
/// task the scene's two axes are the paper's X and Y (its plane).
fn axis_caption(name: &str, k: usize, count: usize) -> String {
    match (count, k) {
        (2, 0) => format!("task axis {name} (the paper's X)"),
        (2, 1) => format!("task axis {name} (the paper's Y)"),
        _ => format!("task axis {name}"),
    }
}

/// `points` with every value times `scale`.
fn scaled(points: Vec<(f64, f64)>, scale: f64) -> Vec<(f64, f64)> {
    points.into_iter().map(|(t, v)| (t, v * scale)).collect()
}

/// An error's panels: the whole run in mm (the start-up transient sets the
/// scale), then, when the run goes past `settle_s`, the steady state after
/// it in um on a scale of its own.
fn error_panels(title: &str, symbol: &str, s: &Series, settle_s: Option<f64>) -> Vec<Panel> {
    let rotations = (0..s.width()).any(|k| axis_unit(&s.name(k), "", "r") == "r");
    let unit = |lin: &str, ang: &str| {
        if rotations {
            format!("{lin}; {ang} on rotation axes")
        } else {
            lin.to_string()
        }
    };
    let mut panels = vec![Panel {
        title: title.to_string(),
        y_label: format!("{symbol} ({})", unit("mm", "mrad")),
        lines: lines_of(s, &format!("{symbol} "), 1e3),
    }];
    if let Some(t0) = settle_s {
        let after: Vec<Line> = lines_of(s, &format!("{symbol} "), 1e6)
            .into_iter()
            .map(|mut l| {
                l.points.retain(|p| p.0 >= t0);
                l
            })
            .collect();
        if after.iter().any(|l| l.points.len() > 1) {
            panels.push(Panel {
                title: format!("{title}, after settle (t >= {t0} s)"),
                y_label: format!("{symbol} ({})", unit("um", "urad")),
                lines: after,
            });
        }
    }
    panels
}

/// A file stem from a name of the recording (a robot's): letters, digits
/// and `_` only, so it cannot leave the output folder.
fn clean(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The entity path of a layout path (with the leading `/`).
fn entity(path: &str) -> String {
    format!("/{path}")
}

/// Lines of every component of `s`, scaled by `scale`, named `prefix` +
/// the component's name.
fn lines_of(s: &Series, prefix: &str, scale: f64) -> Vec<Line> {
    (0..s.width())
        .map(|k| {
            Line::new(
                format!("{prefix}{}", s.name(k)),
                s.line(k).into_iter().map(|(t, v)| (t, v * scale)).collect(),
            )
        })
        .collect()
}

/// The figures of `data` and the ones it cannot give. `title` heads every
/// figure's title (scene and controller).
pub fn figures(data: &RecordingData, title: &str) -> (Vec<Figure>, Vec<Skipped>) {
    let robots = Robots::of(data);
    let get = |path: &str| data.series.get(&entity(path));
    let mut figs = Vec::new();
    let mut skipped = Vec::new();
    let mut skip = |figure: &str, reason: String| {
        skipped.push(Skipped {
            figure: figure.to_string(),
            reason,
        })
    };
    let fig = |stem: &str, name: &str, panels: Vec<Panel>| Figure {
        stem: stem.to_string(),
        title: format!("{title}: {name}"),
        panels,
    };
    let no_teleop = "not a teleoperation run";
    let settle_s = data
        .run_info
        .as_ref()
        .and_then(|i| i.get("settle_s"))
        .and_then(|v| v.as_f64());
    // Fig. 4: the operator's force.
    let f4 = "Fig. 4, operator force F_h";
    match get(&layout::teleop(layout::OPERATOR, "force_n")) {
        Some(s) => figs.push(fig(
            "fig04_operator_force",
            f4,
            vec![Panel {
                title: "F_h on the master's task axes".into(),
                y_label: format!(
                    "F_h ({})",
                    if (0..s.width()).all(|k| axis_unit(&s.name(k), "N", "N m") == "N") {
                        "N"
                    } else {
                        "N; N m on rotation axes"
                    }
                ),
                lines: lines_of(s, "F_h ", 1.0),
            }],
        )),
        None => skip(
            f4,
            format!("no operator force in the recording ({no_teleop}, or no operator)"),
        ),
    }
    // Fig. 5: X_m, X_d = X_m(t - T_f) and X_L per task axis.
    let f5 = "Fig. 5, master X_m, desired X_d and locked X_L";
    match (
        get(&layout::teleop(layout::MASTER, "x_m")),
        get(&layout::teleop(layout::LOCKED, "x_d")),
        get(&layout::teleop(layout::LOCKED, "x_l")),
    ) {
        (Some(xm), Some(xd), Some(xl)) => {
            let panels = (0..xm.width())
                .map(|k| Panel {
                    title: axis_caption(&xm.name(k), k, xm.width()),
                    y_label: format!("{} ({})", xm.name(k), axis_unit(&xm.name(k), "m", "rad")),
                    // X_d last and dashed: X_L tracks it to micrometres,
                    // and shows through its gaps.
                    lines: vec![
                        Line::new("X_m", xm.line(k)),
                        Line::new("X_L", xl.line(k)),
                        Line::dashed("X_d = X_m(t - T_f) + workspace offset", xd.line(k)),
                    ],
                })
                .collect();
            figs.push(fig("fig05_master_locked", f5, panels));
        }
        _ => skip(f5, format!("no master and locked positions ({no_teleop})")),
    }
    // Fig. 6: X_S and its set point, per slave pair and axis.
    let f6 = "Fig. 6, shape X_S and its set point X_S^d";
    // One figure per slave pair (three axes each): more panels in one
    // figure would be too thin to read.
    let pairs = pairs_under(data, &layout::teleop(layout::SHAPE, "x_s"));
    let mut drew_shape = false;
    for pair in &pairs {
        if let (Some(xs), Some(xsd)) = (
            get(&layout::teleop_pair(layout::SHAPE, "x_s", pair)),
            get(&layout::teleop_pair(layout::SHAPE, "x_s_desired", pair)),
        ) {
            let panels = (0..xs.width())
                .map(|k| Panel {
                    title: format!("pair {pair}, {}", axis_caption(&xs.name(k), k, xs.width())),
                    y_label: format!("{} ({})", xs.name(k), axis_unit(&xs.name(k), "mm", "mrad")),
                    lines: vec![
                        Line::new("X_S", scaled(xs.line(k), 1e3)),
                        Line::dashed("X_S^d", scaled(xsd.line(k), 1e3)),
                    ],
                })
                .collect();
            let (stem, name) = if pairs.len() == 1 {
                ("fig06_shape".to_string(), f6.to_string())
            } else {
                (
                    format!("fig06_shape_{}", clean(pair)),
                    format!("{f6}, pair {pair}"),
                )
            };
            figs.push(fig(&stem, &name, panels));
            drew_shape = true;
        }
    }
    if !drew_shape {
        skip(f6, format!("no shape signals ({no_teleop})"));
    }
    // Figs. 7 and 8: the errors, mm.
    let f7 = "Fig. 7, locked error e_L";
    match get(&layout::teleop(layout::ERRORS, "locked")) {
        Some(s) => figs.push(fig(
            "fig07_locked_error",
            f7,
            error_panels("e_L = X_L - X_d", "e_L", s, settle_s),
        )),
        None => skip(f7, format!("no locked error ({no_teleop})")),
    }
    let f8 = "Fig. 8, shape error e_S";
    let pairs = pairs_under(data, &layout::teleop(layout::ERRORS, "shape"));
    let panels: Vec<Panel> = pairs
        .iter()
        .filter_map(|pair| {
            let s = get(&layout::teleop_pair(layout::ERRORS, "shape", pair))?;
            Some(error_panels(&format!("pair {pair}"), "e_S", s, settle_s))
        })
        .flatten()
        .collect();
    if panels.is_empty() {
        skip(f8, format!("no shape error ({no_teleop})"));
    } else {
        figs.push(fig("fig08_shape_error", f8, panels));
    }
    // Figs. 9 to 11: the torques of the master, then of each slave.
    let torques = |robot: &str, what: &str| {
        get(&layout::joint_tau(robot)).map(|s| Panel {
            title: format!("{what} '{robot}' (after the effort limits)"),
            y_label: "tau (N m; N for a prismatic joint)".into(),
            lines: lines_of(s, "", 1.0),
        })
    };
    let f9 = "Fig. 9, master torques";
    match robots.master.as_deref().and_then(|m| torques(m, "master")) {
        Some(p) => figs.push(fig("fig09_master_torques", f9, vec![p])),
        None => skip(f9, "no master robot in the recording".into()),
    }
    for (i, slave) in robots.slaves.iter().enumerate() {
        let (stem, name) = match i {
            0 => (
                "fig10_slave1_torques".to_string(),
                format!("Fig. 10, slave '{slave}' torques"),
            ),
            1 => (
                "fig11_slave2_torques".to_string(),
                format!("Fig. 11, slave '{slave}' torques"),
            ),
            _ => (
                format!("torques_{}", clean(slave)),
                format!("slave '{slave}' torques"),
            ),
        };
        match torques(slave, "slave") {
            Some(p) => figs.push(fig(&stem, &name, vec![p])),
            None => skip(&name, format!("no torques of '{slave}' in the recording")),
        }
    }
    if robots.slaves.len() < 2 {
        let missing = ["Fig. 10, slave 1 torques", "Fig. 11, slave 2 torques"];
        for name in &missing[robots.slaves.len()..] {
            skip(
                name,
                format!("the run has {} slave(s)", robots.slaves.len()),
            );
        }
    }
    // The delays, the grasp forces and the sponge.
    let fd = "delays T_f(t) and T_b(t)";
    match (get(layout::DELAY_FORWARD), get(layout::DELAY_BACKWARD)) {
        (Some(f), Some(b)) => figs.push(fig(
            "delays",
            fd,
            vec![Panel {
                title: "forward T_f (master to slaves), backward T_b (slaves to master)".into(),
                y_label: "delay (s)".into(),
                lines: vec![Line::new("T_f", f.line(0)), Line::new("T_b", b.line(0))],
            }],
        )),
        _ => skip(fd, format!("no channel delays ({no_teleop})")),
    }
    let fg = "grasp forces";
    let lines: Vec<Line> = robots
        .slaves
        .iter()
        .filter_map(|s| {
            let series = get(&layout::grasp_force(s))?;
            Some(Line::new(s.clone(), series.line(0)))
        })
        .collect();
    if lines.is_empty() {
        skip(fg, "no grasp forces (no sponge, or no slave)".into());
    } else {
        figs.push(fig(
            "grasp_forces",
            fg,
            vec![Panel {
                title: "magnitude of the sponge's force on each slave's pad".into(),
                y_label: "force (N)".into(),
                lines,
            }],
        ));
    }
    let fs = "sponge compression";
    match get(layout::SPONGE_COMPRESSION) {
        Some(s) => figs.push(fig(
            "sponge_compression",
            fs,
            vec![Panel {
                title: "the sponge's compression along its grasp axis".into(),
                y_label: "compression (mm)".into(),
                lines: lines_of(s, "", 1e3),
            }],
        )),
        None => skip(fs, "no sponge in the recording".into()),
    }
    // Never an empty plot: lines without a finite point go, then panels
    // without a line or with values too large to scale, then figures
    // without a panel.
    let mut drawn = Vec::new();
    for mut f in figs {
        for p in &mut f.panels {
            // A non-finite value (a force before the first contact) is a
            // gap, not a line drawn off the plot.
            for l in &mut p.lines {
                l.points.retain(|q| q.0.is_finite() && q.1.is_finite());
            }
            p.lines.retain(|l| !l.points.is_empty());
        }
        f.panels
            .retain(|p| !p.lines.is_empty() && super::chart::value_range(p).is_some());
        if f.panels.is_empty() {
            skipped.push(Skipped {
                figure: f.title.clone(),
                reason: "its signals hold no finite value (or values too large to scale)".into(),
            });
        } else {
            drawn.push(f);
        }
    }
    (drawn, skipped)
}

/// The pair names `<a>-<b>` of the entities under `parent`.
fn pairs_under(data: &RecordingData, parent: &str) -> Vec<String> {
    let prefix = format!("/{parent}/");
    data.series
        .keys()
        .filter_map(|k| k.strip_prefix(&prefix))
        .filter(|rest| !rest.contains('/'))
        .map(str::to_string)
        .collect()
}
