//! The trial domain, pure: a trial's state and how a stored one reads (lease expiry).

mod state;

pub use state::TrialStatus;
