//! The `coteleop` command line.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use coteleop::app::inspect;
use coteleop::metrics::Summary;
use coteleop::model::RobotModel;
use coteleop::record::rerun_api as rerun;
use coteleop::session::{RunError, RunOptions};
use coteleop::sim::Simulation;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

// The step loop allocates small temporaries (rapier's pipeline, the
// controllers' matrices): mimalloc serves them faster than the system
// allocator (control 8.9 -> 7.2 us per step on paper_sim when measured).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "coteleop",
    version,
    about = "Cooperative teleoperation simulator"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print a URDF's chain, joints and links, and its kinematics and
    /// dynamics at one state.
    Inspect {
        /// URDF file.
        urdf: PathBuf,
        /// End-effector link (default: the last link before the gripper, or where the tree splits).
        #[arg(long)]
        ee: Option<String>,
        /// Joint positions, comma-separated, chain order (default zeros).
        #[arg(long, allow_hyphen_values = true, value_name = "A,B,...")]
        q: Option<String>,
        /// Joint velocities, comma-separated (default zeros).
        #[arg(long, allow_hyphen_values = true, value_name = "A,B,...")]
        qd: Option<String>,
        /// Gravity vector in m/s^2 (default 0,0,-9.81).
        #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
        gravity: Option<String>,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        ik: IkArgs,
    },
    /// Run a scene headless and record it to a Rerun .rrd file.
    Run(RunArgs),
    /// Draw a recording's figures (the paper's Figs. 4 to 11, the delays,
    /// the grasp forces, the sponge), or a study folder's heatmaps, bands
    /// and box plots, as PNG and SVG, with an index.html page holding the
    /// figures and the run's summary.
    Plot {
        /// Recording (.rrd, or a crashed run's .rrd.partial), or a study's
        /// output folder.
        rrd: PathBuf,
        /// Output folder (default: <recording name>_figures beside it; a
        /// study's _figures inside its folder).
        #[arg(long)]
        out: Option<PathBuf>,
        /// File formats.
        #[arg(long, value_enum, default_value = "png")]
        format: coteleop::app::plot::Format,
        /// Figure size in pixels.
        #[arg(long, default_value = "1600x900", value_name = "WxH")]
        size: String,
    },
    /// Time the closed loop of scenes, with and without recording: median
    /// microseconds per step, real-time factor, time per phase, and the
    /// tracking errors and ripple of the run; `--scaling` adds the
    /// substeps, sponge-resolution and slave-count tables, `--ripple` the
    /// HOSMC discretization table.
    Bench {
        /// Scenes (default: scenes/paper_sim.toml and scenes/paper_experiment.toml).
        scenes: Vec<PathBuf>,
        /// Simulated seconds per run (default: each scene's own
        /// sim.duration_s; 5 s for the scaling tables).
        #[arg(long)]
        duration: Option<f64>,
        /// Runs per configuration (the median is shown).
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        /// Override any scene value, TOML syntax.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Also run the scaling tables (substeps and sponge resolution on
        /// paper_sim, slave count on an RRPR ring).
        #[arg(long)]
        scaling: bool,
        /// Also run the HOSMC discretization table (paper_sim: control rate
        /// x discretization x gains, with ripple and errors).
        #[arg(long)]
        ripple: bool,
        /// Instead, compare every teleoperation kind (hosmc, smc, pd,
        /// p_plus_d, wave, tdpa) on the scenes (default paper_sim,
        /// paper_experiment, contact_wall) under the scene's delays, a
        /// constant 0.5 s and jitter with 10 % loss: tracking, channel
        /// energy, chatter, force tracking, outcome (one run each).
        #[arg(long)]
        classics: bool,
        /// Instead, compare every teleoperation kind under each sensors
        /// profile (ideal, industrial, phantom) on the scenes (default
        /// paper_sim and paper_experiment): ripple, grasp ripple, locked,
        /// shape and master errors on the true state, channel energy,
        /// outcome (one run each).
        #[arg(long)]
        sensors: bool,
        /// Instead, time a study: runs per second at --jobs 1 and 2 (the
        /// study run whole each time) and the per-run overhead.
        #[arg(long, value_name = "STUDY.toml")]
        study: Option<PathBuf>,
    },
    /// Run a scene headless (no recording) and compare its summary with a
    /// golden file: exit 0 when every key holds, 1 when any fails, 2 on bad
    /// input.
    Check {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Golden file (JSON): expected summary values with tolerances.
        #[arg(long, value_name = "GOLDEN.json")]
        expect: PathBuf,
        /// Override any scene value, TOML syntax.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Rewrite the golden file's expected values from this run (keeping
        /// its keys and tolerances).
        #[arg(long)]
        update: bool,
    },
    /// Run a study (a base scene over a grid or samples of its keys, with
    /// seeds) on every core or as one shard of a batch array job; one
    /// Parquet row per run. Exit 0 when every run was executed, whatever
    /// its outcome; 1 when some could not be; 2 on bad input; 128 + the
    /// signal when SIGINT, SIGTERM or SIGHUP stopped it.
    Sweep(SweepArgs),
    /// Rebuild a finalized recording from a crashed or killed run's
    /// `.rrd.partial`: every message written before the cut, with the footer
    /// the viewer and `rerun rrd verify` want.
    Recover {
        /// The crashed run's file (`run.rrd.partial`).
        partial: PathBuf,
        /// The recording to write (default: the name without `.partial`).
        #[arg(short, long)]
        out: Option<PathBuf>,
    },
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scene file (TOML).
    scene: PathBuf,
    /// Recording path (default: the scene's [record] rrd, else
    /// <scene name>.rrd in the working directory).
    #[arg(long)]
    rrd: Option<PathBuf>,
    /// Override sim.duration_s, s.
    #[arg(long)]
    duration: Option<f64>,
    /// Override any scene value, TOML syntax: --set sim.duration_s=5.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Write the summary as JSON here.
    #[arg(long)]
    summary: Option<PathBuf>,
    /// Do not write a recording.
    #[arg(long)]
    no_record: bool,
    /// At the end, draw the run's figures into this folder (as
    /// `coteleop plot`, PNG, 1600x900).
    #[arg(long, value_name = "DIR")]
    figures: Option<PathBuf>,
    /// Pace the run to the wall clock: 1.0 (the default when given
    /// alone) is real time, 0.5 half speed, 2 twice as fast.
    #[arg(long, value_name = "FACTOR", num_args = 0..=1, default_missing_value = "1.0")]
    realtime: Option<f64>,
    /// Stream the recording live to a running Rerun viewer (default URL:
    /// the viewer's own, rerun+http://127.0.0.1:9876/proxy). Alone it
    /// writes no file; with --rrd it writes the file too. Plain gRPC only
    /// (rerun+http): for a remote viewer, tunnel its port.
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = rerun::DEFAULT_CONNECT_URL)]
    connect: Option<String>,
    /// Fail (exit 1) when the run has any warning: a start inside
    /// something, an arm saturated at its effort limits, slaves that do not
    /// track. For regression suites; the summary and recording are written
    /// first.
    #[arg(long)]
    strict: bool,
}

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// Study file (TOML).
    #[arg(required = true)]
    study: Option<PathBuf>,
    /// Runs at once, one per thread (default: the CPUs available).
    #[arg(long)]
    jobs: Option<usize>,
    /// Run only shard I of N (I from 0: runs i with i % N == I), or `auto`
    /// to read it from Slurm, Kubernetes, AWS Batch or Google Batch.
    #[arg(long, value_name = "I/N|auto")]
    shard: Option<String>,
    /// The shard count for `--shard auto` under a Kubernetes Indexed Job
    /// (else COTELEOP_SHARD_COUNT).
    #[arg(long)]
    shard_count: Option<usize>,
    /// Output folder (default: out/<study name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Skip the runs this shard already has on disk.
    #[arg(long)]
    resume: bool,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Check that every shard of a study's folder is complete and write one
    /// table of all runs, in run order.
    Merge {
        /// The study's output folder.
        dir: PathBuf,
        /// The merged Parquet file (default: <DIR>.parquet beside the folder).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the table as CSV here.
        #[arg(long)]
        csv: Option<PathBuf>,
    },
    /// Compare two study tables (Parquet), every column but wall_time_s,
    /// bit for bit: exit 0 when they are the same, 1 when they differ.
    Compare {
        /// A table (a merged file or one shard's part).
        a: PathBuf,
        /// The other.
        b: PathBuf,
    },
}

