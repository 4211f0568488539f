//! `coteleop plot` draws the paper's figures from a recording: the files
//! exist and decode, each PNG's panels hold drawn curves (coloured pixels,
//! not only axes and grid), the same run gives the same SVG byte for byte,
//! a figure whose signal the recording lacks is skipped with its reason,
//! and a crashed run's `.partial` recording still plots.

use crate::common::{coteleop, crate_path, record, temp_dir};
use coteleop::record::rerun_api as rerun;
use std::path::Path;
use std::process::Command;

fn plot(rrd: &Path, out: &Path, format: &str) -> String {
    let o = coteleop()
        .arg("plot")
        .arg(rrd)
        .arg("--out")
        .arg(out)
        .args(["--format", format])
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr)
}

/// Width, height and RGB pixels of a PNG file.
fn decode_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// A PNG of any 8-bit colour type (a browser's screenshot has alpha), as
/// RGB.
fn decode_screenshot(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    let channels = match info.color_type {
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        other => panic!("{}: {other:?}", path.display()),
    };
    let rgb = buf
        .chunks(channels)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, rgb)
}

/// Coloured pixels (a curve: the axes, grid and text are grey or black)
/// in each of `panels` horizontal bands of the image's plot area.
fn curve_pixels_per_panel(path: &Path, panels: usize) -> Vec<usize> {
    let (w, h, rgb) = decode_png(path);
    let top = (h as f64 * 0.06) as u32; // below the title
    let band = (h - top) / panels as u32;
    (0..panels as u32)
        .map(|p| {
            let (y0, y1) = (top + p * band, top + (p + 1) * band);
            let mut n = 0;
            for y in y0..y1 {
                // Left of the legend box (upper right), right of the y labels.
                for x in (w / 10)..(w * 8 / 10) {
                    let i = 3 * (y * w + x) as usize;
                    let (r, g, b) = (rgb[i] as i32, rgb[i + 1] as i32, rgb[i + 2] as i32);
                    if r.max(g).max(b) - r.min(g).min(b) > 60 {
                        n += 1;
                    }
                }
            }
            n
        })
        .collect()
}

#[test]
fn the_papers_figures_are_drawn_from_a_teleoperation_recording() {
    let dir = temp_dir("figures-paper");
    let rrd = dir.join("paper_sim.rrd");
    record("scenes/paper_sim.toml", "3", &rrd);
    let out = dir.join("figs");
    let log = plot(&rrd, &out, "both");
    // Panels per figure: Fig. 5 one per task axis (x, z), Fig. 6 one per
    // pair and axis, Figs. 7 and 8 the whole run and after settle, the
    // others one.
    for (stem, panels) in [
        ("fig04_operator_force", 1),
        ("fig05_master_locked", 2),
        ("fig06_shape", 2),
        ("fig07_locked_error", 2),
        ("fig08_shape_error", 2),
        ("fig09_master_torques", 1),
        ("fig10_slave1_torques", 1),
        ("fig11_slave2_torques", 1),
        ("delays", 1),
        ("grasp_forces", 1),
        ("sponge_compression", 1),
    ] {
        let png = out.join(format!("{stem}.png"));
        let (w, h, _) = decode_png(&png);
        assert_eq!((w, h), (1600, 900), "{stem}");
        for (p, n) in curve_pixels_per_panel(&png, panels).into_iter().enumerate() {
            assert!(n > 500, "{stem} panel {p}: only {n} curve pixels");
        }
        // Nothing drawn off the plot: the strip below the last x axis's
        // labels holds no line colour.
        let (_, _, rgb) = decode_png(&png);
        let stray = (h - 20..h)
            .flat_map(|y| (0..w).map(move |x| ((y * w + x) * 3) as usize))
            .filter(|&i| {
                let (r, g, b) = (rgb[i] as i32, rgb[i + 1] as i32, rgb[i + 2] as i32);
                (r - g).abs() > 60 || (g - b).abs() > 60 || (r - b).abs() > 60
            })
            .count();
        assert_eq!(stray, 0, "{stem}: line pixels below the plot");
        let svg = std::fs::read_to_string(out.join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{stem}"
        );
        assert!(
            svg.contains("paper_sim (hosmc)"),
            "{stem}: the title names scene and controller"
        );
    }
    assert!(!log.contains("skipped"), "{log}");
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(index.matches("<img ").count(), 11);
    assert!(index.contains("data:image/png;base64,"), "self-contained");
    assert!(
        index.contains("<td>locked_error_rms_m</td>"),
        "the summary table"
    );
    // Legends carry the recording's names: the joints, the task axes.
    let torques = std::fs::read_to_string(out.join("fig10_slave1_torques.svg")).unwrap();
    assert!(torques.contains("joint1") && torques.contains("joint2"));
    let fig5 = std::fs::read_to_string(out.join("fig05_master_locked.svg")).unwrap();
    assert!(fig5.contains("z (m)"));
    // The scene's axis names, and which of the paper's axes each is.
    assert!(
        fig5.contains("task axis z (the paper&apos;s Y)")
            || fig5.contains("task axis z (the paper's Y)"),
        "captions"
    );
    // X_d dashed: drawn as many short paths, not one polyline.
    assert!(
        fig5.matches("stroke=\"#2CA02C\"").count() > 50,
        "X_d dashed"
    );
    // Fig. 6 in mm; Figs. 7 and 8 without rotation axes say no mrad.
    let fig6 = std::fs::read_to_string(out.join("fig06_shape.svg")).unwrap();
    assert!(fig6.contains("z (mm)"), "fig06 in mm");
    let fig7 = std::fs::read_to_string(out.join("fig07_locked_error.svg")).unwrap();
    assert!(
        !fig7.contains("mrad") && fig7.contains("e_L (um)"),
        "fig07 units"
    );
}

