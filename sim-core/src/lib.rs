#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod engine;
pub mod frame;
pub mod geometry;
pub mod node;
pub mod protocol;
pub mod queue;
pub mod radio;
pub mod rng;
pub mod rules;
pub mod time;

pub use engine::{NullObserver, Observer, RunStats, SimError, run};
pub use frame::{Frame, FrameKind, Payload, RxRecord, TIMESTAMP_MASK, Timestamp40, TxTruth};
pub use geometry::{Point, Pose, Stops, Trajectory, Vec3, WaypointOptions};
pub use node::{Node, NodeId, World};
pub use protocol::{DsTwrSchedule, Protocol, SmnrSchedule, SsTwrSchedule};
pub use radio::{Emission, Radio, Reception, TxNotBefore, TxPlan};
pub use rng::{RngStreams, StreamKey};
pub use rules::{Planned, ProtocolRules};
pub use time::{SimDuration, SimTime};
