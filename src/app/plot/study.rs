//! The plots of a study's folder: for every metric, a heatmap of the mean
//! over seeds on every pair of axes (runs that dropped the sponge or did
//! not end `ok` marked), a line of the mean with a band from the 10th to
//! the 90th percentile along every axis, a box plot per value of every
//! axis with at most 8 values, and along every numeric axis one line of the
//! median per combination of the other axes' values (at most 16 lines; a
//! logarithmic scale when the values span more than two decades).

use super::chart::{Draw, FONT, color, draw_path, finite_extent, legend_sample, padded};
use super::{PlotError, PlotOptions};
use crate::app::study::manifest::Manifest;
use crate::app::study::spec::Study;
use crate::app::study::table::{Cell, ColumnKind, Table};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The most distinct values an axis may have to be drawn as a heatmap
/// side; a sampled axis with more is cut into this many equal bins.
const MAX_CELLS: usize = 24;
/// The most values an axis may have for a box plot.
const MAX_BOXES: usize = 8;
/// The most lines of a figure of lines.
const MAX_LINES: usize = 16;

/// One study figure.
enum StudyFigure {
    Heatmap {
        title: String,
        x: AxisBins,
        y: AxisBins,
        metric: String,
        /// Mean per (x bin, y bin); none for an empty cell.
        mean: Vec<Vec<Option<f64>>>,
        /// Runs marked per cell (dropped the sponge, or not ok).
        marked: Vec<Vec<usize>>,
    },
    Band {
        title: String,
        x: AxisBins,
        metric: String,
        /// Per bin: mean, 10th and 90th percentiles.
        stats: Vec<Option<(f64, f64, f64)>>,
    },
    Boxes {
        title: String,
        x: AxisBins,
        metric: String,
        /// Per value: the runs' values.
        values: Vec<Vec<f64>>,
    },
    Lines {
        title: String,
        x: AxisBins,
        metric: String,
        /// The keys of the other axes, which name each line's values.
        legend_title: String,
        lines: Vec<Line>,
    },
}

/// One line of a figure of lines: a combination of the other axes' values.
struct Line {
    /// Those values, in the order of `legend_title`.
    label: String,
    /// Its palette colour and dash pattern (0 solid, 1 long, 2 short dashes).
    colour: usize,
    dash: usize,
    /// Per bin: the median over its runs and whether any of them is marked.
    medians: Vec<Option<(f64, bool)>>,
}

/// An axis cut into bins: its distinct values, or equal-width bins.
#[derive(Clone)]
struct AxisBins {
    key: String,
    labels: Vec<String>,
    /// Bin centres (numeric axes) for the band's x coordinates.
    centres: Vec<f64>,
    /// Whether the axis's values are numbers.
    numeric: bool,
}

/// What [`plot_study`] wrote.
#[derive(Debug, Clone)]
pub struct StudyPlotReport {
    /// The figure files.
    pub files: Vec<PathBuf>,
    /// The page.
    pub index: PathBuf,
    /// Metrics left out, and why.
    pub skipped: Vec<(String, String)>,
}