/// How a failed command ends: 2 for bad input, 1 for a run that failed.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure {
            code: 2,
            error: e.into(),
        }
    }
}

/// Writes `text` to `path`, whole or not at all.
fn write_atomically(path: &Path, text: &str) -> Result<()> {
    Ok(coteleop::files::write_text_atomically(path, text)?)
}

fn print_summary(s: &Summary) {
    println!("scene              {}", s.scene);
    println!(
        "simulated          {:.3} s in {} steps",
        s.sim_time_s, s.steps
    );
    println!(
        "wall time          {:.3} s  ({:.1}x real time)",
        s.wall_time_s, s.real_time_factor
    );
    println!("sponge dropped     {}", s.sponge_dropped);
    println!(
        "grasp force        mean {:.3} N, min {:.3} N",
        s.grasp_force_mean_n, s.grasp_force_min_n
    );
    println!("max penetration    {:.2} mm", s.max_penetration_m * 1e3);
    println!(
        "sponge pad offset  {:.2} mm (max)",
        s.sponge_pad_offset_max_m * 1e3
    );
    let c = s.sponge_centroid_final_m;
    println!(
        "sponge centroid    ({:.4}, {:.4}, {:.4}) m at the end",
        c[0], c[1], c[2]
    );
    println!("controller         {}", s.controller);
    if s.shape_error_final_m.is_some() && s.locked_error_rms_m.is_none() {
        println!("tracking errors    none: the run ended before metrics.settle_s");
    }
    if let (Some(l), Some(lmax), Some(sh), Some(shf), Some(me)) = (
        s.locked_error_rms_m,
        s.locked_error_max_m,
        s.shape_error_rms_m,
        s.shape_error_final_m,
        s.master_error_rms_m,
    ) {
        println!(
            "locked error       rms {:.3} mm, max {:.3} mm (after settle)",
            l * 1e3,
            lmax * 1e3
        );
        println!(
            "shape error        rms {:.3} mm, final {:.3} mm",
            sh * 1e3,
            shf * 1e3
        );
        println!("master error       rms {:.3} mm", me * 1e3);
        if let Some(c) = s.torque_chatter_index {
            println!("torque chatter     {c:.2} 1/s");
        }
        for (robot, e) in &s.control_effort_rms {
            println!("control effort     {robot}: {e:.3} N m (rms)");
        }
    }
    for (robot, n) in &s.clamped_steps {
        if *n > 0 {
            println!("effort clamped     robot '{robot}': {n} steps");
        }
    }
    if let (Some(late), Some(max_ms), Some(p99)) = (
        s.realtime_late_steps,
        s.realtime_max_lateness_ms,
        s.realtime_step_p99_us,
    ) {
        println!(
            "real time          {late} late steps of {}, max lateness {max_ms:.2} ms, step p99 {p99:.1} us",
            s.steps
        );
    }
    if let Some(r) = &s.rrd {
        println!("recording          {r}");
    }
    if let Some(url) = &s.viewer {
        println!("streamed live to   {url}");
    }
    if let Some(d) = &s.device {
        println!(
            "device             {} datagrams on {}, {} taken, {} dropped, waited {:.2} s for the first",
            d.datagrams,
            d.bind,
            d.taken,
            d.dropped_total(),
            d.wait_s
        );
        let dropped: Vec<String> = d
            .dropped
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        if !dropped.is_empty() {
            println!("device dropped     {}", dropped.join(", "));
        }
        println!(
            "device link        {} timeouts ({} updates safe), longest gap {:.1} ms, {} replies ({} clamped, {} not sent)",
            d.timeouts, d.safe_updates, d.max_gap_ms, d.replies, d.clamped_updates, d.send_errors
        );
    }
}

