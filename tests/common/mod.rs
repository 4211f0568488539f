//! Shared test helpers: random URDF chains, shipped robots, finite differences.
#![allow(dead_code)]

use coteleop::record::rerun_api as rerun;

use coteleop::model::{RobotModel, dynamics};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use std::collections::HashMap;
use std::fmt::Write;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};

/// Path of a file in the crate.
pub fn crate_path(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// The shipped robots and the fixtures with more joints.
pub fn shipped_robots() -> Vec<RobotModel> {
    [
        "robots/two_link.urdf",
        "robots/rrpr.urdf",
        "robots/phantom_omni.urdf",
        "robots/ur_like.urdf",
        "robots/seven_dof.urdf",
    ]
    .iter()
    .map(|p| RobotModel::from_urdf_file(crate_path(p), None).expect("shipped robot loads"))
    .collect()
}

/// One generated joint + link of a random chain.
#[derive(Debug, Clone)]
pub struct GenJoint {
    pub kind: u8, // 0 revolute, 1 prismatic, 2 continuous, 3 fixed
    pub axis: [f64; 3],
    pub xyz: [f64; 3],
    pub rpy: [f64; 3],
    pub mass: f64,
    pub com: [f64; 3],
    pub inertial_rpy: [f64; 3],
    pub box_dims: [f64; 3],
    pub branch: bool,
}

fn vec3(lo: f64, hi: f64) -> impl Strategy<Value = [f64; 3]> {
    [lo..hi, lo..hi, lo..hi]
}

fn gen_joint() -> impl Strategy<Value = GenJoint> {
    (
        prop_oneof![4 => Just(0u8), 2 => Just(1u8), 1 => Just(2u8), 1 => Just(3u8)],
        vec3(-1.0, 1.0).prop_filter("axis not too small", |a| {
            (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt() > 0.2
        }),
        vec3(-0.4, 0.4),
        vec3(-3.1, 3.1),
        0.05f64..3.0,
        vec3(-0.2, 0.2),
        vec3(-3.1, 3.1),
        vec3(0.02, 0.4),
        proptest::bool::weighted(0.2),
    )
        .prop_map(
            |(kind, axis, xyz, rpy, mass, com, inertial_rpy, box_dims, branch)| GenJoint {
                kind,
                axis,
                xyz,
                rpy,
                mass,
                com,
                inertial_rpy,
                box_dims,
                branch,
            },
        )
}

/// Random chains of 1-7 joints (mixes of revolute, prismatic, continuous and
/// fixed joints, rpy offsets, rotated inertial frames, off-chain branches).
pub fn gen_chain() -> impl Strategy<Value = Vec<GenJoint>> {
    proptest::collection::vec(gen_joint(), 1..8).prop_filter("at least one movable joint", |js| {
        js.iter().any(|j| j.kind != 3)
    })
}

fn inertial_xml(s: &mut String, j: &GenJoint) {
    // A solid box of the given dims: always a physical inertia.
    let [a, b, c] = j.box_dims;
    let m = j.mass;
    let (ixx, iyy, izz) = (
        m * (b * b + c * c) / 12.0,
        m * (a * a + c * c) / 12.0,
        m * (a * a + b * b) / 12.0,
    );
    let _ = write!(
        s,
        r#"<inertial><origin xyz="{} {} {}" rpy="{} {} {}"/><mass value="{m}"/><inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>"#,
        j.com[0], j.com[1], j.com[2], j.inertial_rpy[0], j.inertial_rpy[1], j.inertial_rpy[2]
    );
}

/// Writes the chain as URDF; the end effector is link `l{n}`.
pub fn chain_urdf(joints: &[GenJoint]) -> String {
    let mut s = String::from(r#"<?xml version="1.0"?><robot name="gen"><link name="l0"/>"#);
    for (i, j) in joints.iter().enumerate() {
        let kind = ["revolute", "prismatic", "continuous", "fixed"][j.kind as usize];
        let _ = write!(
            s,
            r#"<joint name="j{}" type="{kind}"><parent link="l{i}"/><child link="l{}"/><origin xyz="{} {} {}" rpy="{} {} {}"/><axis xyz="{} {} {}"/><limit lower="-3" upper="3" effort="100" velocity="10"/></joint>"#,
            i + 1,
            i + 1,
            j.xyz[0],
            j.xyz[1],
            j.xyz[2],
            j.rpy[0],
            j.rpy[1],
            j.rpy[2],
            j.axis[0],
            j.axis[1],
            j.axis[2]
        );
        let _ = write!(s, r#"<link name="l{}">"#, i + 1);
        inertial_xml(&mut s, j);
        s.push_str("</link>");
        if j.branch {
            // An off-chain branch through a revolute joint: held at 0.
            let _ = write!(
                s,
                r#"<joint name="b{}" type="revolute"><parent link="l{}"/><child link="branch{}"/><origin xyz="{} {} {}" rpy="{} {} {}"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint><link name="branch{}">"#,
                i + 1,
                i + 1,
                i + 1,
                j.com[2],
                j.com[0],
                j.com[1],
                j.rpy[2],
                j.rpy[0],
                j.rpy[1],
                i + 1
            );
            inertial_xml(&mut s, j);
            s.push_str("</link>");
        }
    }
    s.push_str("</robot>");
    s
}

/// Model of a generated chain with its end effector at the last link.
pub fn chain_model(joints: &[GenJoint]) -> RobotModel {
    let ee = format!("l{}", joints.len());
    RobotModel::from_urdf_str(&chain_urdf(joints), "generated.urdf", Some(&ee))
        .expect("generated chain loads")
}

/// A deterministic pseudo-random vector in [-scale, scale]^n.
pub fn pseudo_random(n: usize, seed: u64, scale: f64) -> Vec<f64> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * scale
        })
        .collect()
}

/// M(q) as a fresh matrix.
pub fn mass_matrix(model: &RobotModel, q: &[f64]) -> DMatrix<f64> {
    let mut d = model.make_data();
    dynamics::crba(model, &mut d, q).unwrap();
    d.mass_matrix.clone()
}

/// RNEA(q, qd, qdd) as a fresh vector.
pub fn rnea(model: &RobotModel, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
    let mut d = model.make_data();
    dynamics::rnea(model, &mut d, q, qd, qdd).unwrap();
    d.tau.clone()
}

/// q + h v.
pub fn axpy(q: &[f64], h: f64, v: &[f64]) -> Vec<f64> {
    q.iter().zip(v).map(|(a, b)| a + h * b).collect()
}

/// max |a - b| / (1 + max |b|) over entries.
pub fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let scale = 1.0 + b.amax();
    (a - b).amax() / scale
}