#[test]
fn the_same_run_gives_the_same_svg() {
    let dir = temp_dir("figures-same");
    let (a, b) = (dir.join("a.rrd"), dir.join("b.rrd"));
    record("scenes/paper_sim.toml", "1", &a);
    record("scenes/paper_sim.toml", "1", &b);
    plot(&a, &dir.join("fa"), "svg");
    plot(&b, &dir.join("fb"), "svg");
    let mut n = 0;
    for e in std::fs::read_dir(dir.join("fa")).unwrap() {
        let name = e.unwrap().file_name();
        if name.to_string_lossy().ends_with(".svg") {
            let x = std::fs::read(dir.join("fa").join(&name)).unwrap();
            let y = std::fs::read(dir.join("fb").join(&name)).unwrap();
            assert!(x == y, "{name:?} differs");
            n += 1;
        }
    }
    assert_eq!(n, 11);
}

#[test]
fn figures_a_recording_lacks_are_skipped_with_a_reason() {
    let dir = temp_dir("figures-skip");
    let rrd = dir.join("grasp.rrd");
    record("scenes/grasp_lift.toml", "1", &rrd);
    let out = dir.join("figs");
    let log = plot(&rrd, &out, "png");
    for fig in ["Fig. 4", "Fig. 5", "Fig. 6", "Fig. 7", "Fig. 8", "delays"] {
        assert!(log.contains(&format!("skipped {fig}")), "{fig}: {log}");
    }
    assert!(log.contains("not a teleoperation run"), "{log}");
    assert!(
        !out.join("fig05_master_locked.png").exists(),
        "no empty plot"
    );
    let n = curve_pixels_per_panel(&out.join("grasp_forces.png"), 1);
    assert!(n[0] > 500, "{n:?}");
}