/// A value of a table cell as a number (booleans as 0 or 1).
fn number(c: &Cell) -> Option<f64> {
    match c {
        Cell::Float(v) if v.is_finite() => Some(*v),
        Cell::Int(v) => Some(*v as f64),
        Cell::UInt(v) => Some(*v as f64),
        Cell::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

fn label(c: &Cell) -> String {
    match c {
        Cell::Float(v) => format!("{v}"),
        Cell::Int(v) => v.to_string(),
        Cell::UInt(v) => v.to_string(),
        Cell::Bool(b) => b.to_string(),
        Cell::Text(s) => s.clone(),
        Cell::Null => "-".into(),
    }
}

/// The unit a metric's name ends with.
fn unit(key: &str) -> &'static str {
    for (suffix, unit) in [
        ("_n_s_per_m", "N s/m"),
        ("_n_per_m", "N/m"),
        ("_rad_s", "rad/s"),
        ("_kg", "kg"),
        ("_mm", "mm"),
        ("_m", "m"),
        ("_n", "N"),
        ("_s", "s"),
        ("_j", "J"),
        ("_hz", "Hz"),
        ("_index", "1/s"),
    ] {
        if key.ends_with(suffix) {
            return unit;
        }
    }
    ""
}

fn metric_label(key: &str, boolean: bool) -> String {
    match (boolean, unit(key)) {
        (true, _) => format!("{key} (fraction of runs)"),
        (false, "") => key.to_string(),
        (false, u) => format!("{key} ({u})"),
    }
}

/// Reads every shard's part of the study folder `dir`, in run order.
fn read_parts(dir: &Path) -> Result<Table, PlotError> {
    let mut table = Table::default();
    let mut parts: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| PlotError::io(dir, e))?
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("shard="))
        .map(|e| e.path().join("part.parquet"))
        .filter(|p| p.exists())
        .collect();
    parts.sort();
    for p in &parts {
        let t = Table::read_parquet(p).map_err(|e| PlotError::Recording {
            file: p.clone(),
            message: e.to_string(),
        })?;
        if table.columns.is_empty() {
            table.columns = t.columns;
        } else if table.columns != t.columns {
            return Err(PlotError::Recording {
                file: p.clone(),
                message: "its columns differ from the other shards'".into(),
            });
        }
        table.rows.extend(t.rows);
    }
    if table.rows.is_empty() {
        return Err(PlotError::Study {
            dir: dir.to_path_buf(),
            message: "no run on disk yet (no shard=*/part.parquet with rows)".into(),
        });
    }
    if let Some(run) = table.column("run") {
        table
            .rows
            .sort_by_key(|r| number(&r[run]).map_or(u64::MAX, |v| v as u64));
    }
    Ok(table)
}

/// Each run's bin along column `col`.
fn bins_of(table: &Table, col: usize, key: &str) -> (AxisBins, Vec<usize>) {
    let numeric: Option<Vec<f64>> = table.rows.iter().map(|r| number(&r[col])).collect();
    let mut distinct: Vec<String> = table.rows.iter().map(|r| label(&r[col])).collect();
    if let Some(values) = &numeric {
        let mut v = values.clone();
        v.sort_by(f64::total_cmp);
        v.dedup();
        if v.len() > MAX_CELLS {
            let (lo, hi) = (v[0], v[v.len() - 1]);
            let width = (hi - lo) / MAX_CELLS as f64;
            let bin = |x: f64| (((x - lo) / width) as usize).min(MAX_CELLS - 1);
            let centres: Vec<f64> = (0..MAX_CELLS)
                .map(|k| lo + (k as f64 + 0.5) * width)
                .collect();
            return (
                AxisBins {
                    key: key.into(),
                    labels: centres.iter().map(|&c| short(c)).collect(),
                    centres,
                    numeric: true,
                },
                values.iter().map(|&x| bin(x)).collect(),
            );
        }
        let index: Vec<usize> = values
            .iter()
            .map(|x| v.iter().position(|y| y == x).unwrap_or(0))
            .collect();
        return (
            AxisBins {
                key: key.into(),
                labels: v.iter().map(|&x| short(x)).collect(),
                centres: v,
                numeric: true,
            },
            index,
        );
    }
    distinct.sort();
    distinct.dedup();
    let index = table
        .rows
        .iter()
        .map(|r| {
            distinct
                .iter()
                .position(|d| *d == label(&r[col]))
                .unwrap_or(0)
        })
        .collect();
    (
        AxisBins {
            key: key.into(),
            centres: (0..distinct.len()).map(|k| k as f64).collect(),
            labels: distinct,
            numeric: false,
        },
        index,
    )
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos.fract());
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

