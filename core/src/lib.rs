//! rtobd-core: the pure part of rtobd, enforced by its dependency list (no sockets,
//! clocks, threads, logging, plotting or shared memory: `cargo tree -p rtobd-core`).
//!
//! | module | what it is for |
//! |---|---|
//! | [`units`] | the one place where the paper's units (kg*cm^2, N*cm/A, Hz, pulses/rev) become SI |
//! | [`model`] | plant physics: DC motor, gearbox, gravity, friction, parameter variation |
//! | [`filter`] | discrete first-order filters, exact (zero-order hold) or Tustin |
//! | [`observer`] | velocity estimate, disturbance observer (DOB), reaction torque observer (RTOB) |
//! | [`control`] | acceleration control with DOB, gravity hold, friction feedforward, bilateral 4-channel |
//! | [`step`] | THE per-axis step (estimate -> law -> limit -> command), used by every caller |
//! | [`controller`] | the daemon's control law over all axes: modes, pairs, bumpless transfer, safe stop |
//! | [`safety`] | per-cycle supervision and the fault latch |
//! | [`wire`] | what the daemon and its readers agree on: modes, fault bits, the axis limit |
//! | [`ident`] | least-squares identification of friction, gravity and inertia |
//! | [`calib`] | calibration procedures (friction, gravity, inertia, verification) on any axis |
//! | [`drive`] | CAN protocol codecs: CiA 402 cyclic synchronous torque, MIT mode |
//! | [`sim`] | RK4 plant simulation with ground truth; simulated CiA 402 and MIT drives; SYNC-locked time |
//!
//! Sign convention used everywhere: every torque that is not the motor's own is a
//! *load torque* on the motor shaft (motor side, N*m), positive when it opposes positive
//! motor torque, as in the paper's eq. 2: `J*theta_ddot = Kt*i - tau_load`.

pub mod calib;
pub mod control;
pub mod controller;
pub mod drive;
pub mod filter;
pub mod fuzz;
pub mod ident;
pub mod model;
pub mod observer;
pub mod safety;
pub mod sim;
pub mod step;
pub mod units;
pub mod wire;