fn run_scene(args: RunArgs) -> std::result::Result<(), Failure> {
    let RunArgs {
        scene,
        rrd,
        duration,
        mut set,
        summary,
        no_record,
        figures,
        realtime,
        connect,
        strict,
    } = args;
    if let Some(f) = realtime
        && !(f.is_finite() && f > 0.0 && f <= 1000.0)
    {
        return Err(anyhow::anyhow!(
            "--realtime {f}: give a factor above 0 and at most 1000 (1.0 is real time, 0.5 half speed)"
        )
        .into());
    }
    if figures.is_some() && no_record {
        return Err(anyhow::anyhow!(
            "--figures draws from the run's recording; leave out --no-record"
        )
        .into());
    }
    if let Some(d) = duration {
        set.push(format!("sim.duration_s={d}"));
    }
    let loaded = coteleop::scene::load(&scene, &set)?;
    if let Some(url) = &connect {
        coteleop::record::parse_viewer_url(url)?;
    }
    if connect.is_some() && no_record {
        return Err(
            anyhow::anyhow!("--connect streams the recording; leave out --no-record").into(),
        );
    }
    if figures.is_some() && connect.is_some() && rrd.is_none() {
        return Err(anyhow::anyhow!(
            "--figures draws from the run's file; with --connect add --rrd FILE"
        )
        .into());
    }
    let rrd_path = if no_record || (connect.is_some() && rrd.is_none()) {
        rrd.clone().filter(|_| !no_record)
    } else {
        Some(match (rrd, &loaded.scene.record.rrd) {
            (Some(p), _) => p,
            (None, Some(p)) => {
                coteleop::files::normalize_lexically(&loaded.resolve("record.rrd", p))
            }
            (None, None) => PathBuf::from(format!(
                "{}.rrd",
                scene
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("coteleop")
            )),
        })
    };
    let mut sim = Simulation::from_loaded(&loaded)?;
    if let (Some(f), Some(_)) = (realtime, &sim.model().device)
        && f != 1.0
    {
        eprintln!("warning: --realtime {f}: a device is in the loop, the run keeps to real time");
    }
    for w in &sim.model().warnings {
        eprintln!("warning: {w}");
    }
    for r in &sim.model().robots {
        if let Some(ik) = &r.ik {
            println!("{}", ik_line(r.name(), ik));
        }
    }
    let stop = Stop::on_signals();
    let opts = RunOptions {
        rrd: rrd_path,
        progress: std::io::stdout().is_terminal(),
        interrupt: Some(stop.flag.clone()),
        profile: false,
        realtime,
        viewer: connect,
        live_device: true,
    };
    let result = coteleop::session::run(&mut sim, &opts);
    let mut interrupted = false;
    let (summary_value, failure) = match result {
        Ok(out) => {
            interrupted = out.interrupted;
            (out.summary, None)
        }
        // A run that stopped partway still has its summary.
        Err(e) => match e.partial_summary().cloned() {
            Some(s) => (
                s,
                Some(Failure {
                    code: 1,
                    error: e.into(),
                }),
            ),
            None => {
                return Err(Failure {
                    // Nobody to drive the run: its own status, so that a
                    // script can start the device and try again.
                    code: match e {
                        RunError::Device(coteleop::device::DeviceError::NoDevice { .. }) => 3,
                        _ => 1,
                    },
                    error: e.into(),
                });
            }
        },
    };
    print_summary(&summary_value);
    // What the run's own numbers say (the scene's warnings were printed at
    // the start).
    for w in &summary_value.warnings {
        if !sim.model().warnings.contains(w) {
            eprintln!("warning: {w}");
        }
    }
    if let Some(p) = summary {
        let json = serde_json::to_string_pretty(&summary_value).map_err(anyhow::Error::from)?;
        // An output that cannot be written is a failure (1), not bad input;
        // the run's own failure, if any, is said too.
        if let Err(e) = write_atomically(&p, &json) {
            if let Some(f) = &failure {
                eprintln!("error: {:#}", f.error);
            }
            return Err(Failure { code: 1, error: e });
        }
    }
    // After the summary is on disk; a figure that fails does not hide how
    // the run ended.
    if let (Some(dir), Some(rrd)) = (&figures, &summary_value.rrd)
        && let Err(f) = plot_into(
            Path::new(rrd),
            dir,
            coteleop::app::plot::Format::Png,
            (1600, 900),
        )
    {
        eprintln!("warning: --figures: {:#}", f.error);
    }
    if let Some(f) = failure {
        return Err(f);
    }
    if interrupted {
        return Err(stop.failure("the recording and summary cover the run so far".into()));
    }
    if strict && !summary_value.warnings.is_empty() {
        return Err(Failure {
            code: 1,
            error: anyhow::anyhow!(
                "--strict: the run has {} warning(s):\n{}",
                summary_value.warnings.len(),
                summary_value.warnings.join("\n")
            ),
        });
    }
    Ok(())
}