/// Draws the plots of the study in `dir` into `opts.out`, and `index.html`.
pub fn plot_study(dir: &Path, opts: &PlotOptions) -> Result<StudyPlotReport, PlotError> {
    opts.check()?;
    let manifest = Manifest::read(dir)
        .map_err(|e| PlotError::Study {
            dir: dir.to_path_buf(),
            message: e.to_string(),
        })?
        .ok_or_else(|| PlotError::Study {
            dir: dir.to_path_buf(),
            message: "no _manifest.json: give a study's --out folder, or a recording".into(),
        })?;
    let study =
        Study::from_str(&manifest.study_text, Path::new(&manifest.study_file)).map_err(|e| {
            PlotError::Recording {
                file: dir.join(crate::app::study::manifest::MANIFEST),
                message: format!("its study does not read: {e}"),
            }
        })?;
    let table = read_parts(dir)?;
    let name = Path::new(&manifest.study_file)
        .file_stem()
        .map_or("study".into(), |s| s.to_string_lossy().to_string());
    let status = table.column("status");
    let dropped = table.column("sponge_dropped");
    let marked: Vec<bool> = table
        .rows
        .iter()
        .map(|r| {
            status.is_some_and(|c| r[c] != Cell::Text("ok".into()))
                || dropped.is_some_and(|c| r[c] == Cell::Bool(true))
        })
        .collect();
    let axes: Vec<(AxisBins, Vec<usize>)> = study
        .axes
        .iter()
        .filter_map(|a| {
            let key = &a.keys[0];
            table.column(key).map(|c| bins_of(&table, c, key))
        })
        .collect();
    let first_metric = table
        .column("wall_time_s")
        .map_or(table.columns.len(), |c| c + 1);
    let mut figures = Vec::new();
    let mut skipped = Vec::new();
    for (c, (key, kind)) in table.columns.iter().enumerate().skip(first_metric) {
        let boolean = *kind == ColumnKind::Bool;
        let values: Vec<Option<f64>> = table.rows.iter().map(|r| number(&r[c])).collect();
        let finite: Vec<f64> = values.iter().flatten().copied().collect();
        if finite.is_empty() {
            skipped.push((key.clone(), "no run has a value".to_string()));
            continue;
        }
        let metric = metric_label(key, boolean);
        let runs = table.rows.len();
        for i in 0..axes.len() {
            for j in (i + 1)..axes.len() {
                let (x, xi) = &axes[i];
                let (y, yi) = &axes[j];
                let mut sums = vec![vec![(0.0, 0usize); y.labels.len()]; x.labels.len()];
                let mut marks = vec![vec![0usize; y.labels.len()]; x.labels.len()];
                for r in 0..runs {
                    if let Some(v) = values[r] {
                        let s = &mut sums[xi[r]][yi[r]];
                        s.0 += v;
                        s.1 += 1;
                    }
                    marks[xi[r]][yi[r]] += usize::from(marked[r]);
                }
                figures.push(StudyFigure::Heatmap {
                    title: format!("{name}: mean {key} over seeds, {} x {}", x.key, y.key),
                    x: x.clone(),
                    y: y.clone(),
                    metric: metric.clone(),
                    mean: sums
                        .iter()
                        .map(|col| {
                            col.iter()
                                .map(|&(s, n)| (n > 0).then(|| s / n as f64))
                                .collect()
                        })
                        .collect(),
                    marked: marks,
                });
            }
        }
        for (x, xi) in &axes {
            let mut per: Vec<Vec<f64>> = vec![Vec::new(); x.labels.len()];
            for r in 0..runs {
                if let Some(v) = values[r] {
                    per[xi[r]].push(v);
                }
            }
            for v in per.iter_mut() {
                v.sort_by(f64::total_cmp);
            }
            figures.push(StudyFigure::Band {
                title: format!(
                    "{name}: {key} along {} (mean, 10th to 90th percentile)",
                    x.key
                ),
                x: x.clone(),
                metric: metric.clone(),
                stats: per
                    .iter()
                    .map(|v| {
                        (!v.is_empty()).then(|| {
                            (
                                v.iter().sum::<f64>() / v.len() as f64,
                                percentile(v, 0.1),
                                percentile(v, 0.9),
                            )
                        })
                    })
                    .collect(),
            });
            if x.labels.len() <= MAX_BOXES && !boolean {
                figures.push(StudyFigure::Boxes {
                    title: format!("{name}: {key} per value of {}", x.key),
                    x: x.clone(),
                    metric: metric.clone(),
                    values: per,
                });
            }
        }
        // Along each numeric axis, a line per combination of the others.
        for (i, (x, xi)) in axes.iter().enumerate() {
            let others: Vec<&(AxisBins, Vec<usize>)> = axes
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, a)| a)
                .collect();
            let groups: usize = others.iter().map(|(b, _)| b.labels.len()).product();
            if !x.numeric || others.is_empty() || groups > MAX_LINES || boolean {
                continue;
            }
            let group_of = |r: usize| {
                others
                    .iter()
                    .fold(0, |g, (b, idx)| g * b.labels.len() + idx[r])
            };
            let label_of = |g: usize| {
                let mut parts = Vec::new();
                let mut rest = g;
                for (b, _) in others.iter().rev() {
                    let n = b.labels.len();
                    parts.push(b.labels[rest % n].clone());
                    rest /= n;
                }
                parts.reverse();
                parts.join(", ")
            };
            // Colour by all but the last other axis and dash by the last
            // when it has 2 or 3 values, so a line reads as two values at a
            // glance; otherwise the palette, then again dashed.
            let last_n = others.last().map_or(1, |(b, _)| b.labels.len());
            let paired = others.len() >= 2 && (2..=3).contains(&last_n);
            let style_of = |g: usize| {
                if paired {
                    (g / last_n, g % last_n)
                } else {
                    (g % 8, g / 8)
                }
            };
            let mut cells: Vec<Vec<(Vec<f64>, bool)>> =
                vec![vec![(Vec::new(), false); x.labels.len()]; groups];
            for r in 0..runs {
                let cell = &mut cells[group_of(r)][xi[r]];
                if let Some(v) = values[r] {
                    cell.0.push(v);
                }
                cell.1 |= marked[r];
            }
            let lines = cells
                .into_iter()
                .enumerate()
                .map(|(g, row)| {
                    let medians = row
                        .into_iter()
                        .map(|(mut v, m)| {
                            v.sort_by(f64::total_cmp);
                            (!v.is_empty()).then(|| (percentile(&v, 0.5), m))
                        })
                        .collect();
                    let (colour, dash) = style_of(g);
                    Line {
                        label: label_of(g),
                        colour,
                        dash,
                        medians,
                    }
                })
                .collect();
            let legend_title = others
                .iter()
                .map(|(b, _)| b.key.as_str())
                .collect::<Vec<_>>()
                .join(", ");
            figures.push(StudyFigure::Lines {
                title: format!("{name}: median {key} over seeds along {}", x.key),
                x: x.clone(),
                metric: metric.clone(),
                legend_title,
                lines,
            });
        }
    }
    let mut written = super::Written::default();
    for (k, f) in figures.iter().enumerate() {
        written.emit(f, &format!("{k:03}_{}", f.stem()), opts)?;
    }
    let index = opts.out.join("index.html");
    let mut summary = serde_json::Map::new();
    summary.insert("study".into(), manifest.study_file.clone().into());
    summary.insert("runs on disk".into(), table.rows.len().into());
    summary.insert("runs in the study".into(), manifest.total_runs.into());
    summary.insert(
        "runs marked (dropped or not ok)".into(),
        marked.iter().filter(|&&m| m).count().into(),
    );
    summary.insert("coteleop".into(), manifest.coteleop_version.clone().into());
    let skipped_figs: Vec<super::figures::Skipped> = skipped
        .iter()
        .map(|(k, r)| super::figures::Skipped {
            figure: k.clone(),
            reason: r.clone(),
        })
        .collect();
    let page = super::html_page(
        &format!("study {name}"),
        dir,
        &written.embedded,
        &skipped_figs,
        Some(&serde_json::Value::Object(summary)),
        None,
    );
    crate::files::write_text_atomically(&index, &page)?;
    Ok(StudyPlotReport {
        files: written.files,
        index,
        skipped,
    })
}

