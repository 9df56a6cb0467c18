//! The event queue: a binary min-heap keyed by (time, insertion sequence).
//!
//! Two events at the same picosecond run in the order they were scheduled, so a run never
//! depends on heap internals. Cancellation is lazy: a cancelled id is remembered and its
//! entry is dropped when it reaches the top, which keeps `schedule` and `pop` O(log n).

use crate::time::SimTime;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashSet};

/// Handle of a scheduled event, unique within one queue.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct EventId(u64);

struct Entry<E> {
    time: SimTime,
    seq: u64,
    event: E,
}

impl<E> PartialEq for Entry<E> {
    fn eq(&self, other: &Self) -> bool {
        (self.time, self.seq) == (other.time, other.seq)
    }
}
impl<E> Eq for Entry<E> {}
impl<E> PartialOrd for Entry<E> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl<E> Ord for Entry<E> {
    // Reversed: BinaryHeap is a max-heap and we want the earliest (time, seq) first.
    fn cmp(&self, other: &Self) -> Ordering {
        (other.time, other.seq).cmp(&(self.time, self.seq))
    }
}

/// A deterministic priority queue of events of type `E`.
pub struct EventQueue<E> {
    heap: BinaryHeap<Entry<E>>,
    next_seq: u64,
    cancelled: HashSet<u64>,
    now: SimTime,
}

impl<E> Default for EventQueue<E> {
    fn default() -> Self {
        Self::new()
    }
}

/// Scheduling in the past is a logic error of the caller.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("event scheduled at {at} is before the current time {now}")]
pub struct ScheduleInPast {
    /// When it was asked for.
    pub at: SimTime,
    /// The queue's present.
    pub now: SimTime,
}

impl<E> EventQueue<E> {
    /// An empty queue at time zero.
    pub fn new() -> Self {
        EventQueue { heap: BinaryHeap::new(), next_seq: 0, cancelled: HashSet::new(), now: SimTime::ZERO }
    }

    /// An empty queue with room for `n` events.
    pub fn with_capacity(n: usize) -> Self {
        EventQueue { heap: BinaryHeap::with_capacity(n), ..Self::new() }
    }

    /// Time of the last event popped (the simulation clock).
    pub fn now(&self) -> SimTime {
        self.now
    }

    /// Schedule `event` at `time`, which must not be before `now()`.
    pub fn schedule(&mut self, time: SimTime, event: E) -> Result<EventId, ScheduleInPast> {
        if time < self.now {
            return Err(ScheduleInPast { at: time, now: self.now });
        }
        let seq = self.next_seq;
        self.next_seq += 1;
        self.heap.push(Entry { time, seq, event });
        Ok(EventId(seq))
    }

    /// Cancel a scheduled event. Returns false if it already ran or was never scheduled here
    /// (or was already cancelled). O(n) in the queue length, to tell a pending event from
    /// one that already ran; `schedule` and `pop` stay O(log n).
    pub fn cancel(&mut self, id: EventId) -> bool {
        if id.0 >= self.next_seq || !self.heap.iter().any(|e| e.seq == id.0) {
            return false;
        }
        self.cancelled.insert(id.0)
    }

    /// Remove and return the earliest live event, advancing `now()`.
    pub fn pop(&mut self) -> Option<(SimTime, E)> {
        while let Some(entry) = self.heap.pop() {
            if !self.cancelled.is_empty() && self.cancelled.remove(&entry.seq) {
                continue;
            }
            self.now = entry.time;
            return Some((entry.time, entry.event));
        }
        None
    }

    /// Time of the earliest live event without removing it.
    pub fn peek_time(&mut self) -> Option<SimTime> {
        while let Some(top) = self.heap.peek() {
            if self.cancelled.contains(&top.seq) {
                let seq = top.seq;
                self.heap.pop();
                self.cancelled.remove(&seq);
                continue;
            }
            return Some(top.time);
        }
        None
    }

    /// Number of entries held, cancelled ones that have not reached the top included.
    pub fn len(&self) -> usize {
        self.heap.len()
    }

    /// No event pending.
    pub fn is_empty(&self) -> bool {
        self.heap.len() == self.cancelled.len()
    }

    /// Pop and hand every event before `end` (exclusive) to `handle`, which may schedule
    /// more. Events at or after `end` stay queued. Returns the number of events run.
    pub fn run_until(&mut self, end: SimTime, mut handle: impl FnMut(&mut Self, SimTime, E)) -> u64 {
        let mut count = 0;
        while let Some(t) = self.peek_time() {
            if t >= end {
                break;
            }
            let Some((t, e)) = self.pop() else { break };
            handle(self, t, e);
            count += 1;
        }
        count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(ps: i64) -> SimTime {
        SimTime::from_ps(ps)
    }

    #[test]
    fn simultaneous_events_run_in_insertion_order() {
        let mut q = EventQueue::new();
        for label in ["a", "b", "c", "d"] {
            q.schedule(t(5), label).unwrap();
        }
        q.schedule(t(1), "first").unwrap();
        q.schedule(t(5), "e").unwrap();
        let order: Vec<_> = std::iter::from_fn(|| q.pop().map(|(_, e)| e)).collect();
        assert_eq!(order, ["first", "a", "b", "c", "d", "e"]);
    }

    #[test]
    fn cancelled_event_never_runs() {
        let mut q = EventQueue::new();
        let a = q.schedule(t(1), 'a').unwrap();
        q.schedule(t(2), 'b').unwrap();
        assert!(q.cancel(a));
        assert!(!q.cancel(a), "second cancel reports nothing to cancel");
        assert_eq!(q.pop(), Some((t(2), 'b')));
        assert_eq!(q.pop(), None);
        assert!(!q.cancel(EventId(99)));
    }

    #[test]
    fn cancel_after_run_is_refused() {
        let mut q = EventQueue::new();
        let a = q.schedule(t(1), 'a').unwrap();
        assert_eq!(q.pop(), Some((t(1), 'a')));
        assert!(!q.cancel(a));
        assert!(q.is_empty());
    }

    #[test]
    fn scheduling_in_the_past_is_an_error() {
        let mut q = EventQueue::new();
        q.schedule(t(10), ()).unwrap();
        q.pop();
        assert_eq!(q.schedule(t(9), ()), Err(ScheduleInPast { at: t(9), now: t(10) }));
        assert!(q.schedule(t(10), ()).is_ok(), "now itself is allowed");
    }

    #[test]
    fn run_until_stops_before_end_and_handles_rescheduling() {
        let mut q = EventQueue::new();
        q.schedule(t(0), 0u32).unwrap();
        let mut seen = Vec::new();
        let n = q.run_until(t(100), |q, now, k| {
            seen.push((now.as_ps(), k));
            q.schedule(t(now.as_ps() + 30), k + 1).unwrap();
        });
        assert_eq!(n, 4);
        assert_eq!(seen, [(0, 0), (30, 1), (60, 2), (90, 3)]);
        assert_eq!(q.peek_time(), Some(t(120)));
    }
}