/// One line of an inverse-kinematics solution.
fn ik_line(robot: &str, ik: &coteleop::model::ik::IkSolution) -> String {
    let q: Vec<String> = ik.q.iter().map(|v| format!("{v:.4}")).collect();
    format!(
        "ee_start           robot '{robot}': q0 = [{}], residual {:.2e} mm, {:.2e} deg, Jacobian condition {:.1}",
        q.join(", "),
        ik.position_residual_m * 1e3,
        ik.angle_residual_rad.to_degrees(),
        ik.condition_number
    )
}

fn run_plot(
    rrd: PathBuf,
    out: Option<PathBuf>,
    format: coteleop::app::plot::Format,
    size: String,
) -> std::result::Result<(), Failure> {
    let size = size
        .split_once('x')
        .and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)))
        .ok_or_else(|| anyhow::anyhow!("--size '{size}' is not WxH, for example 1600x900"))?;
    if rrd.is_dir() {
        // A study's folder.
        let out = out.unwrap_or_else(|| rrd.join("_figures"));
        let t0 = std::time::Instant::now();
        let report = coteleop::app::plot::study::plot_study(
            &rrd,
            &coteleop::app::plot::PlotOptions {
                out: out.clone(),
                format,
                size,
            },
        )
        .map_err(plot_failure)?;
        let skipped = report
            .skipped
            .iter()
            .map(|(m, why)| (m.as_str(), why.as_str()));
        print_figures(skipped, report.files.len(), &out, t0, &report.index);
        return Ok(());
    }
    let out = out.unwrap_or_else(|| {
        use coteleop::files::{name_with_suffix, strip_name_suffix};
        let name = rrd
            .file_name()
            .unwrap_or_else(|| std::ffi::OsStr::new("recording"));
        let name = strip_name_suffix(name, ".partial").unwrap_or(name);
        let stem = strip_name_suffix(name, ".rrd").unwrap_or(name);
        rrd.with_file_name(name_with_suffix(stem, "_figures"))
    });
    plot_into(&rrd, &out, format, size)
}

/// A figure that cannot be written is an output failure (1); anything
/// else is the input's (2).
fn plot_failure(e: coteleop::app::plot::PlotError) -> Failure {
    Failure {
        code: match e {
            coteleop::app::plot::PlotError::Write { .. } => 1,
            _ => 2,
        },
        error: e.into(),
    }
}

/// Draws the figures of `rrd` into `out` and says what it wrote and skipped.
fn plot_into(
    rrd: &Path,
    out: &Path,
    format: coteleop::app::plot::Format,
    size: (u32, u32),
) -> std::result::Result<(), Failure> {
    let t0 = std::time::Instant::now();
    let report = coteleop::app::plot::plot_recording(
        rrd,
        &coteleop::app::plot::PlotOptions {
            out: out.to_path_buf(),
            format,
            size,
        },
    )
    .map_err(plot_failure)?;
    if let Some(t) = &report.truncated {
        eprintln!(
            "warning: {}: the recording ends early ({t}); plotting what it holds",
            rrd.display()
        );
    }
    let skipped = report
        .skipped
        .iter()
        .map(|s| (s.figure.as_str(), s.reason.as_str()));
    print_figures(skipped, report.files.len(), out, t0, &report.index);
    Ok(())
}

/// What a plot wrote and skipped.
fn print_figures<'a>(
    skipped: impl Iterator<Item = (&'a str, &'a str)>,
    files: usize,
    out: &Path,
    started: std::time::Instant,
    index: &Path,
) {
    for (what, why) in skipped {
        println!("skipped {what}: {why}");
    }
    println!(
        "figures            {files} files in {} ({:.2} s); {}",
        out.display(),
        started.elapsed().as_secs_f64(),
        index.display()
    );
}

/// The most runs per configuration of `bench` (the median of a thousand
/// is as good as it gets on a noisy machine).
const MAX_BENCH_REPEATS: usize = 1000;

/// The name of a stop signal, for messages.
fn signal_name(sig: i32) -> &'static str {
    match sig {
        signal_hook::consts::SIGTERM => "SIGTERM",
        signal_hook::consts::SIGHUP => "SIGHUP",
        _ => "SIGINT",
    }
}

/// The signals that stop work gracefully: Ctrl-C, and what `timeout`,
/// Slurm, Kubernetes and systemd send.
const STOP_SIGNALS: [i32; 3] = [
    signal_hook::consts::SIGINT,
    signal_hook::consts::SIGTERM,
    signal_hook::consts::SIGHUP,
];

/// SIGINT, SIGTERM and SIGHUP ask the work to stop and keep what is
/// finished: they set `stop` and record their number; a second one ends
/// the process at once with 128 + its number.
struct Stop {
    flag: Arc<AtomicBool>,
    signal: Arc<AtomicUsize>,
}

impl Stop {
    fn on_signals() -> Self {
        let flag = Arc::new(AtomicBool::new(false));
        let signal = Arc::new(AtomicUsize::new(0));
        for sig in STOP_SIGNALS {
            // In this order: the shutdown checks the flag before it is set.
            let _ = signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, flag.clone());
            let _ = signal_hook::flag::register(sig, flag.clone());
            let _ = signal_hook::flag::register_usize(sig, signal.clone(), sig as usize);
        }
        Self { flag, signal }
    }

    /// For a command that writes its outputs whole or not at all (plot,
    /// recover, merge): a signal removes what is half-written and ends the
    /// process at once with 128 + its number.
    fn clean_exit_on_signals() {
        let Ok(mut signals) = signal_hook::iterator::Signals::new(STOP_SIGNALS) else {
            return;
        };
        std::thread::spawn(move || {
            if let Some(sig) = signals.forever().next() {
                coteleop::files::remove_unfinished_then(|| {
                    eprintln!(
                        "error: stopped by {}; no half-written file is left",
                        signal_name(sig)
                    );
                    std::process::exit(128 + sig)
                });
            }
        });
    }

    /// The failure of work a signal stopped: exit 128 + its number.
    fn failure(&self, what: String) -> Failure {
        let sig = self.signal.load(Ordering::Relaxed) as i32;
        let name = signal_name(sig);
        Failure {
            code: (128
                + if sig > 0 {
                    sig
                } else {
                    signal_hook::consts::SIGINT
                }) as u8,
            error: anyhow::anyhow!("stopped by {name}; {what}"),
        }
    }
}

