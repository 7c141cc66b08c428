//! Localisation, in parts the rigid stage lists and runs: where the local
//! registration starts ([`candidates`]), its schedule and the best fit over
//! the starts ([`local`]), how well a pose explains the scan ([`score`]),
//! the poses the part could be confused with ([`alternatives`]) and the
//! decision between the pose and its rivals ([`decide`]), and the motions
//! the scan does not fix ([`fixing`]); the operator's alignment by point
//! pairs ([`pairs`]).

pub mod alternatives;
pub mod candidates;
pub mod decide;
pub mod deformed;
pub mod fixing;
pub mod local;
pub mod pairs;
pub mod score;
