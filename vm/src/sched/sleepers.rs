//! The behaviours asleep until a tick (`wait`, an async call's `within`),
//! taken earliest tick first, then lowest behaviour index.
//!
//! A hashed timer wheel: a sleep due within [`SLOTS`] ticks of the wheel's
//! position goes in the slot of its tick, in constant time; one due later
//! goes in a binary heap (`far`) until the wheel comes near. A tick's
//! sleepers are sorted by index when the tick is taken (linear when they
//! went to sleep in index order, as a crowd that runs in join order
//! does), so a behaviour-tick costs the same with 10 or 60,000 sleepers,
//! where a heap of them all cost a level per doubling.
//!
//! A behaviour's slot in `until` is the truth; entries in the wheel and
//! the heap may be stale (woken early, or asleep again until another
//! tick) and are skipped when taken. Nothing allocates once the buffers
//! have grown to the run's size.
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::BehId;
use alloc::collections::BinaryHeap;
use core::cmp::Reverse;

/// Ticks the wheel spans: a power of two, a multiple of 64.
const SLOTS: usize = 256;

pub struct Sleepers {
    /// Slot `t % SLOTS`: the entries due at tick `t`, for `t` from `cur`
    /// to `cur + SLOTS - 1`; each slot holds one tick's entries.
    wheel: Vec<Vec<BehId>>,
    /// Bit `s` set while slot `s` is not empty.
    occupied: [u64; SLOTS / 64],
    /// `(tick, behaviour)` due at `cur + SLOTS` or later when they went
    /// to sleep, earliest first.
    far: BinaryHeap<Reverse<(u64, BehId)>>,
    /// Every tick before it has been taken.
    cur: u64,
    /// The tick being taken and its entries, sorted, from `due_at` on.
    due_tick: u64,
    due: Vec<BehId>,
    due_at: usize,
    /// Emptied buffers, for a slot to fill: a taken slot's buffer becomes
    /// `due` and the last `due` comes here, so that a crowd that sleeps a
    /// tick at a time passes two buffers round instead of growing one in
    /// every slot.
    spare: Vec<Vec<BehId>>,
    /// The most entries a slot has held: a spare buffer is made this wide
    /// before it takes a slot, so that buffers do not grow by turns.
    widest: usize,
    /// The tick each behaviour sleeps until: the truth.
    until: Vec<Option<u64>>,
    count: usize,
    /// The first tick a live entry is due (`u64::MAX` for none), exact
    /// between calls.
    next: u64,
}

impl Sleepers {
    pub fn new(behaviours: usize) -> Sleepers {
        Sleepers {
            wheel: (0..SLOTS).map(|_| Vec::new()).collect(),
            occupied: [0; SLOTS / 64],
            far: BinaryHeap::new(),
            cur: 0,
            due_tick: 0,
            due: Vec::new(),
            due_at: 0,
            spare: Vec::new(),
            widest: 0,
            until: vec![None; behaviours],
            count: 0,
            next: u64::MAX,
        }
    }

    /// Puts `b` to sleep until tick `t`; one due at a tick already taken
    /// (a resumed `wait` with nothing left) is taken with the next.
    pub fn sleep(&mut self, b: BehId, t: u64) {
        let slot = &mut self.until[b.ix()];
        debug_assert!(slot.is_none(), "a behaviour sleeps on one tick at a time");
        if slot.is_none() {
            self.count += 1;
        }
        *slot = Some(t);
        self.place(b, t);
        self.next = self.next.min(t);
    }

    /// Wakes `b` early if it sleeps until `t`.
    pub fn unsleep(&mut self, b: BehId, t: u64) {
        let slot = &mut self.until[b.ix()];
        if *slot == Some(t) {
            *slot = None;
            self.count -= 1;
            if t == self.next {
                self.settle();
            }
        }
    }

    pub fn is_sleeping(&self, b: BehId, t: u64) -> bool {
        self.until[b.ix()] == Some(t)
    }

    pub fn len(&self) -> usize {
        self.count
    }

    /// The tick the first sleeper wakes (`u64::MAX` when none sleeps).
    #[inline]
    pub fn next_wake(&self) -> u64 {
        self.next
    }

    /// Takes the next sleeper due at or before `tick`, earliest tick
    /// first, then lowest behaviour index.
    #[inline]
    pub fn pop_due(&mut self, tick: u64) -> Option<BehId> {
        if self.next > tick {
            return None;
        }
        self.pop_due_now(tick)
    }