fn run_sweep(args: SweepArgs) -> std::result::Result<(), Failure> {
    use coteleop::app::study::StudyError;
    use coteleop::app::study::{Prepared, Shard, Study, SweepOptions};
    // Bad input exits 2; work left undone (an incomplete folder, I/O) 1.
    let code_of = |e: &StudyError| match e {
        StudyError::Invalid { .. } | StudyError::Points(_) => 2,
        _ => 1,
    };
    let fail = |e: StudyError| Failure {
        code: code_of(&e),
        error: e.into(),
    };
    match args.command {
        Some(SweepCommand::Merge { dir, out, csv }) => {
            Stop::clean_exit_on_signals();
            let out = match out {
                Some(o) => o,
                None => {
                    let dir = dir.canonicalize().map_err(|e| {
                        anyhow::anyhow!("{}: {e}; give a study's --out folder", dir.display())
                    })?;
                    coteleop::app::study::merged_table_beside(&dir)
                }
            };
            let report = coteleop::app::study::merge(&dir, &out, csv.as_deref()).map_err(fail)?;
            println!(
                "merged {} runs from {} shards ({} not ok) into {}",
                report.runs,
                report.shards,
                report.failed,
                out.display()
            );
            if let Some(c) = csv {
                println!("csv: {}", c.display());
            }
            return Ok(());
        }
        Some(SweepCommand::Compare { a, b }) => {
            use coteleop::app::study::table::Table;
            // A file that is not a table is bad input (2), whatever the
            // error type says: 1 means "the tables differ".
            let read = |p: &Path| {
                Table::read_parquet(p).map_err(|e| Failure {
                    code: 2,
                    error: e.into(),
                })
            };
            let (ta, tb) = (read(&a)?, read(&b)?);
            let differences = coteleop::app::study::compare(&ta, &tb, 20);
            if differences.is_empty() {
                println!(
                    "same: {} runs, {} columns (wall_time_s not compared)",
                    ta.rows.len(),
                    ta.columns.len()
                );
                return Ok(());
            }
            for d in &differences {
                println!("{d}");
            }
            return Err(Failure {
                code: 1,
                error: anyhow::anyhow!("{} and {} differ", a.display(), b.display()),
            });
        }
        None => {}
    }
    let Some(study_path) = args.study else {
        return Err(anyhow::anyhow!("give a study file, or `sweep merge DIR`").into());
    };
    let max_jobs = coteleop::app::study::exec::MAX_JOBS;
    let jobs = match args.jobs {
        Some(n) if !(1..=max_jobs).contains(&n) => {
            return Err(anyhow::anyhow!("--jobs {n}: give 1 to {max_jobs} runs at once").into());
        }
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let study = Study::load(&study_path)?;
    let out = args
        .out
        .unwrap_or_else(|| coteleop::app::study::default_out(&study_path));
    // A folder that exists already says how it is sharded.
    let existing = coteleop::app::study::folder_sharding(&out).map_err(fail)?;
    let (shard, slurm_array) = match args.shard.as_deref() {
        None => (Shard::ALL, None),
        Some("auto") => {
            let task = Shard::from_env_in(|k| std::env::var(k).ok(), args.shard_count, existing)
                .map_err(anyhow::Error::msg)?;
            eprintln!(
                "--shard auto: {} array task, shard {}",
                task.engine, task.shard
            );
            (task.shard, task.slurm_array)
        }
        Some(s) => {
            let shard = Shard::parse(s).map_err(anyhow::Error::msg)?;
            if let Some(n) = args.shard_count
                && n != shard.count
            {
                return Err(anyhow::anyhow!(
                    "--shard {s} and --shard-count {n} disagree; --shard-count is for --shard auto, leave it out"
                )
                .into());
            }
            (shard, None)
        }
    };
    let stop = Stop::on_signals();
    let t0 = std::time::Instant::now();
    let prepared = Prepared::new(study, jobs)?;
    let plan = &prepared.plan;
    let mine = (0..plan.runs()).filter(|&i| shard.owns(i)).count();
    eprintln!(
        "study {}: {} runs ({} points x {} seeds), every point checked in {:.1} s; shard {shard}: {mine} runs on {jobs} threads",
        study_path.display(),
        plan.runs(),
        plan.points(),
        prepared.study.seeds,
        t0.elapsed().as_secs_f64()
    );
    let outcome = prepared
        .run_shard(&SweepOptions {
            out: out.clone(),
            jobs,
            shard,
            resume: args.resume,
            progress: if std::io::stderr().is_terminal() {
                coteleop::app::study::ProgressMode::Bar
            } else {
                coteleop::app::study::ProgressMode::Lines
            },
            interrupt: stop.flag.clone(),
            slurm_array,
        })
        .map_err(fail)?;
    println!(
        "shard {shard}: {} of {} runs on disk ({} resumed, {} not ok) in {:.1} s; table {}",
        outcome.runs_done,
        outcome.runs_total,
        outcome.runs_resumed,
        outcome.runs_failed,
        outcome.wall_time_s,
        outcome.part.display()
    );
    let left = outcome.runs_total - outcome.runs_done;
    let not_run = format!(
        "{left} {} not executed",
        if left == 1 { "run was" } else { "runs were" }
    );
    if outcome.interrupted && left > 0 {
        return Err(stop.failure(format!(
            "{not_run}; run the same command with --resume to finish them"
        )));
    }
    if left > 0 {
        return Err(Failure {
            code: 1,
            error: anyhow::anyhow!(
                "{not_run}{}; run the same command with --resume to finish them",
                if outcome.interrupted {
                    " (interrupted)"
                } else {
                    ""
                }
            ),
        });
    }
    Ok(())
}

fn run_check(
    scene: PathBuf,
    expect: PathBuf,
    set: Vec<String>,
    update: bool,
) -> std::result::Result<(), Failure> {
    use coteleop::app::check::{Golden, render};
    let golden = Golden::read(&expect)?;
    let loaded = coteleop::scene::load(&scene, &set)?;
    let mut sim = Simulation::from_loaded(&loaded)?;
    let stop = Stop::on_signals();
    let result = coteleop::session::run(
        &mut sim,
        &RunOptions {
            interrupt: Some(stop.flag.clone()),
            ..Default::default()
        },
    );
    if matches!(&result, Ok(out) if out.interrupted) {
        // A part of the run says nothing about the golden values.
        return Err(stop.failure(format!(
            "the run stopped at {:.3} s of {:.3} s: nothing was compared{}",
            sim.data().time_s(sim.model()),
            sim.model().total_steps as f64 * sim.model().dt_s(),
            if update {
                " and the golden file was not updated"
            } else {
                ""
            }
        )));
    }
    let (summary, failure) = match result {
        Ok(out) => (out.summary, None),
        Err(RunError::Diverged {
            source, summary, ..
        }) => (*summary, Some(source.to_string())),
        Err(e) => {
            return Err(Failure {
                code: 1,
                error: e.into(),
            });
        }
    };
    let value = serde_json::to_value(&summary).map_err(anyhow::Error::from)?;
    if update {
        if let Some(f) = failure {
            return Err(Failure {
                code: 1,
                error: anyhow::anyhow!("{f}; the golden file was not updated"),
            });
        }
        write_atomically(&expect, &golden.updated(&value)?)?;
        println!("updated {}", expect.display());
        return Ok(());
    }
    let rows = golden.compare(&value)?;
    println!("scene  {}", scene.display());
    println!("golden {}", expect.display());
    print!("{}", render(&rows));
    if let Some(f) = failure {
        return Err(Failure {
            code: 1,
            error: anyhow::anyhow!("{f}"),
        });
    }
    if rows.iter().any(|r| !r.pass) {
        return Err(Failure {
            code: 1,
            error: anyhow::anyhow!(
                "{}: {} of {} checks failed",
                expect.display(),
                rows.iter().filter(|r| !r.pass).count(),
                rows.len()
            ),
        });
    }
    Ok(())
}

/// `bench --classics`: every teleoperation kind on the scenes (default
/// paper_sim, paper_experiment and contact_wall) under the comparison's
/// channels.
fn run_comparison(
    scenes: Vec<PathBuf>,
    duration: Option<f64>,
    sets: Vec<String>,
) -> std::result::Result<(), Failure> {
    run_table(
        scenes,
        &[
            "scenes/paper_sim.toml",
            "scenes/paper_experiment.toml",
            "scenes/contact_wall.toml",
        ],
        duration,
        sets,
        "teleoperation kinds compared: rms errors after metrics.settle_s, in mm; E_max: the most energy the channel had generated, mJ (passive: <= 0); chatter: torque total variation per second over RMS, 1/s; while the sponge touches a fixed object: F rms, the rms of |F_h + F_L|, N, and F ratio, the mean |F_L| / |F_h| (1: the operator feels the wall at scale)",
        coteleop::app::bench::comparison_table,
    )
}

/// `bench --sensors`: every teleoperation kind under each sensors profile
/// on the scenes (default paper_sim and paper_experiment).
fn run_sensors_comparison(
    scenes: Vec<PathBuf>,
    duration: Option<f64>,
    sets: Vec<String>,
) -> std::result::Result<(), Failure> {
    run_table(
        scenes,
        &["scenes/paper_sim.toml", "scenes/paper_experiment.toml"],
        duration,
        sets,
        "teleoperation kinds under each sensors profile: ripple, the worst slave joint's torque ripple (peak to peak above 5 Hz) in % of its RMS, over the joints carrying at least 1 % of their arm's largest RMS; grasp, the worst grasp-force ripple, mN peak to peak; locked, shape: rms errors after metrics.settle_s on the true state, um; master: rms error, mm; E_max: the most energy the channel had generated, mJ (passive: <= 0)",
        coteleop::app::bench::sensors_table,
    )
}

/// A comparison table of `bench`: on `scenes` (else `defaults`), with the
/// overrides and the duration, after a line saying what the columns are.
fn run_table(
    mut scenes: Vec<PathBuf>,
    defaults: &[&str],
    duration: Option<f64>,
    mut sets: Vec<String>,
    legend: &str,
    table: fn(&[PathBuf], &[String]) -> Result<(), RunError>,
) -> std::result::Result<(), Failure> {
    if scenes.is_empty() {
        scenes = defaults.iter().map(PathBuf::from).collect();
    }
    sets.extend(duration.map(|d| format!("sim.duration_s={d}")));
    println!("{legend}");
    table(&scenes, &sets)?;
    Ok(())
}

fn run_bench(
    mut scenes: Vec<PathBuf>,
    duration: Option<f64>,
    repeats: usize,
    set: Vec<String>,
    scaling: bool,
    ripple: bool,
) -> std::result::Result<(), Failure> {
    let here = |p: &str| PathBuf::from(p);
    if scenes.is_empty() {
        scenes = vec![
            here("scenes/paper_sim.toml"),
            here("scenes/paper_experiment.toml"),
        ];
    }
    let mut sets = set.clone();
    sets.extend(duration.map(|d| format!("sim.duration_s={d}")));
    let span = match duration {
        Some(d) => format!("{d} s simulated per run"),
        None => "each scene for its own duration".to_string(),
    };
    println!("machine: {}", coteleop::timing::machine_description());
    println!(
        "closed loop, {span}, median of {repeats}; us/step wall time, cpu us all threads of the process (the cost on one core); phases in us per step; errors in mm; ripple: the worst slave joint's torque ripple, % of its RMS; grasp: the worst grasp-force ripple, mN"
    );
    coteleop::app::bench::closed_loop_table(&scenes, &sets, repeats)?;
    println!();
    coteleop::app::bench::recording_size_table(&scenes, &sets)?;
    if scaling {
        let d = duration.unwrap_or(coteleop::app::bench::SCALING_DURATION_S);
        coteleop::app::bench::scaling_tables(Path::new("scenes"), d, repeats, &set)?;
    }
    if ripple {
        println!();
        let mut sets = set.clone();
        sets.extend(duration.map(|d| format!("sim.duration_s={d}")));
        coteleop::app::bench::ripple_table(Path::new("scenes"), &sets, repeats)?;
    }
    Ok(())
}

fn run_recover(partial: PathBuf, out: Option<PathBuf>) -> std::result::Result<(), Failure> {
    use coteleop::record::recover::{RecoverError, default_output, recover};
    let out = out.unwrap_or_else(|| default_output(&partial));
    let r = recover(&partial, &out).map_err(|e| Failure {
        // Bad input 2 (not a recording, an output in the way); I/O 1.
        code: match e {
            RecoverError::Write(_) => 1,
            _ => 2,
        },
        error: e.into(),
    })?;
    println!(
        "recovered          {} messages ({} chunks), {} of {} bytes of {}",
        r.messages,
        r.chunks,
        r.bytes_decoded,
        r.bytes_in,
        partial.display()
    );
    match r.sim_time_s {
        Some(t) => println!("simulated time     up to {t:.3} s"),
        None => println!("simulated time     none: the run was cut before its first signals"),
    }
    if let Some(cut) = &r.cut {
        println!("cut                {cut}");
    }
    println!("recording          {}", r.out.display());
    Ok(())
}

fn parse_list(s: &str, flag: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|t| {
            let t = t.trim();
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .with_context(|| format!("{flag}: '{t}' is not a finite number"))
        })
        .collect()
}

