//! Plant details: STL, OBJ and COLLADA collision meshes become convex hulls that
//! objects rest on; the master arm touches nothing; commands beyond the URDF
//! effort limit are clamped and counted; the joint PD with model gravity
//! compensation holds its pose.

use crate::common::{crate_path, one_robot_plant, temp_dir};
use coteleop::model::RobotModel;
use coteleop::plant::PlantConfig;
use nalgebra::{Isometry3, Vector3};

/// A one-joint arm whose single link carries a collision mesh: a 10 cm cube
/// centred 0.5 m along x.
fn mesh_arm(dir: &std::path::Path, mesh: &str) -> RobotModel {
    let urdf = dir.join("mesh_arm.urdf");
    std::fs::write(
        &urdf,
        format!(
            r#"<robot name="m"><link name="base"/>
<joint name="j" type="revolute"><parent link="base"/><child link="l"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="100" velocity="5"/></joint>
<link name="l"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
<collision><origin xyz="0.5 0 0"/><geometry><mesh filename="{mesh}"/></geometry></collision></link></robot>"#
        ),
    )
    .unwrap();
    RobotModel::from_urdf_file(&urdf, None).unwrap()
}

fn cube_triangles() -> Vec<[[f32; 3]; 3]> {
    let c = |i: usize| -> [f32; 3] {
        [
            if i & 1 == 0 { -0.05 } else { 0.05 },
            if i & 2 == 0 { -0.05 } else { 0.05 },
            if i & 4 == 0 { -0.05 } else { 0.05 },
        ]
    };
    // 12 triangles over the 8 corners (winding does not matter for a hull).
    [
        [0, 1, 3],
        [0, 3, 2],
        [4, 5, 7],
        [4, 7, 6],
        [0, 1, 5],
        [0, 5, 4],
        [2, 3, 7],
        [2, 7, 6],
        [0, 2, 6],
        [0, 6, 4],
        [1, 3, 7],
        [1, 7, 5],
    ]
    .iter()
    .map(|t| [c(t[0]), c(t[1]), c(t[2])])
    .collect()
}

/// Drops a small box on the mesh link held by a strong joint PD; returns
/// the box's resting height.
fn box_rest_height(model: &RobotModel) -> f64 {
    let mut plant = one_robot_plant(
        model,
        &[0.0],
        PlantConfig {
            dt_s: 1e-3,
            substeps: 4,
            gravity: Vector3::new(0.0, 0.0, -9.81),
            ground: false,
        },
        true,
    );
    plant
        .add_box(
            "box",
            Vector3::new(0.04, 0.04, 0.04),
            0.1,
            Isometry3::translation(0.5, 0.0, 0.08),
            0.8,
            false,
        )
        .unwrap();
    let mut tau = vec![vec![0.0]];
    for _ in 0..1500 {
        let (mut q, mut qd) = ([0.0], [0.0]);
        plant.read_state(coteleop::control::RobotId::from_index(0), &mut q, &mut qd);
        tau[0][0] = -200.0 * q[0] - 20.0 * qd[0];
        plant.step(&mut tau).unwrap();
    }
    plant.body_pose(plant.objects[0].body).translation.vector.z
}

#[test]
fn stl_and_obj_meshes_are_convex_hull_colliders() {
    let dir = temp_dir("meshes");
    let tris = cube_triangles();
    let stl: Vec<stl_io::Triangle> = tris
        .iter()
        .map(|t| stl_io::Triangle {
            normal: stl_io::Normal::new([0.0, 0.0, 1.0]),
            vertices: t.map(stl_io::Vertex::new),
        })
        .collect();
    let mut f = std::fs::File::create(dir.join("cube.stl")).unwrap();
    stl_io::write_stl(&mut f, stl.iter()).unwrap();
    let mut obj = String::new();
    for i in 0..8 {
        let v = [
            if i & 1 == 0 { -0.05 } else { 0.05 },
            if i & 2 == 0 { -0.05 } else { 0.05 },
            if i & 4 == 0 { -0.05 } else { 0.05 },
        ];
        obj.push_str(&format!("v {} {} {}\n", v[0], v[1], v[2]));
    }
    obj.push_str("f 1 2 4 3\nf 5 6 8 7\nf 1 2 6 5\nf 3 4 8 7\nf 1 3 7 5\nf 2 4 8 6\n");
    std::fs::write(dir.join("cube.obj"), obj).unwrap();
    // COLLADA in millimetres (<unit meter="0.001">), as public arm
    // descriptions often are.
    let mut coords = String::new();
    for i in 0..8 {
        for bit in [1, 2, 4] {
            coords.push_str(if i & bit == 0 { "-50 " } else { "50 " });
        }
    }
    let dae = format!(
        r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="millimeter" meter="0.001"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries><geometry id="cube" name="cube"><mesh>
    <source id="cube-pos"><float_array id="cube-pos-array" count="24">{coords}</float_array>
      <technique_common><accessor source="#cube-pos-array" count="8" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <source id="cube-normals"><float_array id="cube-normals-array" count="3">0 0 99</float_array></source>
    <vertices id="cube-vtx"><input semantic="POSITION" source="#cube-pos"/></vertices>
    <triangles count="2"><input semantic="VERTEX" source="#cube-vtx" offset="0"/><p>0 1 2 1 3 2</p></triangles>
  </mesh></geometry></library_geometries>
</COLLADA>"##
    );
    std::fs::write(dir.join("cube.dae"), dae).unwrap();
    for mesh in ["cube.stl", "cube.obj", "cube.dae"] {
        let model = mesh_arm(&dir, mesh);
        assert!(model.warnings.is_empty(), "{:?}", model.warnings);
        let z = box_rest_height(&model);
        // Cube top at z = 0.05, box half height 0.02.
        assert!((z - 0.07).abs() < 0.003, "{mesh}: box rests at z = {z}");
    }
}

