//! The DW1000 receiver: CIR accumulator, leading-edge detection, registers.

pub mod accumulator;
pub mod agc;
pub mod aps011;
pub mod lde;
pub mod pulse;
pub mod registers;

pub use agc::Agc;
pub use aps011::Prf;
pub use lde::{Detection, LdeParams};
pub use pulse::{Pulse, PulseShape, TAP_S};
pub use registers::Registers;