fn state(
    file: &std::path::Path,
    model: &RobotModel,
    arg: Option<&str>,
    flag: &str,
) -> Result<Vec<f64>> {
    let n = model.dof();
    let Some(s) = arg else {
        return Ok(vec![0.0; n]);
    };
    let v = parse_list(s, flag).with_context(|| file.display().to_string())?;
    if v.len() != n {
        bail!(
            "{}: {flag} has {} values but the chain to '{}' has {n} joints ({})",
            file.display(),
            v.len(),
            model.ee_link_name(),
            model.joint_names().join(", ")
        );
    }
    Ok(v)
}

/// `inspect`'s inverse-kinematics and base options.
#[derive(clap::Args)]
struct IkArgs {
    /// Solve for the joint positions that put the end effector here
    /// (world frame, m) and evaluate there: q, residual, condition.
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    ik: Option<String>,
    /// With --ik: the world direction the end effector's
    /// --approach-axis points along.
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    approach: Option<String>,
    /// With --approach: the end-effector axis (x, y, z, -x, -y, -z).
    #[arg(long, default_value = "z", allow_hyphen_values = true)]
    approach_axis: String,
    /// With --approach: the world direction the next axis turns to.
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    up: Option<String>,
    /// With --ik: the posture a redundant arm stays close to.
    #[arg(long, allow_hyphen_values = true, value_name = "A,B,...")]
    q_hint: Option<String>,
    /// The base's position in the world, m (default 0,0,0).
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    base_xyz: Option<String>,
    /// The base's roll, pitch, yaw, rad (default 0,0,0).
    #[arg(long, allow_hyphen_values = true, value_name = "R,P,Y")]
    base_rpy: Option<String>,
}

