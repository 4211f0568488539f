//! Drawing one figure, a stack of time-series panels, into PNG or SVG with
//! plotters. Lines are thinned to at most four points per horizontal pixel
//! (the first, the minimum, the maximum and the last of each pixel column,
//! in time order), so a ripple keeps its envelope and a 20 s run at 1 kHz
//! draws fast.

use plotters::chart::SeriesAnno;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// One line of a panel.
#[derive(Debug, Clone)]
pub struct Line {
    /// Legend text.
    pub name: String,
    /// (t, value) points in time order.
    pub points: Vec<(f64, f64)>,
    /// Drawn dashed (a reference another line may cover).
    pub dashed: bool,
}

impl Line {
    /// A line of normal width.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            points,
            dashed: false,
        }
    }

    /// A dashed line, drawn over the others: a reference that shows where
    /// another line covers it.
    pub fn dashed(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            dashed: true,
            ..Self::new(name, points)
        }
    }
}

/// One panel: a plot with its own y axis.
#[derive(Debug, Clone)]
pub struct Panel {
    /// The panel's caption.
    pub title: String,
    /// The y axis's label, with its unit.
    pub y_label: String,
    /// Its lines.
    pub lines: Vec<Line>,
}

/// A figure: panels stacked over a shared time axis.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File name without extension.
    pub stem: String,
    /// The figure's title.
    pub title: String,
    /// Panels, top to bottom.
    pub panels: Vec<Panel>,
}

/// The font family every text uses (registered from `assets/fonts`).
pub const FONT: &str = "sans-serif";

/// Makes the shipped font the one plotters draws with; once per process.
fn register_font() -> Result<(), String> {
    static FONT_BYTES: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
    static DONE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
            .map_err(|_| "the shipped font assets/fonts/DejaVuSans.ttf does not load".to_string())
    })
    .clone()
}

const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];

/// The colour of line `k`.
pub fn color(k: usize) -> RGBColor {
    COLORS[k % COLORS.len()]
}

/// A figure drawn onto a drawing area of any backend (PNG or SVG).
pub trait Draw {
    /// Its title.
    fn title(&self) -> &str;
    /// Draws it onto `root`, a canvas of `size` pixels.
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        size: (u32, u32),
    ) -> Result<(), String>;
}

impl Draw for Figure {
    fn title(&self) -> &str {
        &self.title
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        size: (u32, u32),
    ) -> Result<(), String> {
        draw(root, self, size)
    }
}