impl Draw for StudyFigure {
    fn title(&self) -> &str {
        match self {
            StudyFigure::Heatmap { title, .. }
            | StudyFigure::Band { title, .. }
            | StudyFigure::Boxes { title, .. }
            | StudyFigure::Lines { title, .. } => title,
        }
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        size: (u32, u32),
    ) -> Result<(), String> {
        self.draw_on(root, size)
    }
}

impl StudyFigure {
    fn stem(&self) -> String {
        let clean = |s: &str| s.replace(|c: char| !c.is_ascii_alphanumeric() && c != '_', "_");
        match self {
            StudyFigure::Heatmap { x, y, metric, .. } => {
                format!(
                    "heatmap_{}_{}_{}",
                    clean(metric_key(metric)),
                    clean(&x.key),
                    clean(&y.key)
                )
            }
            StudyFigure::Band { x, metric, .. } => {
                format!("band_{}_{}", clean(metric_key(metric)), clean(&x.key))
            }
            StudyFigure::Boxes { x, metric, .. } => {
                format!("box_{}_{}", clean(metric_key(metric)), clean(&x.key))
            }
            StudyFigure::Lines { x, metric, .. } => {
                format!("lines_{}_{}", clean(metric_key(metric)), clean(&x.key))
            }
        }
    }

    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        (_, h): (u32, u32),
    ) -> Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let scale = (h as f64 / 900.0).clamp(0.5, 4.0);
        let px = |v: f64| (v * scale).round() as u32;
        root.fill(&WHITE).map_err(err)?;
        let root = root
            .titled(self.title(), (FONT, px(26.0) as f64))
            .map_err(err)?;
        match self {
            StudyFigure::Heatmap {
                x,
                y,
                metric,
                mean,
                marked,
                ..
            } => {
                let (nx, ny) = (x.labels.len(), y.labels.len());
                // The colour bar spans the means; a constant metric's gets
                // some width.
                let (lo, hi) = match finite_extent(mean.iter().flatten().flatten().copied()) {
                    Some((lo, hi)) if hi > lo && (hi - lo).is_finite() => (lo, hi),
                    Some((lo, hi)) => padded(lo, hi, 1.0).unwrap_or((0.0, 1.0)),
                    None => (0.0, 1.0),
                };
                let (main, bar) = root.split_horizontally(root.dim_in_pixel().0 * 88 / 100);
                let mut chart = ChartBuilder::on(&main)
                    .margin(px(10.0))
                    .x_label_area_size(px(50.0))
                    .y_label_area_size(px(110.0))
                    // Integer ticks at the cells' centres.
                    .build_cartesian_2d(-0.5f64..nx as f64 - 0.5, -0.5f64..ny as f64 - 0.5)
                    .map_err(err)?;
                let (xl, yl) = (x.labels.clone(), y.labels.clone());
                let (xd, yd) = (metric_label(&x.key, false), metric_label(&y.key, false));
                chart
                    .configure_mesh()
                    .disable_mesh()
                    .x_labels(nx)
                    .y_labels(ny)
                    .x_label_formatter(&|v| cell_label(&xl, *v))
                    .y_label_formatter(&|v| cell_label(&yl, *v))
                    .x_desc(xd.as_str())
                    .y_desc(yd.as_str())
                    .label_style((FONT, px(15.0) as f64))
                    .axis_desc_style((FONT, px(17.0) as f64))
                    .draw()
                    .map_err(err)?;
                for (i, col) in mean.iter().enumerate() {
                    for (j, v) in col.iter().enumerate() {
                        let fill = match v {
                            Some(v) => viridis(if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }),
                            None => RGBColor(230, 230, 230),
                        };
                        let (x0, y0) = (i as f64 - 0.5, j as f64 - 0.5);
                        chart
                            .draw_series(std::iter::once(Rectangle::new(
                                [(x0, y0), (x0 + 1.0, y0 + 1.0)],
                                fill.filled(),
                            )))
                            .map_err(err)?;
                        if nx <= 12 && ny <= 12 {
                            let text = v.map_or("-".into(), |v| format!("{v:.3e}"));
                            // Dark ink on the light end of the map and on empty cells.
                            let ink = if v.is_none_or(|v| (v - lo) / (hi - lo) > 0.6) {
                                BLACK
                            } else {
                                WHITE
                            };
                            chart
                                .draw_series(std::iter::once(Text::new(
                                    text,
                                    (x0 + 0.5, y0 + 0.55),
                                    (FONT, px(14.0) as f64).into_font().color(&ink).pos(
                                        plotters::style::text_anchor::Pos::new(
                                            plotters::style::text_anchor::HPos::Center,
                                            plotters::style::text_anchor::VPos::Center,
                                        ),
                                    ),
                                )))
                                .map_err(err)?;
                        }
                        let m = marked[i][j];
                        if m > 0 {
                            let (d, e) = (0.12, 0.88);
                            chart
                                .draw_series([
                                    PathElement::new(
                                        vec![(x0 + d, y0 + d), (x0 + e, y0 + e)],
                                        RED.stroke_width(3),
                                    ),
                                    PathElement::new(
                                        vec![(x0 + d, y0 + e), (x0 + e, y0 + d)],
                                        RED.stroke_width(3),
                                    ),
                                ])
                                .map_err(err)?;
                            chart
                                .draw_series(std::iter::once(Text::new(
                                    format!("{m} marked"),
                                    (x0 + 0.05, y0 + 0.15),
                                    (FONT, px(12.0) as f64).into_font().color(&RED),
                                )))
                                .map_err(err)?;
                        }
                    }
                }
                // The colour bar.
                let mut cb = ChartBuilder::on(&bar)
                    .margin(px(10.0))
                    .x_label_area_size(px(50.0))
                    .y_label_area_size(px(90.0))
                    .caption(metric.as_str(), (FONT, px(13.0) as f64))
                    .build_cartesian_2d(0f64..1.0, lo..hi)
                    .map_err(err)?;
                cb.configure_mesh()
                    .disable_mesh()
                    .disable_x_axis()
                    .y_label_formatter(&|v| format!("{v:.2e}"))
                    .label_style((FONT, px(13.0) as f64))
                    .draw()
                    .map_err(err)?;
                let steps = 64;
                let span = hi - lo;
                cb.draw_series((0..steps).map(|k| {
                    let a = lo + span * k as f64 / steps as f64;
                    let b = lo + span * (k + 1) as f64 / steps as f64;
                    Rectangle::new(
                        [(0.0, a), (1.0, b)],
                        viridis(k as f64 / (steps - 1) as f64).filled(),
                    )
                }))
                .map_err(err)?;
            }
            StudyFigure::Band {
                x, metric, stats, ..
            } => {
                let pts: Vec<(f64, (f64, f64, f64))> = x
                    .centres
                    .iter()
                    .zip(stats)
                    .filter_map(|(&c, s)| s.map(|s| (c, s)))
                    .collect();
                let (x0, x1) = bounds(pts.iter().map(|p| p.0));
                let (y0, y1) = bounds(pts.iter().flat_map(|p| [p.1.1, p.1.2, p.1.0]));
                let mut chart = ChartBuilder::on(&root)
                    .margin(px(14.0))
                    .x_label_area_size(px(50.0))
                    .y_label_area_size(px(110.0))
                    .build_cartesian_2d(x0..x1, y0..y1)
                    .map_err(err)?;
                let xd = metric_label(&x.key, false);
                chart
                    .configure_mesh()
                    .x_desc(xd.as_str())
                    .y_desc(metric.as_str())
                    .y_label_formatter(&|v| format!("{v:.3e}"))
                    .label_style((FONT, px(15.0) as f64))
                    .axis_desc_style((FONT, px(17.0) as f64))
                    .light_line_style(RGBColor(235, 235, 235))
                    .draw()
                    .map_err(err)?;
                let c = color(0);
                let mut band: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1.2)).collect();
                band.extend(pts.iter().rev().map(|p| (p.0, p.1.1)));
                chart
                    .draw_series(std::iter::once(Polygon::new(band, c.mix(0.25).filled())))
                    .map_err(err)?
                    .label("10th to 90th percentile")
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 6), (x + 24, y + 6)], c.mix(0.25).filled())
                    });
                chart
                    .draw_series(LineSeries::new(
                        pts.iter().map(|p| (p.0, p.1.0)),
                        c.stroke_width(px(3.0)),
                    ))
                    .map_err(err)?
                    .label("mean")
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3))
                    });
                chart
                    .draw_series(
                        pts.iter()
                            .map(|p| Circle::new((p.0, p.1.0), px(4.0), c.filled())),
                    )
                    .map_err(err)?;
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(RGBColor(160, 160, 160))
                    .label_font((FONT, px(15.0) as f64))
                    .draw()
                    .map_err(err)?;
            }
            StudyFigure::Lines {
                x,
                metric,
                legend_title,
                lines,
                ..
            } => self
                .draw_lines(&root, px, x, metric, legend_title, lines)
                .map_err(err)?,
            StudyFigure::Boxes {
                x, metric, values, ..
            } => {
                let n = x.labels.len();
                let (y0, y1) = bounds(values.iter().flatten().copied());
                let mut chart = ChartBuilder::on(&root)
                    .margin(px(14.0))
                    .x_label_area_size(px(50.0))
                    .y_label_area_size(px(110.0))
                    .build_cartesian_2d(-0.5f64..n as f64 - 0.5, y0..y1)
                    .map_err(err)?;
                let xl = x.labels.clone();
                let xd = metric_label(&x.key, false);
                chart
                    .configure_mesh()
                    .x_labels(n)
                    .x_label_formatter(&|v| cell_label(&xl, *v))
                    .x_desc(xd.as_str())
                    .y_desc(metric.as_str())
                    .y_label_formatter(&|v| format!("{v:.3e}"))
                    .label_style((FONT, px(15.0) as f64))
                    .axis_desc_style((FONT, px(17.0) as f64))
                    .light_line_style(RGBColor(235, 235, 235))
                    .draw()
                    .map_err(err)?;
                for (k, v) in values.iter().enumerate() {
                    if v.is_empty() {
                        continue;
                    }
                    let (q1, q2, q3) =
                        (percentile(v, 0.25), percentile(v, 0.5), percentile(v, 0.75));
                    let iqr = q3 - q1;
                    let lo = v
                        .iter()
                        .copied()
                        .find(|&x| x >= q1 - 1.5 * iqr)
                        .unwrap_or(q1);
                    let hi = v
                        .iter()
                        .rev()
                        .copied()
                        .find(|&x| x <= q3 + 1.5 * iqr)
                        .unwrap_or(q3);
                    let c = k as f64;
                    let c0 = color(0);
                    chart
                        .draw_series([
                            Rectangle::new([(c - 0.3, q1), (c + 0.3, q3)], c0.mix(0.3).filled()),
                            Rectangle::new([(c - 0.3, q1), (c + 0.3, q3)], c0.stroke_width(2)),
                        ])
                        .map_err(err)?;
                    chart
                        .draw_series([
                            PathElement::new(
                                vec![(c - 0.3, q2), (c + 0.3, q2)],
                                c0.stroke_width(3),
                            ),
                            PathElement::new(vec![(c, q3), (c, hi)], BLACK.stroke_width(1)),
                            PathElement::new(vec![(c, q1), (c, lo)], BLACK.stroke_width(1)),
                            PathElement::new(
                                vec![(c - 0.15, hi), (c + 0.15, hi)],
                                BLACK.stroke_width(1),
                            ),
                            PathElement::new(
                                vec![(c - 0.15, lo), (c + 0.15, lo)],
                                BLACK.stroke_width(1),
                            ),
                        ])
                        .map_err(err)?;
                    chart
                        .draw_series(
                            v.iter()
                                .filter(|&&x| x < lo || x > hi)
                                .map(|&x| Circle::new((c, x), px(3.0), RED.filled())),
                        )
                        .map_err(err)?;
                }
            }
        }
        Ok(())
    }
}

