//! Where every random draw of a run gets its seed: each one is derived from
//! the scene's `sim.seed` here, in one place, so that a run is reproduced
//! by its seed alone. The derivations add small offsets, so two draws can
//! meet (a forward jitter with `seed = 1` and a backward one with
//! `seed = 0` draw the same knots); they are kept as they are because every
//! recorded run depends on them.

/// The mass perturbation of robot `robot`: the scene seed mixed with an
/// FNV-1a hash of the robot's name (stable across runs and platforms).
pub fn robot_perturbation(scene_seed: u64, robot: &str) -> u64 {
    let name = robot.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    });
    scene_seed ^ name
}

/// One direction of the channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Master to slaves (T_f).
    Forward,
    /// Slaves to master (T_b).
    Backward,
}

/// The channel direction's delay model: the scene seed plus 1 (forward) or
/// 2 (backward).
pub fn channel(scene_seed: u64, direction: Direction) -> u64 {
    scene_seed.wrapping_add(match direction {
        Direction::Forward => 1,
        Direction::Backward => 2,
    })
}

/// A jitter model's delay knots: the direction's seed plus the model's own
/// `seed` key.
pub fn jitter_knots(channel_seed: u64, model_seed: u64) -> u64 {
    channel_seed.wrapping_add(model_seed)
}

/// The same model's packet losses: a stream apart from its knots.
pub fn packet_loss(channel_seed: u64, model_seed: u64) -> u64 {
    jitter_knots(channel_seed, model_seed).wrapping_add(0x9e37_79b9)
}

/// A study's sampled draw `index` of stream `stream` (a point of a
/// `random` study, or an axis's permutation of an `lhs` one): the study's
/// `sample_seed` mixed by SplitMix64, so neighbouring indices draw
/// unrelated streams.
pub fn study_draw(sample_seed: u64, stream: u64, index: u64) -> u64 {
    let mut z = sample_seed
        .wrapping_add(stream.wrapping_mul(0x9e37_79b9_7f4a_7c15))
        .wrapping_add(index.wrapping_mul(0xbf58_476d_1ce4_e5b9));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Robot `robot`'s sensor noise: the robot's perturbation seed on a stream
/// of its own.
pub fn sensors(scene_seed: u64, robot: &str) -> u64 {
    study_draw(robot_perturbation(scene_seed, robot), 0x5e45_0125, 0)
}
