//! The regression suite, one module per property (each opens with a `//!`
//! line saying what it pins), in one binary so that it links once. The
//! shipped scenes' runs are shared between the modules that read them
//! (`common::run_scene`).

#[path = "../common/mod.rs"]
mod common;

mod architecture;
mod bench_tables;
mod classic_schemes;
mod control_rate;
mod controller_comparison;
mod cuboid_closest_point;
mod custom_controller_example;
mod delay_channel;
mod delay_sweep;
mod determinism;
mod device_link;
mod device_protocol;
mod figures;
mod golden_check;
mod grasp_holds;
mod grasp_holds_in_paper_scenes;
mod grasp_release_detected;
mod hosmc_closed_loop;
mod hosmc_runtime_form;
mod implicit_differentiator;
mod implicit_hosmc;
mod inspect_cli;
mod inverse_kinematics;
mod levant_differentiator;
mod live_viewer;
mod mass_perturbation;
mod master_control;
mod mesh_hull_collider;
mod model_identities;
mod null_space_damping;
mod operator_force;
mod pad_contact_force;
mod pad_penetration_bound;
mod passive_decomposition;
mod plant_actuation;
mod plant_colliders_and_limits;
mod realtime;
mod recording;
mod recording_failures;
mod recovery;
mod ripple_metrics;
mod scene_errors;
mod scene_mutations;
mod sensing;
mod signals;
mod smooth_torques_in_paper_scenes;
mod solver_tone;
mod split_step;
mod sponge_lattice;
mod start_checks;
mod studies;
mod swap_scenes;
mod task_space;
mod teleop_contact_forces;
mod teleop_paper_scenes;
mod teleop_scene_errors;
mod two_link_closed_form;
mod urdf_loading;
mod urdf_swap;
mod user_observer;