impl StudyFigure {
    /// A line of medians per group along a numeric axis, on a log scale
    /// when the medians span more than two decades (and are positive);
    /// cells with a marked run get a cross. The legend stands beside the
    /// plot, not over it.
    fn draw_lines<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        px: impl Fn(f64) -> u32,
        x: &AxisBins,
        metric: &str,
        legend_title: &str,
        lines: &[Line],
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let all: Vec<f64> = lines
            .iter()
            .flat_map(|l| l.medians.iter().flatten().map(|p| p.0))
            .collect();
        let any_marked = lines
            .iter()
            .any(|l| l.medians.iter().flatten().any(|p| p.1));
        let positive = all.iter().all(|&v| v > 0.0);
        let (lo, hi) = finite_extent(all.iter().copied()).unwrap_or((0.0, 1.0));
        let log = positive && lo > 0.0 && hi / lo > 100.0;
        let map = |v: f64| if log { v.log10() } else { v };
        let (x0, x1) = bounds(x.centres.iter().copied());
        let (y0, y1) = bounds(all.iter().map(|&v| map(v)));
        let (w, _) = root.dim_in_pixel();
        let (plot_area, legend_area) = root.split_horizontally(w * 3 / 4);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(px(14.0))
            .x_label_area_size(px(50.0))
            .y_label_area_size(px(110.0))
            .build_cartesian_2d(x0..x1, y0..y1)?;
        let xd = metric_label(&x.key, false);
        let yd = if log {
            format!("{metric}, log scale")
        } else {
            metric.to_string()
        };
        chart
            .configure_mesh()
            .x_desc(xd.as_str())
            .y_desc(yd.as_str())
            .x_labels(x.centres.len().clamp(2, 12))
            .x_label_formatter(&|v| short(*v))
            .y_label_formatter(&|v| {
                if log {
                    format!("{:.1e}", 10f64.powf(*v))
                } else {
                    format!("{v:.3e}")
                }
            })
            .label_style((FONT, px(15.0) as f64))
            .axis_desc_style((FONT, px(17.0) as f64))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let width = px(2.5);
        for line in lines {
            let c = color(line.colour);
            let pts: Vec<(f64, f64, bool)> = x
                .centres
                .iter()
                .zip(&line.medians)
                .filter_map(|(&cx, m)| m.map(|(v, marked)| (cx, map(v), marked)))
                .collect();
            let path = pts.iter().map(|p| (p.0, p.1)).collect();
            let dash = dash_pattern(line.dash).map(|(d, g)| (px(d), px(g)));
            draw_path(&mut chart, path, c.stroke_width(width), dash)?;
            chart.draw_series(
                pts.iter()
                    .filter(|p| !p.2)
                    .map(|p| Circle::new((p.0, p.1), px(4.0), c.filled())),
            )?;
            chart.draw_series(
                pts.iter()
                    .filter(|p| p.2)
                    .map(|p| Cross::new((p.0, p.1), px(7.0), c.stroke_width(px(2.0)))),
            )?;
        }
        // The legend: the other axes' keys, then a sample and the values of
        // each line, then what a cross means.
        let font = (FONT, px(14.0) as f64);
        let row = px(22.0) as i32;
        let (left, sample) = (px(8.0) as i32, px(34.0) as i32);
        let mut y = px(30.0) as i32;
        legend_area.draw(&Text::new(legend_title.to_string(), (left, y), font))?;
        for line in lines {
            y += row;
            let c = color(line.colour).stroke_width(px(3.0));
            let dash = dash_pattern(line.dash).map(|(d, g)| (px(d), px(g)));
            legend_area.draw(&legend_sample((left, y + row / 3), sample, c, dash))?;
            let at = (left + sample + px(8.0) as i32, y);
            legend_area.draw(&Text::new(line.label.clone(), at, font))?;
        }
        if any_marked {
            y += row * 3 / 2;
            let c = RGBColor(60, 60, 60).stroke_width(px(2.0));
            legend_area.draw(&Cross::new((left + sample / 2, y + row / 3), px(7.0), c))?;
            let at = (left + sample + px(8.0) as i32, y);
            let note = "a run not ok or sponge dropped";
            legend_area.draw(&Text::new(note, at, font))?;
        }
        Ok(())
    }
}