#[test]
fn master_touches_nothing() {
    let model = RobotModel::from_urdf_file(crate_path("robots/two_link.urdf"), None).unwrap();
    let config = PlantConfig {
        dt_s: 1e-3,
        substeps: 4,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        ground: true,
    };
    let mut plant = one_robot_plant(&model, &[0.0, 0.0], config, false);
    // A box dropped onto the master's link 1 (at x = 0.4) falls through it to the ground.
    plant
        .add_box(
            "box",
            Vector3::new(0.04, 0.04, 0.04),
            0.1,
            Isometry3::translation(0.4, 0.0, 0.2),
            0.8,
            false,
        )
        .unwrap();
    let mut tau = vec![vec![0.0, 0.0]];
    for _ in 0..1000 {
        plant.step(&mut tau).unwrap();
    }
    let z = plant.body_pose(plant.objects[0].body).translation.vector.z;
    assert!(
        (z - 0.02).abs() < 0.003,
        "box at z = {z}: it should rest on the ground"
    );
}

#[test]
fn torques_beyond_the_effort_limit_are_clamped_and_counted() {
    let model = RobotModel::from_urdf_file(crate_path("robots/phantom_omni.urdf"), None).unwrap();
    let config = PlantConfig {
        dt_s: 1e-3,
        substeps: 4,
        gravity: Vector3::zeros(),
        ground: false,
    };
    let mut plant = one_robot_plant(&model, &[0.0, 0.3, 0.2], config, false);
    let mut tau = vec![vec![5.0, -0.1, -9.0]];
    plant.step(&mut tau).unwrap();
    assert_eq!(
        tau[0],
        vec![0.45, -0.1, -0.45],
        "clamped in place to the URDF effort (0.45 N m)"
    );
    assert_eq!(plant.robots[0].clamp_counts, vec![1, 0, 1]);
}

#[test]
fn joint_pd_with_gravity_compensation_holds_its_pose() {
    // grasp_lift without its task-space targets: every robot holds q0.
    let text = std::fs::read_to_string(crate_path("scenes/grasp_lift.toml")).unwrap();
    let (head, tail) = text.split_at(text.find("[control.targets.slave1]").unwrap());
    let text = format!("{head}{}", &tail[tail.find("[record]").unwrap()..])
        .replace(
            "../robots/",
            &format!("{}/", crate_path("robots").display()),
        )
        .replace("kind = \"task_pd\"", "kind = \"joint_pd\"");
    let dir = temp_dir("joint-pd");
    std::fs::write(dir.join("hold.toml"), text).unwrap();
    let loaded = coteleop::scene::load(
        &dir.join("hold.toml"),
        &[
            "sim.duration_s=1.0".into(),
            "sponge.xyz=[0.0, 0.5, 0.05]".into(),
        ],
    )
    .unwrap();
    let mut sim = coteleop::sim::Simulation::from_loaded(&loaded).unwrap();
    let q0: Vec<Vec<f64>> = sim.data().robots.iter().map(|r| r.q.clone()).collect();
    while !sim.is_finished() {
        sim.step().unwrap();
    }
    let names = sim.model().robots.iter().map(|r| r.name());
    for ((r, name), q0) in sim.data().robots.iter().zip(names).zip(&q0) {
        for (q, q0) in r.q.iter().zip(q0) {
            assert!(
                (q - q0).abs() < 1e-3,
                "robot {name} drifted from {q0} to {q}"
            );
        }
    }
}

#[test]
fn a_fixed_box_carries_a_load_without_moving() {
    // A 2 kg box dropped on a fixed 10 cm table box (its "mass" unused):
    // the table stays where it is, the box comes to rest on its top face.
    let mut plant = coteleop::plant::Plant::new(PlantConfig {
        dt_s: 1e-3,
        substeps: 4,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        ground: false,
    })
    .unwrap();
    let table = Isometry3::translation(0.0, 0.0, 0.5);
    plant
        .add_box("table", Vector3::new(0.3, 0.3, 0.1), 1.0, table, 0.8, true)
        .unwrap();
    plant
        .add_box(
            "load",
            Vector3::new(0.05, 0.05, 0.05),
            2.0,
            Isometry3::translation(0.0, 0.0, 0.6),
            0.8,
            false,
        )
        .unwrap();
    let mut tau: Vec<Vec<f64>> = Vec::new();
    for _ in 0..1500 {
        plant.step(&mut tau).unwrap();
    }
    let at = |i: usize| plant.body_pose(plant.objects[i].body).translation.vector;
    assert_eq!(at(0), table.translation.vector, "the table moved");
    // Top face at 0.55, the load's half height 0.025.
    assert!((at(1).z - 0.575).abs() < 2e-3, "load at z = {}", at(1).z);
}
