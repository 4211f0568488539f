//! A controller of your own, written against coteleop's public API only:
//! the decentralized PD of the passive-decomposition literature. Each slave
//! tracks the master's position plus its share of the grasp shape X_S^d
//! (the shares sum to zero, so the slaves' mean follows the master), with
//! the model's gravity compensation, tau = J^T (kp (x_d - x) - kd xdot) +
//! g(q); the master holds still by joint damping and gravity compensation.
//! It runs paper_sim with this controller in place of the scene's and
//! prints the summary.
//!
//! `cargo run --release --example custom_controller [SCENE]`

use coteleop::control::{ControlError, ControlInput, ControlOutput, Controller, RobotState};
use coteleop::metrics::Summary;
use coteleop::runner::{RunOptions, Simulation};
use coteleop::scene::Role;
use coteleop::teleop::CooperativeSpec;

/// The controller and its state.
pub struct DecentralizedPd {
    /// Task stiffness, N/m.
    pub kp: f64,
    /// Task damping, N s/m.
    pub kd: f64,
    /// Joint damping of the master, N m s/rad.
    pub master_damping: f64,
    /// X_S^d: X_1 - X_2, X_2 - X_3, ... stacked, m.
    pub shape: Vec<f64>,
    /// Each slave's offset from the master, fixed at init.
    offsets: Vec<Vec<f64>>,
}

impl DecentralizedPd {
    /// With X_S^d = `shape` (m per task axis per adjacent slave pair).
    pub fn new(kp: f64, kd: f64, shape: Vec<f64>) -> Self {
        Self {
            kp,
            kd,
            master_damping: 1.0,
            shape,
            offsets: Vec::new(),
        }
    }

    /// The slaves' offsets from the master: their centre's offset at the
    /// start plus their shares p_i of the shape (p_i - p_(i+1) = X_S^d
    /// pair i, sum p_i = 0).
    fn offsets(&self, master: &RobotState<'_>, slaves: &[&RobotState<'_>]) -> Vec<Vec<f64>> {
        let m = master.x.len();
        let n = slaves.len() as f64;
        let centre: Vec<f64> = (0..m)
            .map(|a| slaves.iter().map(|r| r.x[a]).sum::<f64>() / n - master.x[a])
            .collect();
        // p_1 = (sum over i of the pair sums before i) / N, then down the chain.
        let mut first = vec![0.0; m];
        let mut running = vec![0.0; m];
        for pair in 0..slaves.len() - 1 {
            for a in 0..m {
                running[a] += self.shape[pair * m + a];
                first[a] += running[a] / n;
            }
        }
        let mut share = first;
        let mut out = Vec::new();
        for (k, _) in slaves.iter().enumerate() {
            out.push((0..m).map(|a| centre[a] + share[a]).collect());
            if k + 1 < slaves.len() {
                for (p, d) in share.iter_mut().zip(&self.shape[k * m..(k + 1) * m]) {
                    *p -= d;
                }
            }
        }
        out
    }
}

/// The master and the slaves (scene order) of a control input.
fn roles<'a>(
    input: &'a ControlInput<'a>,
) -> Result<(&'a RobotState<'a>, Vec<&'a RobotState<'a>>), ControlError> {
    let master = input
        .robots
        .iter()
        .find(|r| r.role == Role::Master)
        .ok_or_else(|| ControlError::Failed("the scene has no master".into()))?;
    let slaves = input
        .robots
        .iter()
        .filter(|r| r.role == Role::Slave)
        .collect();
    Ok((master, slaves))
}

impl Controller for DecentralizedPd {
    fn name(&self) -> &str {
        "decentralized_pd"
    }

    fn init(&mut self, input: &ControlInput<'_>) -> Result<(), ControlError> {
        let (master, slaves) = roles(input)?;
        self.offsets = self.offsets(master, &slaves);
        Ok(())
    }

    fn control(
        &mut self,
        input: &ControlInput<'_>,
        output: &mut ControlOutput<'_>,
    ) -> Result<(), ControlError> {
        let (master, slaves) = roles(input)?;
        let x_m = master.x;
        for (k, r) in slaves.iter().enumerate() {
            // Task force, then tau = J^T F + g on the task Jacobian's rows.
            let force: Vec<f64> = (0..r.x.len())
                .map(|a| self.kp * (x_m[a] + self.offsets[k][a] - r.x[a]) - self.kd * r.xd[a])
                .collect();
            for (j, tau) in output.torques[r.id.index()].iter_mut().enumerate() {
                *tau = r.data.gravity[j]
                    + (0..force.len())
                        .map(|a| r.task.jacobian[(a, j)] * force[a])
                        .sum::<f64>();
            }
        }
        for (j, tau) in output.torques[master.id.index()].iter_mut().enumerate() {
            *tau = master.data.gravity[j] - self.master_damping * master.qd[j];
        }
        Ok(())
    }
}

/// Runs `scene` (with `overrides`) under the decentralized PD, headless.
pub fn run(scene: &str, overrides: &[&str]) -> Result<Summary, Box<dyn std::error::Error>> {
    let sets: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = coteleop::scene::load(scene.as_ref(), &sets)?;
    // The scene's own set point X_S^d, if its cooperative table gives one;
    // else hold the start shape.
    let given = match loaded.scene.control.tables.get("cooperative") {
        Some(t) => t.clone().try_into::<CooperativeSpec>()?.x_s_desired,
        None => None,
    };
    let mut sim = Simulation::from_loaded(&loaded)?;
    let shape = given.unwrap_or_else(|| {
        let x0: Vec<&[f64]> = sim
            .model()
            .robots_of(Role::Slave)
            .map(|r| r.x0.as_slice())
            .collect();
        x0.windows(2)
            .flat_map(|w| w[0].iter().zip(w[1]).map(|(a, b)| a - b))
            .collect()
    });
    sim.set_controller(Box::new(DecentralizedPd::new(400.0, 40.0, shape)))?;
    Ok(sim.run(&RunOptions::default())?)
}

#[allow(dead_code)] // a test includes this file as a module and calls `run`
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scene = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "scenes/paper_sim.toml".to_string());
    let s = run(&scene, &[])?;
    println!("{}", serde_json::to_string_pretty(&s)?);
    Ok(())
}