/// One chunk of a recording.
#[derive(Debug, Clone)]
pub struct RrdChunk {
    /// Entity path.
    pub entity: String,
    /// Rows.
    pub rows: usize,
    /// In the blueprint store.
    pub blueprint: bool,
    /// Static (no timeline).
    pub is_static: bool,
    /// The `Scalars` values of each row (empty without that component).
    pub scalars: Vec<Vec<f64>>,
    /// The `TextDocument` texts of each row (empty without that component).
    pub texts: Vec<String>,
    /// The latest `sim_time` of its rows, s (None without that timeline).
    pub last_time_s: Option<f64>,
}

/// Every chunk of a recording, decoded with Rerun's own decoder.
pub fn read_rrd(path: &std::path::Path) -> Result<Vec<RrdChunk>, String> {
    use re_log_encoding::DecoderApp;
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = Vec::new();
    for msg in DecoderApp::decode_lazy(std::io::BufReader::new(file)) {
        let msg = msg.map_err(|e| format!("{}: decode: {e}", path.display()))?;
        out.extend(rrd_chunk(&msg)?);
    }
    Ok(out)
}

/// The chunk a log message carries, if it carries one.
pub fn rrd_chunk(msg: &re_log_types::LogMsg) -> Result<Option<RrdChunk>, String> {
    use re_log_types::{LogMsg, StoreKind};
    let LogMsg::ArrowMsg(store, arrow) = msg else {
        return Ok(None);
    };
    let chunk = re_chunk::Chunk::from_arrow_msg(arrow).map_err(|e| e.to_string())?;
    Ok(Some(RrdChunk {
        entity: chunk.entity_path().to_string(),
        rows: chunk.num_rows(),
        blueprint: store.kind() == StoreKind::Blueprint,
        is_static: chunk.is_static(),
        scalars: chunk
            .iter_slices::<f64>(rerun::Scalars::descriptor_scalars().component)
            .map(<[f64]>::to_vec)
            .collect(),
        texts: chunk
            .iter_slices::<String>(rerun::TextDocument::descriptor_text().component)
            .flat_map(|v| v.into_iter().map(|s| s.to_string()))
            .collect(),
        last_time_s: chunk
            .timelines()
            .iter()
            .find(|(n, _)| n.as_str() == "sim_time")
            .and_then(|(_, t)| t.times_raw().iter().max().map(|&ns| ns as f64 * 1e-9)),
    }))
}

