//! Event-queue overhead: schedule + pop per event at a steady queue depth.
//! `cargo bench -p sim-core --bench event_queue`

use sim_core::SimTime;
use sim_core::queue::EventQueue;
use std::hint::black_box;
use std::time::Instant;

/// Payload the size of the engine's events (~48 bytes).
#[derive(Clone, Copy)]
struct Payload(#[allow(dead_code)] [u64; 6]);

fn main() {
    println!("{:>12} {:>14} {:>12}", "queue depth", "events", "ns/event");
    for depth in [16usize, 1_024, 16_384, 262_144] {
        let mut q = EventQueue::with_capacity(depth + 1);
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = |now: i64| {
            // xorshift: pseudo-random delays up to 1 ms, like receptions and slots.
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            SimTime::from_ps(now + (x % 1_000_000_000) as i64)
        };
        for _ in 0..depth {
            q.schedule(next(0), Payload([1; 6])).unwrap();
        }
        let events = 4_000_000u64;
        let start = Instant::now();
        for _ in 0..events {
            let (t, e) = q.pop().unwrap();
            black_box(e);
            q.schedule(next(t.as_ps()), Payload([t.as_ps() as u64; 6])).unwrap();
        }
        let ns = start.elapsed().as_nanos() as f64 / events as f64;
        println!("{depth:>12} {events:>14} {ns:>12.1}");
    }
}