    /// [`Sleepers::pop_due`] when something is due: out of line.
    fn pop_due_now(&mut self, tick: u64) -> Option<BehId> {
        loop {
            while let Some(&b) = self.due.get(self.due_at) {
                self.due_at += 1;
                if self.until[b.ix()] == Some(self.due_tick) {
                    self.until[b.ix()] = None;
                    self.count -= 1;
                    if self.due_at == self.due.len() {
                        self.settle();
                    }
                    return Some(b);
                }
            }
            let t = self.first_tick();
            if t > tick {
                self.settle();
                return None;
            }
            self.take(t);
        }
    }

    /// Files `b`, due at `t`, in the wheel or the heap.
    fn place(&mut self, b: BehId, t: u64) {
        if self.spans(t) {
            let s = t as usize % SLOTS;
            let slot = &mut self.wheel[s];
            if slot.capacity() == 0 {
                if let Some(mut buf) = self.spare.pop() {
                    buf.reserve(self.widest);
                    *slot = buf;
                }
            }
            slot.push(b);
            self.occupied[s / 64] |= 1 << (s % 64);
        } else {
            self.far.push(Reverse((t, b)));
        }
    }

    /// Whether tick `t` has a slot in the wheel now.
    fn spans(&self, t: u64) -> bool {
        t >= self.cur && t - self.cur < SLOTS as u64
    }

    /// The earliest tick with an entry, live or stale, not yet taken.
    fn first_tick(&self) -> u64 {
        let far = self.far.peek().map_or(u64::MAX, |e| e.0 .0);
        match self.first_slot() {
            // Slot `s` holds tick `cur + (s - cur) mod SLOTS`.
            Some(s) => {
                let ahead = (s + SLOTS - self.cur as usize % SLOTS) % SLOTS;
                far.min(self.cur + ahead as u64)
            }
            None => far,
        }
    }

    /// The first occupied slot from `cur`'s, in tick order.
    fn first_slot(&self) -> Option<usize> {
        let from = self.cur as usize % SLOTS;
        let words = SLOTS / 64;
        // The word of `from` without the bits before it, the other words,
        // then that word's bits before it.
        for i in 0..=words {
            let w = (from / 64 + i) % words;
            let mut bits = self.occupied[w];
            if i == 0 {
                bits &= !0u64 << (from % 64);
            } else if i == words {
                bits &= !(!0u64 << (from % 64));
            }
            if bits != 0 {
                return Some(w * 64 + bits.trailing_zeros() as usize);
            }
        }
        None
    }

    /// Makes tick `t` (the earliest with entries) the one being taken:
    /// its entries from the wheel and the heap, sorted. The wheel moves
    /// past it and the heap's entries it now spans move into it.
    fn take(&mut self, t: u64) {
        self.due_at = 0;
        self.due_tick = t;
        if self.spans(t) {
            let s = t as usize % SLOTS;
            let taken = core::mem::take(&mut self.wheel[s]);
            self.widest = self.widest.max(taken.len());
            let mut used = core::mem::replace(&mut self.due, taken);
            used.clear();
            self.spare.push(used);
            self.occupied[s / 64] &= !(1 << (s % 64));
        } else {
            self.due.clear();
        }
        while let Some(&Reverse((ft, b))) = self.far.peek() {
            if ft != t {
                break;
            }
            self.far.pop();
            self.due.push(b);
        }
        self.due.sort_unstable();
        self.cur = self.cur.max(t + 1);
        // (An overdue entry, before `cur`, stays in the heap, in front.)
        while let Some(&Reverse((ft, b))) = self.far.peek() {
            if !self.spans(ft) {
                break;
            }
            self.far.pop();
            if self.until[b.ix()] == Some(ft) {
                self.place(b, ft);
            }
        }
    }