#[test]
fn a_crashed_runs_partial_recording_still_plots() {
    let dir = temp_dir("figures-partial");
    let rrd = dir.join("crash.rrd");
    let mut child = coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--duration", "600", "--rrd"])
        .arg(&rrd)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let partial = dir.join("crash.rrd.partial");
    let t0 = std::time::Instant::now();
    // Enough written: two whole batches of scalars (10 s of paper_sim is
    // about 5 MB), so every figure's entity is on disk before the kill.
    while std::fs::metadata(&partial).map_or(0, |m| m.len()) < 15_000_000 {
        assert!(t0.elapsed().as_secs() < 60, "the run wrote nothing");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    Command::new("kill")
        .args(["-KILL", &child.id().to_string()])
        .status()
        .unwrap();
    child.wait().unwrap();
    assert!(partial.exists() && !rrd.exists());
    let out = dir.join("figs");
    let log = plot(&partial, &out, "png");
    assert!(
        log.contains("the recording ends early") && log.contains("no footer"),
        "{log}"
    );
    let n = curve_pixels_per_panel(&out.join("fig07_locked_error.png"), 1);
    assert!(n[0] > 200, "{n:?}");
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(
        index.contains("holds no summary"),
        "a crashed run has no summary"
    );
    assert!(
        index.contains("The recording ends early"),
        "the page says so"
    );
    // The run's description, logged at its start, still names the scene
    // and the controller.
    assert!(index.contains("paper_sim (hosmc)"), "the title");
}

#[test]
fn bad_plot_input_is_refused_cleanly() {
    let dir = temp_dir("figures-bad");
    let junk = dir.join("junk.rrd");
    let plot_junk = |extra: &[&str]| {
        coteleop()
            .arg("plot")
            .arg(&junk)
            .arg("--out")
            .arg(dir.join("o"))
            .args(extra)
            .output()
            .unwrap()
    };
    // Not a recording, an empty file, a file cut inside its header.
    for bytes in [&b"not a recording"[..], &b""[..], &b"RRF2"[..]] {
        std::fs::write(&junk, bytes).unwrap();
        let o = plot_junk(&[]);
        assert_eq!(o.status.code(), Some(2), "{o:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("junk.rrd"), "{err}");
        assert!(!dir.join("o").exists());
    }
    // Another application's recording: a valid file without coteleop's
    // series.
    let other = dir.join("other.rrd");
    {
        let rec = rerun::RecordingStreamBuilder::new("another_app")
            .save(&other)
            .unwrap();
        rec.set_duration_secs("sim_time", 0.0);
        rec.log("/foo/bar", &rerun::Scalars::single(1.0)).unwrap();
        rec.flush_blocking().unwrap();
    }
    let o = coteleop()
        .arg("plot")
        .arg(&other)
        .arg("--out")
        .arg(dir.join("o"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("other.rrd") && err.contains("no coteleop series"),
        "{err}"
    );
    assert!(!dir.join("o").exists());
    for size in ["99999x10", "0x0", "1600"] {
        let o = plot_junk(&["--size", size]);
        assert_eq!(o.status.code(), Some(2), "{size}: {o:?}");
        // A study folder's size is checked the same way.
        let o = coteleop()
            .arg("plot")
            .arg(&dir)
            .args(["--size", size])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{size}: {o:?}");
    }
}

/// Pixels of exactly colour `c` between the fractions x0 and x1 of the
/// width.
fn pixels_of(path: &Path, c: [u8; 3], x0: f64, x1: f64) -> usize {
    let (w, h, rgb) = decode_png(path);
    let (a, b) = ((x0 * w as f64) as u32, (x1 * w as f64) as u32);
    let mut n = 0;
    for y in 0..h {
        for x in a..b {
            let i = ((y * w + x) * 3) as usize;
            n += usize::from(rgb[i..i + 3] == c);
        }
    }
    n
}

/// Reddish pixels (the marks of dropped or failed runs) of a PNG within
/// the fraction `x0..x1` of its width.
fn red_pixels(path: &Path, x0: f64, x1: f64) -> usize {
    let (w, h, rgb) = decode_png(path);
    let mut n = 0;
    for y in 0..h {
        for x in ((w as f64 * x0) as u32)..((w as f64 * x1) as u32) {
            let i = 3 * (y * w + x) as usize;
            if rgb[i] > 200 && rgb[i + 1] < 80 && rgb[i + 2] < 80 {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn a_study_folder_gives_heatmaps_bands_lines_and_box_plots() {
    use coteleop::app::study::{Prepared, ProgressMode, Shard, Study, SweepOptions};
    let dir = temp_dir("figures-study");
    let study = dir.join("s.toml");
    std::fs::write(
        &study,
        format!(
            "scene = \"{}\"\nseeds = 2\nmetrics = [\"locked_error_rms_m\", \"sponge_dropped\"]\nset = [\"sim.duration_s=0.6\", \"metrics.settle_s=0.2\", \"channel.forward.offset_s=0.5\", \"channel.backward.offset_s=0.5\"]\n[[axis]]\nkeys = [\"channel.forward.amplitude_s\", \"channel.backward.amplitude_s\"]\nlinspace = [0.0, 0.4, 3]\n[[axis]]\nkey = \"uncertainty.fraction\"\nvalues = [0.0, 0.5]\n",
            crate_path("scenes/paper_sim.toml").display()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    Prepared::new(Study::load(&study).unwrap(), 2)
        .unwrap()
        .run_shard(&SweepOptions {
            out: out.clone(),
            jobs: 2,
            shard: Shard::ALL,
            resume: false,
            progress: ProgressMode::Quiet,
            interrupt: Default::default(),
            slurm_array: None,
        })
        .unwrap();
    let figs = dir.join("figs");
    let log = plot(&out, &figs, "png");
    assert!(log.contains("files in"), "{log}");
    let mut names: Vec<String> = std::fs::read_dir(&figs)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    let has = |prefix: &str| names.iter().any(|n| n.contains(prefix));
    for f in [
        "heatmap_locked_error_rms_m_channel_forward_amplitude_s_uncertainty_fraction",
        "band_locked_error_rms_m_channel_forward_amplitude_s",
        "band_locked_error_rms_m_uncertainty_fraction",
        "box_locked_error_rms_m_channel_forward_amplitude_s",
        "box_locked_error_rms_m_uncertainty_fraction",
        "lines_locked_error_rms_m_channel_forward_amplitude_s",
        "lines_locked_error_rms_m_uncertainty_fraction",
        "heatmap_sponge_dropped",
        "index.html",
    ] {
        assert!(has(f), "{f} in {names:?}");
    }
    // Along the amplitude, one line per uncertainty fraction: the
    // palette's first two colours, both in the plot and in the legend
    // beside it; no third line.
    let lines = figs.join(
        names
            .iter()
            .find(|n| n.contains("lines_locked_error_rms_m_channel_forward_amplitude_s"))
            .unwrap(),
    );
    let plot_part = |c: [u8; 3]| pixels_of(&lines, c, 0.0, 0.75);
    let legend_part = |c: [u8; 3]| pixels_of(&lines, c, 0.75, 1.0);
    for c in [[31, 119, 180], [214, 39, 40]] {
        assert!(plot_part(c) > 300, "{c:?} in the plot");
        assert!(legend_part(c) > 20, "{c:?} in the legend");
    }
    assert_eq!(plot_part([44, 160, 44]), 0, "a third line");
    for n in names.iter().filter(|n| n.ends_with(".png")) {
        let c = curve_pixels_per_panel(&figs.join(n), 1);
        assert!(c[0] > 500, "{n}: {c:?}");
        // Nothing dropped, nothing failed: no mark.
        if n.contains("heatmap") {
            assert_eq!(red_pixels(&figs.join(n), 0.07, 0.86), 0, "{n}");
        }
    }
    // Mark two runs of one cell as dropped: the heatmaps mark that cell.
    let part = out.join("shard=0000-of-0001/part.parquet");
    let mut t = coteleop::app::study::table::Table::read_parquet(&part).unwrap();
    let dropped = t.column("sponge_dropped").unwrap();
    for r in [10, 11] {
        // Run 10 and 11: amplitude 0.4 (the right column), fraction 0.5.
        t.rows[r][dropped] = coteleop::app::study::table::Cell::Bool(true);
    }
    t.write_parquet(&part).unwrap();
    let marked = dir.join("marked");
    plot(&out, &marked, "png");
    let heat = std::fs::read_dir(&marked)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().contains("heatmap_locked_error_rms_m"))
        .unwrap();
    // The right third of the grid holds the marks, the left third none.
    assert!(red_pixels(&heat, 0.62, 0.86) > 100, "the marked cell");
    assert_eq!(red_pixels(&heat, 0.07, 0.35), 0, "unmarked cells");
}

/// Figures that cannot be written (the output's parent is a file) exit 1,
/// an output failure, as every command's I/O failures do; and the default
/// output of a recording whose name is not UTF-8 keeps its bytes.
#[test]
fn plot_output_failures_exit_1_and_default_names_keep_their_bytes() {
    use std::os::unix::ffi::OsStrExt;
    let dir = temp_dir("figures-output");
    let rrd = dir.join("r.rrd");
    record("scenes/paper_sim.toml", "0.3", &rrd);
    std::fs::write(dir.join("a_file"), b"x").unwrap();
    let o = coteleop()
        .arg("plot")
        .arg(&rrd)
        .arg("--out")
        .arg(dir.join("a_file").join("figs"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    let odd = dir.join(std::ffi::OsStr::from_bytes(b"k_\xff.rrd"));
    std::fs::copy(&rrd, &odd).unwrap();
    let o = coteleop().arg("plot").arg(&odd).output().unwrap();
    assert!(o.status.success(), "{o:?}");
    assert!(
        dir.join(std::ffi::OsStr::from_bytes(b"k_\xff_figures"))
            .join("index.html")
            .exists(),
        "the default folder keeps the name's bytes"
    );
}

/// The page a person opens: Chromium, headless, renders index.html with its
/// figures (their line colours on screen), where Chromium is installed.
#[test]
fn the_index_page_renders_in_a_real_browser() {
    let Some(browser) = ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|b| {
            Command::new(b)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
    else {
        eprintln!("no Chromium here: the page is not rendered");
        return;
    };
    let dir = temp_dir("figures-browser");
    let rrd = dir.join("r.rrd");
    record("scenes/paper_sim.toml", "1", &rrd);
    let figs = dir.join("figs");
    plot(&rrd, &figs, "png");
    let shot = dir.join("shot.png");
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=1280,2400",
        ])
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", figs.join("index.html").display()))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > std::time::Duration::from_secs(90) {
            let _ = child.kill();
            panic!("{browser} did not finish its screenshot");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let (w, h, rgb) = decode_screenshot(&shot);
    // The figures' lines: the palette's first two colours, near enough
    // (the browser scales the images).
    let near = |c: [i32; 3]| {
        rgb.chunks(3)
            .filter(|p| {
                (p[0] as i32 - c[0]).abs() < 40
                    && (p[1] as i32 - c[1]).abs() < 40
                    && (p[2] as i32 - c[2]).abs() < 40
            })
            .count()
    };
    let (blue, red) = (near([31, 119, 180]), near([214, 39, 40]));
    assert!(
        blue > 500 && red > 500,
        "{w}x{h} screenshot: {blue} blue, {red} red pixels: the figures did not render"
    );
}
