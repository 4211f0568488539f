//! `coteleop plot`: the paper's figures (Figs. 4 to 11) and the run's other
//! signals as PNG and SVG, headless, from a recording, with an `index.html`
//! page holding the figures and the run's summary.
//!
//! [`recording`] reads a recording's series with Rerun's decoder; the
//! figures module says which figures it gives (and which it cannot, and
//! why) and the chart module draws one with plotters. [`study`] draws a
//! study folder's heatmaps, bands and box plots.

pub(crate) mod chart;
pub(crate) mod figures;
pub mod recording;
pub mod study;

use base64::Engine;
use std::path::{Path, PathBuf};

/// Why figures could not be drawn.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// A file that cannot be read.
    #[error("{}: {message}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// What failed.
        message: String,
    },
    /// A figure or page that cannot be written (a full disk, a folder
    /// without write permission): an output failure, not bad input.
    #[error("{}: {message}", file.display())]
    Write {
        /// The file.
        file: PathBuf,
        /// What failed.
        message: String,
    },
    /// A recording that cannot be read.
    #[error("{}: {message}", file.display())]
    Recording {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A command-line option that cannot be used.
    #[error("{option}: {message}")]
    Option {
        /// The option.
        option: String,
        /// What is wrong and what to give.
        message: String,
    },
    /// A study folder whose tables cannot be plotted.
    #[error("{}: {message}", dir.display())]
    Study {
        /// The folder.
        dir: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A figure that could not be drawn.
    #[error("{figure}: {message}")]
    Draw {
        /// The figure.
        figure: String,
        /// What failed.
        message: String,
    },
}

impl PlotError {
    pub(crate) fn io(file: &Path, e: impl std::fmt::Display) -> Self {
        PlotError::Io {
            file: file.to_path_buf(),
            message: e.to_string(),
        }
    }
}

impl From<crate::files::WriteError> for PlotError {
    fn from(e: crate::files::WriteError) -> Self {
        PlotError::Write {
            file: e.path,
            message: e.message,
        }
    }
}

/// Which files each figure becomes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// PNG only.
    Png,
    /// SVG only.
    Svg,
    /// Both.
    Both,
}

/// How to draw.
#[derive(Debug, Clone)]
pub struct PlotOptions {
    /// Output folder.
    pub out: PathBuf,
    /// File formats.
    pub format: Format,
    /// Width and height, pixels.
    pub size: (u32, u32),
}

/// What [`plot_recording`] wrote.
#[derive(Debug, Clone)]
pub struct PlotReport {
    /// The figure files, in figure order.
    pub files: Vec<PathBuf>,
    /// Figures the recording could not give.
    pub skipped: Vec<figures::Skipped>,
    /// The page.
    pub index: PathBuf,
    /// Why the recording's reading stopped early, if it did.
    pub truncated: Option<String>,
}

/// The largest figure side, pixels: a bound on the memory of one image.
pub const MAX_SIDE: u32 = 8192;

impl PlotOptions {
    /// Whether the figures can be drawn at this size.
    pub fn check(&self) -> Result<(), PlotError> {
        let (w, h) = self.size;
        if !(100..=MAX_SIDE).contains(&w) || !(100..=MAX_SIDE).contains(&h) {
            return Err(PlotError::Option {
                option: "--size".into(),
                message: format!("{w}x{h}: each side must be between 100 and {MAX_SIDE} pixels"),
            });
        }
        Ok(())
    }
}

/// Draws every figure the recording at `rrd` gives into `opts.out`, and
/// `index.html`.
pub fn plot_recording(rrd: &Path, opts: &PlotOptions) -> Result<PlotReport, PlotError> {
    opts.check()?;
    let data = recording::read(rrd)?;
    if data.run_info.is_none() && !data.series.keys().any(|k| k.starts_with("/signals/")) {
        return Err(PlotError::Recording {
            file: rrd.to_path_buf(),
            message: "holds no coteleop series (nothing under /signals/ and no run description): give a recording written by `coteleop run`".into(),
        });
    }
    let info = |key: &str| {
        [&data.run_info, &data.summary]
            .iter()
            .find_map(|d| d.as_ref()?.get(key)?.as_str().map(str::to_string))
    };
    let scene = info("scene")
        .map(|p| {
            Path::new(&p)
                .file_stem()
                .map_or(p.clone(), |s| s.to_string_lossy().to_string())
        })
        .unwrap_or_else(|| {
            rrd.file_stem()
                .map_or("recording".into(), |s| s.to_string_lossy().to_string())
        });
    let controller = info("controller").unwrap_or_else(|| "controller not recorded".into());
    let title = format!("{scene} ({controller})");
    let (figs, skipped) = figures::figures(&data, &title);
    let mut written = Written::default();
    for f in &figs {
        written.emit(f, &f.stem, opts)?;
    }
    let index = opts.out.join("index.html");
    let page = html_page(
        &title,
        rrd,
        &written.embedded,
        &skipped,
        data.summary.as_ref(),
        data.truncated.as_deref(),
    );
    crate::files::write_text_atomically(&index, &page)?;
    Ok(PlotReport {
        files: written.files,
        skipped,
        index,
        truncated: data.truncated,
    })
}

