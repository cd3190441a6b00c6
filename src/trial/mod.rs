//! The trial domain, pure: a trial's state and how a stored one reads (lease expiry), and the
//! clock every time is read from.

mod clock;
mod state;

pub use clock::{Clock, ManualClock, SystemClock};
pub use state::TrialStatus;