/// The dash and gap lengths (px at the reference size) of a dash pattern,
/// `None` for a solid line.
fn dash_pattern(dash: usize) -> Option<(f64, f64)> {
    match dash {
        0 => None,
        1 => Some((10.0, 6.0)),
        _ => Some((3.0, 4.0)),
    }
}

/// The metric key of a label `key (unit)`.
fn metric_key(label: &str) -> &str {
    label.split(' ').next().unwrap_or(label)
}

/// The label of the cell centred at `v` (none between cells).
fn cell_label(labels: &[String], v: f64) -> String {
    let k = v.round();
    if k < 0.0 || (v - k).abs() > 1e-6 {
        return String::new();
    }
    labels.get(k as usize).cloned().unwrap_or_default()
}

/// A value in 4 significant digits.
fn short(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 {
        return "0".into();
    }
    if !(1e-3..1e5).contains(&a) {
        return format!("{x:.3e}");
    }
    let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A padded range of `values`; (0, 1) without a finite one, or when they
/// are too large to scale.
fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    finite_extent(values)
        .and_then(|(lo, hi)| padded(lo, hi, 1.0))
        .unwrap_or((0.0, 1.0))
}

/// The viridis colour map at `t` in [0, 1] (five anchors, linear between).
fn viridis(t: f64) -> RGBColor {
    const ANCHORS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let mix = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}