/// Three finite numbers from a comma-separated flag.
fn vec3(file: &Path, s: &str, flag: &str) -> Result<nalgebra::Vector3<f64>> {
    let v = parse_list(s, flag).with_context(|| file.display().to_string())?;
    let [x, y, z] = v[..] else {
        bail!("{}: {flag} needs 3 values, got {}", file.display(), v.len());
    };
    Ok(nalgebra::Vector3::new(x, y, z))
}

fn run_inspect(
    urdf: PathBuf,
    ee: Option<String>,
    [q, qd, gravity]: [Option<String>; 3],
    json: bool,
    ik: IkArgs,
) -> std::result::Result<(), Failure> {
    use coteleop::model::ik;
    let mut model = RobotModel::from_urdf_file(&urdf, ee.as_deref())?;
    for w in &model.warnings {
        eprintln!("warning: {}: {w}", urdf.display());
    }
    if let Some(g) = gravity {
        model.set_gravity(vec3(&urdf, &g, "--gravity")?);
    }
    if ik.base_xyz.is_some() || ik.base_rpy.is_some() {
        let xyz = match &ik.base_xyz {
            Some(s) => vec3(&urdf, s, "--base-xyz")?,
            None => nalgebra::Vector3::zeros(),
        };
        let rpy = match &ik.base_rpy {
            Some(s) => vec3(&urdf, s, "--base-rpy")?,
            None => nalgebra::Vector3::zeros(),
        };
        model.set_base_pose(coteleop::model::pose_from_xyz_rpy(&xyz.into(), &rpy.into()));
    }
    let needs_ik = [&ik.approach, &ik.up, &ik.q_hint]
        .iter()
        .any(|o| o.is_some());
    let solution = match &ik.ik {
        None if needs_ik => {
            return Err(anyhow::anyhow!("--approach, --up and --q-hint go with --ik X,Y,Z").into());
        }
        None => None,
        Some(_) if q.is_some() => {
            return Err(anyhow::anyhow!("--ik solves for q: leave out --q").into());
        }
        Some(target) => {
            let approach = ik
                .approach
                .as_deref()
                .map(|s| vec3(&urdf, s, "--approach"))
                .transpose()?;
            let up = ik
                .up
                .as_deref()
                .map(|s| vec3(&urdf, s, "--up"))
                .transpose()?;
            let target = ik::IkTarget::toward(
                vec3(&urdf, target, "--ik")?,
                approach,
                &ik.approach_axis,
                up,
            )
            .map_err(|e| anyhow::anyhow!("{}: --approach-axis: {e}", urdf.display()))?;
            let opts = ik::IkOptions {
                q_hint: ik
                    .q_hint
                    .as_deref()
                    .map(|h| state(&urdf, &model, Some(h), "--q-hint"))
                    .transpose()?,
                ..Default::default()
            };
            let s = ik::solve(&model, &target, &opts).map_err(|e| Failure {
                code: 1,
                error: anyhow::anyhow!("{}: --ik: {e}", urdf.display()),
            })?;
            Some(s)
        }
    };
    let q = match &solution {
        Some(s) => s.q.clone(),
        None => state(&urdf, &model, q.as_deref(), "--q")?,
    };
    let qd = state(&urdf, &model, qd.as_deref(), "--qd")?;
    let values = inspect::evaluate(&model, &q, &qd).with_context(|| urdf.display().to_string())?;
    if json {
        let mut v = serde_json::to_value(&values).map_err(anyhow::Error::from)?;
        if let (Some(s), Some(obj)) = (&solution, v.as_object_mut()) {
            obj.insert(
                "ik".into(),
                serde_json::to_value(s).map_err(anyhow::Error::from)?,
            );
        }
        println!("{v}");
    } else {
        if let Some(s) = &solution {
            println!("inverse kinematics (chain order)");
            let names = model.joint_names();
            for (name, v) in names.iter().zip(&s.q) {
                println!("  {name:<24} {v:>12.6}");
            }
            println!(
                "  residual {:.3e} mm, {:.3e} deg; Jacobian condition number {:.2}; start {}, {} iterations",
                s.position_residual_m * 1e3,
                s.angle_residual_rad.to_degrees(),
                s.condition_number,
                s.start,
                s.iterations
            );
            println!();
        }
        print!("{}", inspect::render_table(&model, &values, ee.is_none()));
    }
    Ok(())
}