/// The SVG text of `fig` at `size` pixels.
pub fn svg(fig: &impl Draw, size: (u32, u32)) -> Result<String, String> {
    register_font()?;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        fig.draw(&root, size)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// The PNG bytes of `fig` at `size` pixels.
pub fn png(fig: &impl Draw, size: (u32, u32)) -> Result<Vec<u8>, String> {
    register_font()?;
    let mut rgb = vec![255u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        fig.draw(&root, size)?;
        root.present().map_err(|e| e.to_string())?;
    }
    encode_png(&rgb, size)
}

/// RGB pixels as a PNG file.
fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(|e| e.to_string())?;
    writer.write_image_data(rgb).map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())?;
    Ok(out)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    (w, h): (u32, u32),
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let scale = (h as f64 / 900.0).clamp(0.5, 4.0);
    let px = |v: f64| (v * scale).round() as u32;
    let root = root
        .titled(&fig.title, (FONT, px(30.0) as f64))
        .map_err(err)?;
    let areas = root.split_evenly((fig.panels.len().max(1), 1));
    let (t0, t1) = time_range(fig);
    for (panel, area) in fig.panels.iter().zip(areas.iter()) {
        let Some((y0, y1)) = value_range(panel) else {
            continue;
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, (FONT, px(20.0) as f64))
            .margin(px(10.0))
            .x_label_area_size(px(45.0))
            .y_label_area_size(px(95.0))
            .build_cartesian_2d(t0..t1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(panel.y_label.as_str())
            .label_style((FONT, px(16.0) as f64))
            .axis_desc_style((FONT, px(17.0) as f64))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        let columns = (w as usize).max(2);
        for (k, line) in panel.lines.iter().enumerate() {
            let c = color(k);
            let stroke = c.stroke_width(px(2.0).max(1));
            if line.points.len() == 1 {
                // One sample: a dot (a line of one point draws nothing).
                chart
                    .draw_series(
                        line.points
                            .iter()
                            .map(|&p| Circle::new(p, px(4.0), c.filled())),
                    )
                    .map_err(err)?;
            }
            let y_per_px = (y1 - y0) / area.dim_in_pixel().1.max(1) as f64;
            let points = thin(&line.points, t0, t1, columns, y_per_px);
            let dash = line.dashed.then(|| (px(9.0).max(2), px(6.0).max(2)));
            draw_path(&mut chart, points, stroke, dash)
                .map_err(err)?
                .label(line.name.as_str())
                .legend(move |at| legend_sample(at, 24, c.stroke_width(3), dash.map(|_| (6, 4))));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font((FONT, px(16.0) as f64))
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

fn time_range(fig: &Figure) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in fig
        .panels
        .iter()
        .flat_map(|p| &p.lines)
        .flat_map(|l| &l.points)
    {
        lo = lo.min(p.0);
        hi = hi.max(p.0);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi <= lo { (lo, lo + 1.0) } else { (lo, hi) }
}

/// The smallest and the largest finite value, if there is one.
pub fn finite_extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.filter(|v| v.is_finite()).fold(None, |r, v| match r {
        None => Some((v, v)),
        Some((lo, hi)) => Some((f64::min(lo, v), f64::max(hi, v))),
    })
}

/// `lo..hi` widened by 8 % of its span below and `above` times that above
/// (room for a legend), or by half a unit around a constant (zero force, no
/// compression); none when that does not fit in finite numbers.
pub fn padded(lo: f64, hi: f64, above: f64) -> Option<(f64, f64)> {
    let pad = if hi > lo {
        ((hi - lo) * 0.08).max(hi.abs().max(lo.abs()) * 0.02)
    } else {
        hi.abs().max(1.0) * 0.5
    };
    let range = (lo - pad, hi + above * pad);
    (range.0.is_finite() && range.1.is_finite() && (range.1 - range.0).is_finite()).then_some(range)
}

/// The y range of a panel, with room above for the legend; none without a
/// finite value or when the values are too large to scale.
pub fn value_range(panel: &Panel) -> Option<(f64, f64)> {
    let (lo, hi) = finite_extent(panel.lines.iter().flat_map(|l| &l.points).map(|p| p.1))?;
    padded(lo, hi, 3.0)
}

/// Draws `points` as one line: dashed as (dash, gap) pixels, or solid
/// segment by segment (the bitmap backend joins a wide polyline's segments
/// with mitres, which at a spike, a step up and back within a pixel, reach
/// far off the plot).
pub fn draw_path<'a, 'b, DB: DrawingBackend + 'a>(
    chart: &'b mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    points: Vec<(f64, f64)>,
    style: ShapeStyle,
    dash: Option<(u32, u32)>,
) -> Result<&'b mut SeriesAnno<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    match dash {
        Some((dash, gap)) => chart.draw_series(DashedLineSeries::new(points, dash, gap, style)),
        None => chart.draw_series(
            points
                .windows(2)
                .map(move |w| PathElement::new(vec![w[0], w[1]], style)),
        ),
    }
}

/// A legend's sample of a line from `at`, `length` pixels long: dashed as
/// (dash, gap), or solid.
pub fn legend_sample<DB: DrawingBackend>(
    at: (i32, i32),
    length: i32,
    style: ShapeStyle,
    dash: Option<(u32, u32)>,
) -> DynElement<'static, DB, (i32, i32)> {
    let ends = vec![at, (at.0 + length, at.1)];
    match dash {
        Some((dash, gap)) => {
            plotters::element::DashedPathElement::new(ends, dash, gap, style).into_dyn()
        }
        None => PathElement::new(ends, style).into_dyn(),
    }
}

/// At most the first, the minimum, the maximum and the last point of each
/// of `columns` time bins, in time order; a bin whose values span less
/// than `y_per_px` (one pixel) gives its mean alone, so a smooth curve
/// draws smooth instead of as a staircase of pixel-rounded corners.
pub fn thin(
    points: &[(f64, f64)],
    t0: f64,
    t1: f64,
    columns: usize,
    y_per_px: f64,
) -> Vec<(f64, f64)> {
    if points.len() <= 4 * columns {
        return points.to_vec();
    }
    let mut out = Vec::with_capacity(4 * columns);
    let width = (t1 - t0) / columns as f64;
    let mut start = 0;
    while start < points.len() {
        let bin = ((points[start].0 - t0) / width).floor();
        let mut end = start + 1;
        while end < points.len() && ((points[end].0 - t0) / width).floor() == bin {
            end += 1;
        }
        let slice = &points[start..end];
        let (mut imin, mut imax) = (0, 0);
        for (i, p) in slice.iter().enumerate() {
            if p.1 < slice[imin].1 {
                imin = i;
            }
            if p.1 > slice[imax].1 {
                imax = i;
            }
        }
        if slice[imax].1 - slice[imin].1 < y_per_px {
            let n = slice.len() as f64;
            let (ts, vs) = slice
                .iter()
                .fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
            out.push((ts / n, vs / n));
            start = end;
            continue;
        }
        let mut keep = [0, imin.min(imax), imin.max(imax), slice.len() - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for i in keep {
            if i != last {
                out.push(slice[i]);
                last = i;
            }
        }
        start = end;
    }
    out
}
