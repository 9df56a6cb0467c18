//! Event-queue overhead: schedule + pop of an event at a steady queue depth (16 to 262 144
//! pending events), 1000 events per timed iteration. Statistics by criterion, written to results/perf/event_queue.json.
//! `cargo bench -p sim-core --bench event_queue`

use sim_core::SimTime;
use sim_core::queue::EventQueue;
use std::hint::black_box;

#[path = "../../benches/support/criterion_report.rs"]
mod criterion_report;

/// Events scheduled and popped per timed iteration.
const EVENTS_PER_ITERATION: u64 = 1000;

/// Payload the size of the engine's events (~48 bytes).
#[derive(Clone, Copy)]
struct Payload(#[allow(dead_code)] [u64; 6]);

fn main() {
    let started = std::time::SystemTime::now();
    let mut c = criterion_report::criterion(50, 3.0);
    let mut group = c.benchmark_group("event queue schedule + pop");
    for depth in [16usize, 1_024, 16_384, 262_144] {
        let mut q = EventQueue::with_capacity(depth + 1);
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |now: i64| {
            // xorshift: pseudo-random delays up to 1 ms, like receptions and slots.
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            SimTime::from_ps(now + (x % 1_000_000_000) as i64)
        };
        for _ in 0..depth {
            q.schedule(next(0), Payload([1; 6])).unwrap();
        }
        // 1000 events per iteration, so that the harness's per-call cost does not count.
        group.throughput(criterion::Throughput::Elements(EVENTS_PER_ITERATION));
        group.bench_function(format!("depth={depth} x{EVENTS_PER_ITERATION}"), |b| {
            b.iter(|| {
                for _ in 0..EVENTS_PER_ITERATION {
                    let (t, e) = q.pop().unwrap();
                    black_box(e);
                    q.schedule(next(t.as_ps()), Payload([t.as_ps() as u64; 6])).unwrap();
                }
            })
        });
    }
    group.finish();
    c.final_summary();
    criterion_report::write("event_queue", started);
}
