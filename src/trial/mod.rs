//! The trial domain, pure: a trial's state and how a stored one reads (lease expiry), how
//! its lease changes, which results it accepts, and the clock every time is read from.

mod clock;
pub mod lease;
pub mod observe_rules;
mod phase;
mod state;

pub use clock::{Clock, ManualClock, SystemClock};
pub use lease::LeaseChange;
pub use observe_rules::ResultIn;
pub use phase::TrialPhase;
pub use state::TrialStatus;