    /// Works out `next` again, dropping the stale entries in front of it.
    fn settle(&mut self) {
        if self.due[self.due_at..]
            .iter()
            .any(|b| self.until[b.ix()] == Some(self.due_tick))
        {
            self.next = self.due_tick;
            return;
        }
        loop {
            while let Some(&Reverse((t, b))) = self.far.peek() {
                if self.until[b.ix()] == Some(t) {
                    break;
                }
                self.far.pop();
            }
            let Some(s) = self.first_slot() else {
                self.next = self.far.peek().map_or(u64::MAX, |e| e.0 .0);
                return;
            };
            let t = self.cur + ((s + SLOTS - self.cur as usize % SLOTS) % SLOTS) as u64;
            let slot = &mut self.wheel[s];
            while let Some(&b) = slot.last() {
                if self.until[b.ix()] == Some(t) {
                    break;
                }
                slot.pop();
            }
            if slot.is_empty() {
                self.occupied[s / 64] &= !(1 << (s % 64));
                continue;
            }
            self.next = self.far.peek().map_or(t, |e| e.0 .0.min(t));
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::collections::BTreeSet;
    use proptest::prelude::*;

    /// What the wheel must do, stated plainly: the set of live sleeps.
    #[derive(Default)]
    struct Model {
        asleep: BTreeSet<(u64, u32)>,
    }

    #[derive(Clone, Debug)]
    enum Step {
        /// Sleep behaviour `b` (if awake) for `d` ticks from now; with
        /// `d` 0, until a tick already taken.
        Sleep(u32, u64),
        /// Wake `b` early (if asleep).
        Unsleep(u32),
        /// Go `n` ticks on and take what is due.
        Advance(u64),
    }

    fn step() -> impl Strategy<Value = Step> {
        prop_oneof![
            4 => (0..12u32, prop_oneof![0..4u64, 1..600u64, 250..270u64]).prop_map(|(b, d)| Step::Sleep(b, d)),
            1 => (0..12u32).prop_map(Step::Unsleep),
            3 => prop_oneof![1..3u64, 1..1000u64].prop_map(Step::Advance),
        ]
    }

    proptest! {
        /// Against the model: the same behaviours taken, in the same order,
        /// the same next wake after every step, the same count.
        #[test]
        fn takes_what_a_sorted_set_would(steps in proptest::collection::vec(step(), 1..200)) {
            let mut w = Sleepers::new(12);
            let mut m = Model::default();
            let mut now = 0u64;
            for s in steps {
                match s {
                    Step::Sleep(b, d) => {
                        if !m.asleep.iter().any(|&(_, x)| x == b) {
                            w.sleep(BehId(b), now + d);
                            m.asleep.insert((now + d, b));
                        }
                    }
                    Step::Unsleep(b) => {
                        if let Some(&(t, _)) = m.asleep.iter().find(|&&(_, x)| x == b) {
                            w.unsleep(BehId(b), t);
                            m.asleep.remove(&(t, b));
                        }
                    }
                    Step::Advance(n) => {
                        now += n;
                        let mut got = Vec::new();
                        while let Some(b) = w.pop_due(now) {
                            got.push(b.0);
                        }
                        let mut want = Vec::new();
                        while let Some(&(t, b)) = m.asleep.first() {
                            if t > now {
                                break;
                            }
                            m.asleep.pop_first();
                            want.push(b);
                        }
                        prop_assert_eq!(got, want);
                    }
                }
                prop_assert_eq!(w.next_wake(), m.asleep.first().map_or(u64::MAX, |e| e.0));
                prop_assert_eq!(w.len(), m.asleep.len());
                for &(t, b) in &m.asleep {
                    prop_assert!(w.is_sleeping(BehId(b), t));
                }
            }
        }
    }

    #[test]
    fn a_tick_is_taken_in_index_order_whatever_the_order_of_sleeping() {
        let mut w = Sleepers::new(5);
        for b in [3, 0, 4, 1] {
            w.sleep(BehId(b), 7);
        }
        w.sleep(BehId(2), 6);
        let got: Vec<u32> = core::iter::from_fn(|| w.pop_due(7)).map(|b| b.0).collect();
        assert_eq!(got, [2, 0, 1, 3, 4]);
        assert_eq!(w.next_wake(), u64::MAX);
    }

    #[test]
    fn a_sleep_until_a_tick_already_taken_is_taken_with_the_next() {
        let mut w = Sleepers::new(2);
        w.sleep(BehId(1), 5);
        assert_eq!(w.pop_due(5), Some(BehId(1)));
        assert_eq!(w.pop_due(5), None);
        // A resumed `wait` with nothing left sleeps until this tick.
        w.sleep(BehId(0), 5);
        w.sleep(BehId(1), 6);
        assert_eq!(w.next_wake(), 5);
        assert_eq!(w.pop_due(6), Some(BehId(0)));
        assert_eq!(w.pop_due(6), Some(BehId(1)));
        assert_eq!(w.pop_due(6 + SLOTS as u64), None);
    }

    #[test]
    fn a_sleep_past_the_wheel_comes_back_in_order() {
        let mut w = Sleepers::new(3);
        w.sleep(BehId(2), 1_000);
        w.sleep(BehId(1), 1_000);
        w.sleep(BehId(0), 10);
        assert_eq!(w.next_wake(), 10);
        assert_eq!(w.pop_due(999), Some(BehId(0)));
        assert_eq!(w.pop_due(999), None);
        assert_eq!(w.next_wake(), 1_000);
        // Now within the wheel's span: a new sleep on the same tick joins
        // the two that waited in the heap.
        w.sleep(BehId(0), 1_000);
        let got: Vec<u32> = core::iter::from_fn(|| w.pop_due(1_000))
            .map(|b| b.0)
            .collect();
        assert_eq!(got, [0, 1, 2]);
    }
}
