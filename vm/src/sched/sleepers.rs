//! The behaviours asleep until a tick (`wait`, an async call's `within`),
//! taken earliest tick first, then lowest behaviour index.
//!
//! A hashed timer wheel: a sleep due within [`SLOTS`] ticks of the wheel's
//! position is linked into the list of its tick's slot, in constant time;
//! one due later waits in a binary heap (`far`) until the wheel comes
//! near. A tick's sleepers are sorted by index when the tick is taken
//! (linear when they went to sleep in index order, as a crowd that runs
//! in join order does), so a behaviour-tick costs the same with 10,000 or
//! 60,000 sleepers, where a heap of them all cost a level per doubling.
//!
//! The lists are links by behaviour index (a behaviour sleeps on one tick
//! at a time), so the wheel's memory is fixed when the VM is made: two
//! words per slot and two per behaviour, nothing allocated after. The
//! heap may hold stale entries (woken early, or asleep again until
//! another tick), skipped when taken: a behaviour's `until` is the truth.
#[allow(unused_imports)]
use crate::prelude::*;

use super::ids::BehId;
use alloc::collections::BinaryHeap;
use core::cmp::Reverse;

/// Ticks the wheel spans: a power of two, a multiple of 64.
const SLOTS: usize = 256;

/// No behaviour: the end of a list.
const END: u32 = u32::MAX;

#[derive(Clone)]
pub struct Sleepers {
    /// Slot `t % SLOTS`: the first and last behaviour of the list due at
    /// tick `t`, for `t` from `cur` to `cur + SLOTS - 1`.
    head: [u32; SLOTS],
    tail: [u32; SLOTS],
    /// Per behaviour, its neighbours in its slot's list.
    next_in: Vec<u32>,
    prev_in: Vec<u32>,
    /// Per behaviour, whether it is in a slot's list.
    linked: Vec<bool>,
    /// Bit `s` set while slot `s`'s list is not empty.
    occupied: [u64; SLOTS / 64],
    /// `(tick, behaviour)` not in the wheel: due past its span when they
    /// went to sleep, or at a tick already taken; earliest first,
    /// possibly stale.
    far: BinaryHeap<Reverse<(u64, BehId)>>,
    /// Every tick before it has been taken; it moves only when one is.
    cur: u64,
    /// The tick being taken and its behaviours, sorted, from `due_at` on.
    due_tick: u64,
    due: Vec<BehId>,
    due_at: usize,
    /// The tick each behaviour sleeps until: the truth.
    until: Vec<Option<u64>>,
    count: usize,
    /// The first tick a live sleeper is due (`u64::MAX` for none), exact
    /// between calls.
    next: u64,
}

