//! The commands behind the CLI, as functions: `coteleop bench`
//! ([`bench`](mod@bench)), `check` ([`check`]), `inspect` ([`inspect`]), `plot`
//! ([`plot`]) and `sweep` ([`study`]). They sit above everything else and
//! nothing below imports them.

pub mod bench;
pub mod check;
pub mod inspect;
pub mod plot;
pub mod study;
