//! A library user's own observer: it watches every step, adds its measure
//! to the summary, and is read back in place as its own type.

use coteleop::metrics::Summary;
use coteleop::sim::{ObserveError, Observer, SimData, SimModel, Simulation};

/// Counts the steps it saw and the largest applied torque, N m.
#[derive(Default)]
struct PeakTorque {
    steps: u64,
    peak_nm: f64,
}

impl Observer for PeakTorque {
    fn step(&mut self, _model: &SimModel, data: &SimData) -> Result<(), ObserveError> {
        self.steps += 1;
        assert_eq!(self.steps, data.step, "one call per step, after it");
        for tau in data.applied.iter().flatten() {
            self.peak_nm = self.peak_nm.max(tau.abs());
        }
        Ok(())
    }

    fn summarize(&self, summary: &mut Summary) {
        summary.extra.insert("peak_torque_nm".into(), self.peak_nm);
    }
}

/// An observer of another type, to ask for the wrong one.
struct Other;
impl Observer for Other {
    fn step(&mut self, _: &SimModel, _: &SimData) -> Result<(), ObserveError> {
        Ok(())
    }
}

#[test]
fn a_users_observer_watches_every_step_and_reads_back_in_place() {
    let scene = crate::common::crate_path("scenes/paper_sim.toml");
    let mut sim =
        Simulation::from_scene_file(scene.to_str().unwrap(), &["sim.duration_s=0.2"]).unwrap();
    let id = sim.add_observer(Box::new(PeakTorque::default()));
    let other = sim.add_observer(Box::new(Other));
    for _ in 0..50 {
        sim.step().unwrap();
    }
    let seen = sim.observer::<PeakTorque>(id).expect("its own type");
    assert_eq!(seen.steps, 50);
    // The peak is the applied torques' largest magnitude so far.
    let now = sim
        .applied()
        .iter()
        .flatten()
        .fold(0.0f64, |a, t| a.max(t.abs()));
    assert!(
        seen.peak_nm >= now && now > 0.0,
        "{} vs {now}",
        seen.peak_nm
    );
    assert!(sim.observer::<PeakTorque>(other).is_none(), "another type");
    assert!(sim.observer::<Other>(id).is_none(), "another type");
    let summary = sim.run_to_end().unwrap();
    let peak = summary.extra["peak_torque_nm"];
    assert!(peak >= now, "{peak}");
    // Taken back, it is gone from the simulation and watches no more.
    let taken = sim.remove_observer(id).expect("still there");
    assert!(sim.observer::<PeakTorque>(id).is_none());
    drop(taken);
    assert!(sim.remove_observer(id).is_none());
}