/// The files of the figures drawn so far, and the image each embeds in
/// the page.
#[derive(Default)]
pub(crate) struct Written {
    pub(crate) files: Vec<PathBuf>,
    /// Title, MIME type and bytes of each figure's embedded image.
    pub(crate) embedded: Vec<(String, &'static str, Vec<u8>)>,
}

impl Written {
    /// Draws `f` as `opts.out/<stem>.png` and/or `.svg`; the page embeds
    /// the PNG when there is one.
    pub(crate) fn emit(
        &mut self,
        f: &impl chart::Draw,
        stem: &str,
        opts: &PlotOptions,
    ) -> Result<(), PlotError> {
        let draw_error = |message: String| PlotError::Draw {
            figure: f.title().to_string(),
            message,
        };
        let mut image = None;
        if opts.format != Format::Svg {
            let bytes = chart::png(f, opts.size).map_err(draw_error)?;
            let path = opts.out.join(format!("{stem}.png"));
            crate::files::write_atomically(&path, |file| std::io::Write::write_all(file, &bytes))?;
            image = Some(("image/png", bytes));
            self.files.push(path);
        }
        if opts.format != Format::Png {
            let text = chart::svg(f, opts.size).map_err(draw_error)?;
            let path = opts.out.join(format!("{stem}.svg"));
            crate::files::write_text_atomically(&path, &text)?;
            image.get_or_insert(("image/svg+xml", text.into_bytes()));
            self.files.push(path);
        }
        if let Some((mime, bytes)) = image {
            self.embedded.push((f.title().to_string(), mime, bytes));
        }
        Ok(())
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// One self-contained page: the figures as data URIs, the skipped ones,
/// and the summary's values.
pub(crate) fn html_page(
    title: &str,
    source: &Path,
    figures: &[(String, &str, Vec<u8>)],
    skipped: &[figures::Skipped],
    summary: Option<&serde_json::Value>,
    truncated: Option<&str>,
) -> String {
    let b64 = base64::engine::general_purpose::STANDARD;
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str(&format!("<title>{}</title>\n", escape(title)));
    h.push_str("<style>body{font-family:sans-serif;max-width:1700px;margin:auto;padding:1em}img{width:100%;border:1px solid #ddd;margin:0.5em 0}table{border-collapse:collapse}td{border:1px solid #ccc;padding:2px 8px;font-family:monospace}</style>\n</head>\n<body>\n");
    h.push_str(&format!(
        "<h1>{}</h1>\n<p>From <code>{}</code>.</p>\n",
        escape(title),
        escape(&source.display().to_string())
    ));
    if let Some(t) = truncated {
        h.push_str(&format!(
            "<p><b>The recording ends early</b> (a crashed run's file): {}</p>\n",
            escape(t)
        ));
    }
    for (name, mime, bytes) in figures {
        h.push_str(&format!(
            "<h2>{}</h2>\n<img alt=\"{}\" src=\"data:{mime};base64,{}\">\n",
            escape(name),
            escape(name),
            b64.encode(bytes)
        ));
    }
    if !skipped.is_empty() {
        h.push_str("<h2>Not drawn</h2>\n<ul>\n");
        for s in skipped {
            h.push_str(&format!(
                "<li>{}: {}</li>\n",
                escape(&s.figure),
                escape(&s.reason)
            ));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("<h2>Summary</h2>\n");
    match summary.and_then(|s| s.as_object()) {
        Some(map) => {
            h.push_str("<table>\n");
            for (k, v) in map {
                let value = match v {
                    serde_json::Value::String(s) => s.clone(),
                    other => other.to_string(),
                };
                h.push_str(&format!(
                    "<tr><td>{}</td><td>{}</td></tr>\n",
                    escape(k),
                    escape(&value)
                ));
            }
            h.push_str("</table>\n");
        }
        None => h.push_str("<p>The recording holds no summary (written by an older coteleop, or cut before the run ended).</p>\n"),
    }
    h.push_str("</body>\n</html>\n");
    h
}
