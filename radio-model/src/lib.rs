#![doc = include_str!("../README.md")]

pub mod channel;
pub mod clock;
pub mod hardware;
pub mod ideal;
pub mod propagation;

pub use clock::{COUNTER_BITS, COUNTER_MODULUS, Clock, FineTime, TICK_HZ, TICK_S, wrapping_delta};
pub use hardware::{ClockConfig, HardwareError, NodeHardware};
pub use ideal::IdealRadio;
pub use propagation::SPEED_OF_LIGHT_MPS;