/// A fresh temporary folder for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("coteleop-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A plant holding one robot (named "arm") and nothing else.
pub fn one_robot_plant(
    model: &RobotModel,
    q0: &[f64],
    config: coteleop::plant::PlantConfig,
    touches_world: bool,
) -> coteleop::plant::Plant {
    let mut plant = coteleop::plant::Plant::new(config).unwrap();
    plant
        .add_robot(coteleop::plant::robot::RobotBuild {
            name: "arm",
            model,
            q0,
            shapes: &coteleop::plant::robot::RobotShapes::load(
                model,
                "arm",
                touches_world,
                None,
                &mut Vec::new(),
            )
            .unwrap(),
            friction: 0.8,
        })
        .unwrap();
    plant
}

/// [`pseudo_random`] as a DVector.
pub fn random_dvector(n: usize, seed: u64, scale: f64) -> DVector<f64> {
    DVector::from_column_slice(&pseudo_random(n, seed, scale))
}

/// Runs a shipped scene (path relative to the crate) with `--set`
/// overrides, headless, and returns its summary. Runs are deterministic, so
/// each (scene, overrides) runs once per test binary and every caller gets
/// the same summary; a caller that waits for a run another thread started
/// gets its result.
pub fn run_scene(scene: &str, sets: &[&str]) -> coteleop::metrics::Summary {
    type Runs = Mutex<HashMap<(String, Vec<String>), Arc<OnceLock<coteleop::metrics::Summary>>>>;
    static RUNS: OnceLock<Runs> = OnceLock::new();
    let key = (
        scene.to_string(),
        sets.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
    );
    let slot = RUNS
        .get_or_init(Default::default)
        .lock()
        .unwrap()
        .entry(key)
        .or_default()
        .clone();
    slot.get_or_init(|| run_scene_uncached(scene, sets)).clone()
}

/// [`run_scene`] computed afresh (for tests that compare two runs).
pub fn run_scene_uncached(scene: &str, sets: &[&str]) -> coteleop::metrics::Summary {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let loaded = coteleop::scene::load(&crate_path(scene), &sets).unwrap();
    let mut sim = coteleop::sim::Simulation::from_loaded(&loaded).unwrap();
    coteleop::session::run(&mut sim, &coteleop::session::RunOptions::default())
        .unwrap()
        .summary
}

/// The coteleop binary, as a command to give arguments.
pub fn coteleop() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_coteleop"))
}

/// Runs a shipped scene for `duration` s recorded to `rrd`; it must succeed.
pub fn record(scene: &str, duration: &str, rrd: &std::path::Path) {
    let out = coteleop()
        .arg("run")
        .arg(crate_path(scene))
        .args(["--duration", duration, "--rrd"])
        .arg(rrd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