fn main() -> ExitCode {
    // A closed pipe (`coteleop inspect ... | head`) ends the process quietly,
    // as it does any Unix filter, instead of a panic in println!.
    // SAFETY: resetting a signal's disposition before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect {
            urdf,
            ee,
            q,
            qd,
            gravity,
            json,
            ik,
        } => run_inspect(urdf, ee, [q, qd, gravity], json, ik),
        Command::Run(args) => run_scene(args),
        Command::Plot {
            rrd,
            out,
            format,
            size,
        } => {
            Stop::clean_exit_on_signals();
            run_plot(rrd, out, format, size)
        }
        Command::Check {
            scene,
            expect,
            set,
            update,
        } => run_check(scene, expect, set, update),
        Command::Bench { repeats, .. } if !(1..=MAX_BENCH_REPEATS).contains(&repeats) => {
            Err(Failure::from(anyhow::anyhow!(
                "--repeats {repeats}: give 1 to {MAX_BENCH_REPEATS} runs per configuration"
            )))
        }
        Command::Bench {
            scenes,
            duration,
            repeats,
            set,
            scaling,
            ripple,
            classics,
            sensors,
            study,
        } => {
            let stop = Stop::on_signals();
            coteleop::app::bench::stop_on(stop.flag.clone());
            let result = match study {
                Some(study) => coteleop::app::bench::study_table(&study, &[1, 2], 10)
                    .map_err(|e| Failure::from(anyhow::Error::from(e))),
                None if classics => run_comparison(scenes, duration, set),
                None if sensors => run_sensors_comparison(scenes, duration, set),
                None => run_bench(scenes, duration, repeats, set, scaling, ripple),
            };
            match result {
                Err(_) if stop.flag.load(Ordering::Relaxed) => Err(stop
                    .failure("the rows printed above are complete; the rest did not run".into())),
                r => r,
            }
        }
        Command::Sweep(args) => run_sweep(args),
        Command::Recover { partial, out } => {
            Stop::clean_exit_on_signals();
            run_recover(partial, out)
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure { code, error: e }) => {
            // The chain of causes joined, skipping a cause whose text the
            // message above it already quotes; a line per error (a scene
            // reports all of its errors, one per line).
            let mut msg = String::new();
            for cause in e.chain() {
                let text = cause.to_string();
                if !msg.contains(&text) {
                    if !msg.is_empty() {
                        msg.push_str(": ");
                    }
                    msg.push_str(&text);
                }
            }
            for line in msg.lines() {
                eprintln!("error: {line}");
            }
            ExitCode::from(code)
        }
    }
}