impl Sleepers {
    pub fn new(behaviours: usize) -> Sleepers {
        Sleepers {
            head: [END; SLOTS],
            tail: [END; SLOTS],
            next_in: vec![END; behaviours],
            prev_in: vec![END; behaviours],
            linked: vec![false; behaviours],
            occupied: [0; SLOTS / 64],
            far: BinaryHeap::new(),
            cur: 0,
            due_tick: 0,
            due: Vec::new(),
            due_at: 0,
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
        if self.until[b.ix()] != Some(t) {
            return;
        }
        self.until[b.ix()] = None;
        self.count -= 1;
        if self.linked[b.ix()] {
            self.unlink(b, t);
        } else if self.far.len() > 2 * self.count + 64 {
            // Woken early from the heap: its entry stays, stale; when the
            // stale ones outnumber the sleepers, they go.
            let until = &self.until;
            self.far.retain(|&Reverse((t, b))| until[b.ix()] == Some(t));
        }
        if t == self.next {
            self.settle();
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
        // `next` is exact between calls, so the first tick to take is it;
        // after a tick of stale entries only, it is looked for again.
        let mut exact = true;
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
            let t = if exact { self.next } else { self.first_tick() };
            exact = false;
            if t > tick {
                self.settle();
                return None;
            }
            self.take(t);
        }
    }

    /// Whether tick `t` has a slot in the wheel now.
    fn spans(&self, t: u64) -> bool {
        t >= self.cur && t - self.cur < SLOTS as u64
    }

    /// Links `b`, due at `t`, at the end of its slot's list, or files it
    /// in the heap.
    fn place(&mut self, b: BehId, t: u64) {
        if !self.spans(t) {
            self.far.push(Reverse((t, b)));
            return;
        }
        let s = t as usize % SLOTS;
        let last = self.tail[s];
        self.prev_in[b.ix()] = last;
        self.next_in[b.ix()] = END;
        match last {
            END => {
                self.head[s] = b.0;
                self.occupied[s / 64] |= 1 << (s % 64);
            }
            l => self.next_in[l as usize] = b.0,
        }
        self.tail[s] = b.0;
        self.linked[b.ix()] = true;
    }

    /// Takes `b` out of the list of tick `t`'s slot.
    fn unlink(&mut self, b: BehId, t: u64) {
        let s = t as usize % SLOTS;
        let (p, n) = (self.prev_in[b.ix()], self.next_in[b.ix()]);
        match p {
            END => self.head[s] = n,
            p => self.next_in[p as usize] = n,
        }
        match n {
            END => self.tail[s] = p,
            n => self.prev_in[n as usize] = p,
        }
        if self.head[s] == END {
            self.occupied[s / 64] &= !(1 << (s % 64));
        }
        self.linked[b.ix()] = false;
    }

    /// The tick of the first occupied slot from `cur`'s, if any.
    fn first_slotted(&self) -> Option<u64> {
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
                let s = w * 64 + bits.trailing_zeros() as usize;
                return Some(self.cur + ((s + SLOTS - from) % SLOTS) as u64);
            }
        }
        None
    }

    /// The earliest tick with a sleeper in the wheel or an entry, live
    /// or stale, in the heap.
    fn first_tick(&self) -> u64 {
        let far = self.far.peek().map_or(u64::MAX, |e| e.0 .0);
        self.first_slotted().map_or(far, |t| t.min(far))
    }

    /// Makes tick `t` (the earliest with entries) the one being taken:
    /// its behaviours from the wheel and the heap, sorted. The wheel moves
    /// past it and the heap's entries it now spans move into it.
    fn take(&mut self, t: u64) {
        self.due.clear();
        self.due_at = 0;
        self.due_tick = t;
        if self.spans(t) {
            let s = t as usize % SLOTS;
            let mut b = self.head[s];
            while b != END {
                debug_assert!(
                    self.due.len() < self.until.len(),
                    "a slot's list has a loop"
                );
                self.due.push(BehId(b));
                self.linked[b as usize] = false;
                b = self.next_in[b as usize];
            }
            self.head[s] = END;
            self.tail[s] = END;
            self.occupied[s / 64] &= !(1 << (s % 64));
        }
        while let Some(&Reverse((ft, b))) = self.far.peek() {
            if ft != t {
                break;
            }
            self.far.pop();
            self.due.push(b);
        }
        // Mostly in order already (one sleeper, or a crowd that slept in
        // index order): checked in one pass, sorted only when it is not.
        if !self.due.is_sorted() {
            self.due.sort_unstable();
        }
        self.cur = self.cur.max(t + 1);
        // (An entry due before `cur` stays in the heap, in front.)
        while let Some(&Reverse((ft, b))) = self.far.peek() {
            if !self.spans(ft) {
                break;
            }
            self.far.pop();
            if self.until[b.ix()] == Some(ft) && !self.linked[b.ix()] {
                self.place(b, ft);
            }
        }
    }

    /// Works out `next` again, dropping the stale entries in front of the
    /// heap (the wheel holds none).
    fn settle(&mut self) {
        // None asleep: whatever the heap still holds is stale.
        if self.count == 0 {
            self.far.clear();
            self.next = u64::MAX;
            return;
        }
        if self.due[self.due_at..]
            .iter()
            .any(|b| self.until[b.ix()] == Some(self.due_tick))
        {
            self.next = self.due_tick;
            return;
        }
        while let Some(&Reverse((t, b))) = self.far.peek() {
            if self.until[b.ix()] == Some(t) {
                break;
            }
            self.far.pop();
        }
        self.next = self.first_tick();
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
    fn a_sleep_woken_and_made_again_in_the_heap_comes_back_once() {
        let mut w = Sleepers::new(3);
        // Behaviour 1 due first, in the heap; then two entries in the
        // heap for behaviour 0 at tick 400, the first stale by the truth
        // but matching it again.
        w.sleep(BehId(1), 300);
        w.sleep(BehId(0), 400);
        w.unsleep(BehId(0), 400);
        w.sleep(BehId(0), 400);
        assert_eq!(w.pop_due(300), Some(BehId(1)));
        assert_eq!(w.pop_due(300), None);
        // The wheel now spans 400: the entries came into it, once.
        w.sleep(BehId(2), 401);
        let got: Vec<u32> = core::iter::from_fn(|| w.pop_due(401))
            .map(|b| b.0)
            .take(5)
            .collect();
        assert_eq!(got, [0, 2]);
        assert_eq!((w.len(), w.next_wake()), (0, u64::MAX));
    }

    #[test]
    fn stale_heap_entries_do_not_pile_up() {
        // A deadline far ahead, met early, again and again (an async call
        // `within` a long time that always completes).
        let mut w = Sleepers::new(2);
        w.sleep(BehId(1), 300);
        for i in 0..10_000 {
            w.sleep(BehId(0), 500_000 + i);
            w.unsleep(BehId(0), 500_000 + i);
        }
        assert!(w.far.len() <= 2 * w.len() + 65, "{} entries", w.far.len());
        assert_eq!(w.next_wake(), 300);
        assert_eq!(w.pop_due(1_000_000), Some(BehId(1)));
        assert_eq!(w.pop_due(1_000_000), None);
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
