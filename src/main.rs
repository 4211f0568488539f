//! The `coteleop` command line.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use coteleop::inspect;
use coteleop::model::RobotModel;
use std::path::PathBuf;
use std::process::ExitCode;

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
        /// End-effector link (default: the last link of the longest chain).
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
    },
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

fn run_inspect(
    urdf: PathBuf,
    ee: Option<String>,
    q: Option<String>,
    qd: Option<String>,
    gravity: Option<String>,
    json: bool,
) -> Result<()> {
    let mut model = RobotModel::from_urdf_file(&urdf, ee.as_deref())?;
    for w in &model.warnings {
        eprintln!("warning: {}: {w}", urdf.display());
    }
    if let Some(g) = gravity {
        let g = parse_list(&g, "--gravity").with_context(|| urdf.display().to_string())?;
        let [x, y, z] = g[..] else {
            bail!(
                "{}: --gravity needs 3 values, got {}",
                urdf.display(),
                g.len()
            );
        };
        model.set_gravity(nalgebra::Vector3::new(x, y, z));
    }
    let q = state(&urdf, &model, q.as_deref(), "--q")?;
    let qd = state(&urdf, &model, qd.as_deref(), "--qd")?;
    let values = inspect::evaluate(&model, &q, &qd).with_context(|| urdf.display().to_string())?;
    if json {
        println!("{}", serde_json::to_string(&values)?);
    } else {
        print!("{}", inspect::render_table(&model, &values, ee.is_none()));
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect {
            urdf,
            ee,
            q,
            qd,
            gravity,
            json,
        } => run_inspect(urdf, ee, q, qd, gravity, json),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the chain of causes joined, skipping a cause whose
            // text the message above it already quotes.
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
            let msg = msg.replace('\n', " ");
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
    }
}
