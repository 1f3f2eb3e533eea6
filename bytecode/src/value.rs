//! Runtime values.
//!
//! RPL is statically typed, so a value needs no type tag for the program's
//! sake; the tag is there so that the VM stays memory-safe even if a module
//! lies about its types, turning a confusion into a fault. Booleans are the
//! integers 0 and 1; durations are integer microseconds.
#[allow(unused_imports)]
use crate::prelude::*;

use alloc::sync::Arc;
use core::fmt;
use core::sync::atomic::{AtomicUsize, Ordering};

use crate::types::TypeDef;

/// A value in a register, a global, a constant or an event argument.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `int`, `bool` (0 or 1) and `duration` (microseconds).
    Int(i64),
    /// `float`.
    Float(f64),
    /// `string`.
    Str(Str),
    /// A record or a bounded list.
    Agg(Agg),
}

/// A record's fields or a list's elements, shared until written: copying a
/// value is a reference count, and a write copies the items first only if
/// another value still shares them (copy on write), so records and lists
/// behave as values. Aggregates a program makes are charged to its meter at
/// [`REGISTER_BYTES`] per slot of capacity, plus one slot, for as long as
/// they live.
#[derive(Clone)]
pub struct Agg(Arc<AggObj>);

struct AggObj {
    items: Vec<Value>,
    cap: u16,
    meter: Option<Arc<Counts>>,
}

impl AggObj {
    fn charge(cap: u16) -> usize {
        (cap as usize + 1) * REGISTER_BYTES
    }
}

impl Drop for AggObj {
    fn drop(&mut self) {
        if let Some(m) = &self.meter {
            m.total
                .fetch_sub(AggObj::charge(self.cap), Ordering::Relaxed);
        }
    }
}

impl Agg {
    /// An aggregate no meter counts: constants and values from the host.
    /// `items.len()` must not pass `cap`; the items are kept as given.
    pub fn unmetered(items: Vec<Value>, cap: u16) -> Agg {
        Agg(Arc::new(AggObj {
            items,
            cap,
            meter: None,
        }))
    }

    /// The fields or elements.
    pub fn items(&self) -> &[Value] {
        &self.0.items
    }

    /// The capacity: a record's field count, a list's static bound.
    pub fn cap(&self) -> u16 {
        self.0.cap
    }

    /// The items to write, copied first (and charged to `meter`) if another
    /// value shares them; `None` if the copy would pass the memory limit.
    pub fn make_mut(&mut self, meter: &StrMeter) -> Option<&mut Vec<Value>> {
        // No `Weak` to an aggregate is ever made, so one owner is unique:
        // the count is a load, where `get_mut` is two atomic writes, and
        // this way `get_mut` runs once.
        if Arc::strong_count(&self.0) > 1 {
            let copy = meter.make_agg(self.0.items.clone(), self.0.cap)?;
            *self = copy;
        }
        Arc::get_mut(&mut self.0).map(|o| &mut o.items)
    }
}

impl PartialEq for Agg {
    fn eq(&self, other: &Agg) -> bool {
        Arc::ptr_eq(&self.0, &other.0) || self.items() == other.items()
    }
}

impl Agg {
    /// What a write to this aggregate costs in fuel before it can be done
    /// (`crate::work`): its items, if another value shares them and they
    /// must be copied first; nothing if it is this value's alone.
    pub fn copy_cost(&self) -> u64 {
        if Arc::strong_count(&self.0) > 1 {
            self.0.items.len() as u64
        } else {
            0
        }
    }
}

/// Why a charged operation stopped short (`crate::work`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Short {
    /// It needed more fuel than it was given.
    Work,
    /// The text would pass the bytes it was given.
    Bytes,
}

/// `a == b`, item by item, charged one unit of `work` per pair of values
/// visited (a pair sharing one allocation is one visit, and equal at
/// once); `None`, with `work` spent, if it ran out first. Floats compare
/// as IEEE (`NaN` is unequal to itself).
pub fn eq_within(a: &Value, b: &Value, work: &mut u64) -> Option<bool> {
    *work = work.checked_sub(1)?;
    Some(match (a, b) {
        (Value::Int(x), Value::Int(y)) => x == y,
        (Value::Float(x), Value::Float(y)) => x == y,
        (Value::Str(x), Value::Str(y)) => x.as_str() == y.as_str(),
        (Value::Agg(x), Value::Agg(y)) => {
            if Arc::ptr_eq(&x.0, &y.0) {
                return Some(true);
            }
            if x.items().len() != y.items().len() {
                return Some(false);
            }
            for (p, q) in x.items().iter().zip(y.items()) {
                if !eq_within(p, q, work)? {
                    return Some(false);
                }
            }
            true
        }
        _ => false,
    })
}

impl fmt::Debug for Agg {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.items()).finish()
    }
}

/// An immutable string, shared by reference count. Strings made while a
/// program runs are charged to a [`StrMeter`] for as long as they live, so
/// a VM's string memory has a hard limit.
#[derive(Clone)]
pub struct Str(Arc<StrObj>);

struct StrObj {
    text: Box<str>,
    meter: Option<Arc<Counts>>,
}

impl Drop for StrObj {
    fn drop(&mut self) {
        if let Some(m) = &self.meter {
            m.strings.fetch_sub(self.text.len(), Ordering::Relaxed);
            m.total.fetch_sub(self.text.len(), Ordering::Relaxed);
        }
    }
}

/// What a meter has counted: live string bytes, and all charged bytes
/// (strings and registers).
#[derive(Debug, Default)]
struct Counts {
    strings: AtomicUsize,
    total: AtomicUsize,
}

/// The one meter of a VM's memory: the bytes of live strings it made and
/// the register slots its threads hold (charged at [`REGISTER_BYTES`] each,
/// on every platform, so that a limit trips at the same point everywhere).
/// Strings have their own limit inside the whole.
#[derive(Clone, Debug)]
pub struct StrMeter {
    counts: Arc<Counts>,
    limit: usize,
    memory_limit: usize,
}

/// What one register slot is charged, whatever `size_of::<Value>()` is on
/// the platform.
pub const REGISTER_BYTES: usize = 16;

impl StrMeter {
    /// A meter whose strings stay within `limit` bytes and whose whole
    /// charge stays within the same.
    pub fn new(limit: usize) -> StrMeter {
        StrMeter::with_memory(limit, limit)
    }

    /// A meter with a string limit and a limit on everything it charges.
    pub fn with_memory(string_limit: usize, memory_limit: usize) -> StrMeter {
        StrMeter {
            counts: Arc::default(),
            limit: string_limit,
            memory_limit,
        }
    }

    /// Bytes of live strings.
    pub fn used(&self) -> usize {
        self.counts.strings.load(Ordering::Relaxed)
    }

    /// Bytes charged in all: strings and registers.
    pub fn total(&self) -> usize {
        self.counts.total.load(Ordering::Relaxed)
    }

    /// The string limit.
    pub fn limit(&self) -> usize {
        self.limit
    }

    /// The limit on everything charged.
    pub fn memory_limit(&self) -> usize {
        self.memory_limit
    }

    /// Bytes a new string may still take under both limits.
    pub fn room(&self) -> usize {
        let strings = self.limit.saturating_sub(self.used());
        strings.min(self.memory_limit.saturating_sub(self.total()))
    }

    /// A new string charged to this meter, or `None` if it would pass a
    /// limit.
    pub fn make(&self, text: impl Into<Box<str>>) -> Option<Str> {
        let text = text.into();
        if text.len() > self.room() {
            return None;
        }
        self.counts.strings.fetch_add(text.len(), Ordering::Relaxed);
        self.counts.total.fetch_add(text.len(), Ordering::Relaxed);
        Some(Str(Arc::new(StrObj {
            text,
            meter: Some(self.counts.clone()),
        })))
    }

    /// A new aggregate of `items` with room for `cap`, charged to this
    /// meter, or `None` if it would pass the memory limit.
    pub fn make_agg(&self, mut items: Vec<Value>, cap: u16) -> Option<Agg> {
        if !self.charge(AggObj::charge(cap)) {
            return None;
        }
        items.reserve_exact((cap as usize).saturating_sub(items.len()));
        Some(Agg(Arc::new(AggObj {
            items,
            cap,
            meter: Some(self.counts.clone()),
        })))
    }

    /// Charges `bytes` that are not strings (registers), or refuses if the
    /// memory limit would be passed.
    pub fn charge(&self, bytes: usize) -> bool {
        match self.total().checked_add(bytes) {
            Some(t) if t <= self.memory_limit => {
                self.counts.total.fetch_add(bytes, Ordering::Relaxed);
                true
            }
            _ => false,
        }
    }

    /// Gives back bytes taken with [`StrMeter::charge`].
    pub fn release(&self, bytes: usize) {
        self.counts.total.fetch_sub(bytes, Ordering::Relaxed);
    }
}

/// Bytes one owner (a thread's registers) has charged to a meter; given
/// back when it shrinks, moves to another meter or is dropped. A clone
/// charges nothing until it is set.
#[derive(Debug, Default)]
pub struct Charge {
    counts: Option<Arc<Counts>>,
    bytes: usize,
}

impl Charge {
    /// Brings the charge to `bytes` on `meter`, or says no (and keeps the
    /// old charge) if the meter's limit would be passed.
    #[inline]
    pub fn set(&mut self, meter: &StrMeter, bytes: usize) -> bool {
        // The common case, a thread that runs again at the size it had:
        // no atomic operation on the shared count.
        if bytes == self.bytes
            && self
                .counts
                .as_ref()
                .is_some_and(|c| Arc::ptr_eq(c, &meter.counts))
        {
            return true;
        }
        self.change(meter, bytes)
    }

    fn change(&mut self, meter: &StrMeter, bytes: usize) -> bool {
        if !self
            .counts
            .as_ref()
            .is_some_and(|c| Arc::ptr_eq(c, &meter.counts))
        {
            self.release();
            self.counts = Some(meter.counts.clone());
        }
        if bytes > self.bytes {
            if !meter.charge(bytes - self.bytes) {
                return false;
            }
        } else {
            meter.release(self.bytes - bytes);
        }
        self.bytes = bytes;
        true
    }

    /// What is charged now.
    pub fn bytes(&self) -> usize {
        self.bytes
    }

    fn release(&mut self) {
        if let Some(c) = &self.counts {
            c.total.fetch_sub(self.bytes, Ordering::Relaxed);
        }
        self.bytes = 0;
    }
}

impl Drop for Charge {
    fn drop(&mut self) {
        self.release();
    }
}

impl Clone for Charge {
    fn clone(&self) -> Charge {
        Charge::default()
    }
}

impl Str {
    /// A string not charged to any meter: constants and host inputs,
    /// whose size the loader or the host bounds.
    pub fn unmetered(text: impl Into<Box<str>>) -> Str {
        Str(Arc::new(StrObj {
            text: text.into(),
            meter: None,
        }))
    }

    /// Its text.
    pub fn as_str(&self) -> &str {
        &self.0.text
    }
}

impl PartialEq for Str {
    fn eq(&self, other: &Str) -> bool {
        // A clone is the same text without reading it (a host that writes
        // one `Str` each tick).
        Arc::ptr_eq(&self.0, &other.0) || self.as_str() == other.as_str()
    }
}

impl fmt::Debug for Str {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl From<&str> for Value {
    fn from(s: &str) -> Value {
        Value::Str(Str::unmetered(s))
    }
}

impl Value {
    /// `*slot = self.clone()`, where ints and floats store only their
    /// payload: no call to the clone or the drop glue, which two
    /// reference-counted variants make too big to inline (`Move` is the
    /// commonest instruction).
    #[inline(always)]
    pub fn copy_to(&self, slot: &mut Value) {
        match (self, slot) {
            (Value::Int(x), Value::Int(s)) => *s = *x,
            (Value::Float(x), Value::Float(s)) => *s = *x,
            (v, slot) => *slot = v.clone(),
        }
    }

    /// Moves `self` into `slot`, as `*slot = self` does, without a call
    /// to the drop glue when the slot holds an int or a float (a return's
    /// result goes over the caller's argument register).
    #[inline(always)]
    pub fn move_to(self, slot: &mut Value) {
        if matches!(slot, Value::Int(_) | Value::Float(_)) {
            core::mem::forget(core::mem::replace(slot, self));
        } else {
            *slot = self;
        }
    }

    /// A record of these fields, in declaration order, for the host.
    pub fn record(fields: Vec<Value>) -> Value {
        let n = fields.len().min(crate::MAX_FIELDS) as u16;
        Value::Agg(Agg::unmetered(fields, n))
    }

    /// A list of these items with room for `cap`, for the host.
    pub fn list(items: Vec<Value>, cap: u16) -> Value {
        Value::Agg(Agg::unmetered(items, cap))
    }

    /// A record's fields or a list's items.
    pub fn items(&self) -> Option<&[Value]> {
        match self {
            Value::Agg(a) => Some(a.items()),
            _ => None,
        }
    }

    /// The zero value of a scalar type: `0`, `0.0`, `false`, `""`, `0s`.
    pub fn zero(ty: crate::Type) -> Value {
        Value::zero_in(ty, &[])
    }

    /// The zero value of any type, composite ones looked up in `types`: a
    /// record of zero fields, an empty list, an enum's first variant.
    pub fn zero_in(ty: crate::Type, types: &[TypeDef]) -> Value {
        match ty {
            crate::Type::Float => Value::Float(0.0),
            crate::Type::String => Value::Str(Str::unmetered("")),
            crate::Type::Record(i) => match types.get(i as usize) {
                Some(TypeDef::Record { fields, .. }) => Value::Agg(Agg::unmetered(
                    fields
                        .iter()
                        .map(|(_, t)| Value::zero_in(*t, types))
                        .collect(),
                    fields.len() as u16,
                )),
                _ => Value::Int(0),
            },
            crate::Type::List(i) | crate::Type::Map(i) => {
                match types.get(i as usize).and_then(TypeDef::items) {
                    Some((_, cap)) => Value::Agg(Agg::unmetered(Vec::new(), cap)),
                    _ => Value::Int(0),
                }
            }
            _ => Value::Int(0),
        }
    }

    /// Whether this value can have static type `ty` (a scalar type).
    pub fn fits(&self, ty: crate::Type) -> bool {
        self.fits_in(ty, &[])
    }

    /// Whether this value can have static type `ty`, composite types looked
    /// up in `types`: every field and element fits, a list is within its
    /// capacity, an enum is one of its variants.
    #[inline]
    pub fn fits_in(&self, ty: crate::Type, types: &[TypeDef]) -> bool {
        use crate::Type;
        match (self, ty) {
            (Value::Int(_), Type::Int | Type::Duration)
            | (Value::Float(_), Type::Float)
            | (Value::Str(_), Type::String) => true,
            _ => self.fits_slow(ty, types),
        }
    }

    #[cold]
    fn fits_slow(&self, ty: crate::Type, types: &[TypeDef]) -> bool {
        use crate::Type;
        match self {
            Value::Int(i) => match ty {
                Type::Int | Type::Duration => true,
                Type::Bool => *i == 0 || *i == 1,
                Type::Enum(e) => matches!(types.get(e as usize),
                    Some(TypeDef::Enum { variants, .. }) if (0..variants.len() as i64).contains(i)),
                _ => false,
            },
            Value::Float(_) => ty == Type::Float,
            Value::Str(_) => ty == Type::String,
            Value::Agg(a) => match (ty, ty.def().and_then(|i| types.get(i as usize))) {
                (Type::Record(_), Some(TypeDef::Record { fields, .. })) => {
                    a.items().len() == fields.len()
                        && a.cap() as usize == fields.len()
                        && a.items()
                            .iter()
                            .zip(fields)
                            .all(|(v, (_, t))| v.fits_in(*t, types))
                }
                (Type::List(_), Some(TypeDef::List { elem, cap })) => {
                    a.cap() == *cap
                        && a.items().len() <= *cap as usize
                        && a.items().iter().all(|v| v.fits_in(*elem, types))
                }
                // Pairs that fit, in strictly increasing key order.
                (Type::Map(_), Some(TypeDef::Map { pair, cap })) => {
                    let key = |v: &Value| match v {
                        Value::Agg(p) => p.items().first().cloned(),
                        _ => None,
                    };
                    a.cap() == *cap
                        && a.items().len() <= *cap as usize
                        && a.items()
                            .iter()
                            .all(|v| v.fits_in(Type::Record(*pair), types))
                        && a.items()
                            .windows(2)
                            .all(|w| match (key(&w[0]), key(&w[1])) {
                                (Some(Value::Int(x)), Some(Value::Int(y))) => x < y,
                                (Some(Value::Str(x)), Some(Value::Str(y))) => {
                                    x.as_str() < y.as_str()
                                }
                                _ => false,
                            })
                }
                _ => false,
            },
        }
    }

    /// The value as it reads in a trace or a log line, given its (scalar)
    /// type.
    pub fn display(&self, ty: crate::Type) -> Display<'_> {
        self.display_in(ty, &[])
    }

    /// The value as it reads in a trace or a log line, composite types
    /// looked up in `types`: `Pose { x: 1.0, y: 2.0 }`, `[1, 2]`,
    /// `Mode::Idle`; strings inside them are quoted.
    pub fn display_in<'a>(&'a self, ty: crate::Type, types: &'a [TypeDef]) -> Display<'a> {
        Display {
            value: self,
            ty,
            types,
            nested: false,
            work: None,
        }
    }

    /// The value as [`Value::display_in`] writes it, built within `max`
    /// bytes and `work` fuel (one unit per value written, `crate::work`):
    /// the limits stop the text while it is built, so that no text past
    /// them is ever made. `work` is left with what was not spent.
    pub fn text_within(
        &self,
        ty: crate::Type,
        types: &[TypeDef],
        max: usize,
        work: &mut u64,
    ) -> Result<String, Short> {
        let cell = core::cell::Cell::new(*work);
        let d = Display {
            value: self,
            ty,
            types,
            nested: false,
            work: Some(&cell),
        };
        let mut out = Capped {
            text: String::new(),
            max,
            over: false,
        };
        let done = fmt::write(&mut out, format_args!("{d}"));
        *work = cell.get();
        match done {
            Ok(()) => Ok(out.text),
            Err(_) if out.over => Err(Short::Bytes),
            Err(_) => Err(Short::Work),
        }
    }
}

/// A float number of microseconds as a duration: rounded half away from
/// zero, `None` if it is not finite or out of i64 range. `duration × float`
/// and `duration / float` use it, in the VM and in constant folding alike.
pub fn dur_from_f64(us: f64) -> Option<i64> {
    let r = libm::round(us);
    // 2^63 is exactly representable; anything at or past it is out of range.
    (-9_223_372_036_854_775_808.0..9_223_372_036_854_775_808.0)
        .contains(&r)
        .then_some(r as i64)
}

impl Default for Value {
    fn default() -> Self {
        Value::Int(0)
    }
}

/// Text that stops at `max` bytes: a write past them fails (`over`).
struct Capped {
    text: String,
    max: usize,
    over: bool,
}

impl fmt::Write for Capped {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        if self.text.len() + s.len() > self.max {
            self.over = true;
            return Err(fmt::Error);
        }
        self.text.push_str(s);
        Ok(())
    }
}

/// Formats a value by its static type: `true`, `1.5s`, `0.25`.
pub struct Display<'a> {
    value: &'a Value,
    ty: crate::Type,
    types: &'a [TypeDef],
    nested: bool,
    /// Fuel, one unit per value written, when the text is charged.
    work: Option<&'a core::cell::Cell<u64>>,
}

impl<'a> fmt::Display for Display<'a> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use crate::Type;
        if let Some(w) = self.work {
            w.set(w.get().checked_sub(1).ok_or(fmt::Error)?);
        }
        let inner = |value: &'a Value, ty: Type| Display {
            value,
            ty,
            types: self.types,
            nested: true,
            work: self.work,
        };
        let def = self.ty.def().and_then(|i| self.types.get(i as usize));
        match (self.value, self.ty) {
            (Value::Int(i), Type::Enum(_)) => match def {
                Some(TypeDef::Enum { name, variants }) => match variants.get(*i as usize) {
                    Some(v) => write!(f, "{name}::{v}"),
                    None => write!(f, "{name}::<{i}>"),
                },
                _ => write!(f, "{i}"),
            },
            (Value::Agg(a), Type::Record(_)) => {
                let Some(TypeDef::Record { name, fields }) = def else {
                    return write!(f, "{a:?}");
                };
                write!(f, "{name} {{ ")?;
                for (k, (v, (field, t))) in a.items().iter().zip(fields).enumerate() {
                    if k > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{field}: {}", inner(v, *t))?;
                }
                f.write_str(" }")
            }
            (Value::Agg(a), Type::List(_)) => {
                let elem = match def {
                    Some(TypeDef::List { elem, .. }) => *elem,
                    _ => return write!(f, "{a:?}"),
                };
                f.write_str("[")?;
                for (k, v) in a.items().iter().enumerate() {
                    if k > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{}", inner(v, elem))?;
                }
                f.write_str("]")
            }
            // `{1: "a", 2: "b"}`, in key order.
            (Value::Agg(a), Type::Map(_)) => {
                let Some((kt, vt)) = (match def {
                    Some(TypeDef::Map { pair, .. }) => crate::map_types(self.types, *pair),
                    _ => None,
                }) else {
                    return write!(f, "{a:?}");
                };
                f.write_str("{")?;
                for (n, p) in a.items().iter().enumerate() {
                    if n > 0 {
                        f.write_str(", ")?;
                    }
                    if let Value::Agg(p) = p {
                        if let [k, v] = p.items() {
                            write!(f, "{}: {}", inner(k, kt), inner(v, vt))?;
                        }
                    }
                }
                f.write_str("}")
            }
            (Value::Agg(a), _) => write!(f, "{a:?}"),
            (Value::Str(s), Type::String) if self.nested => write!(f, "{:?}", s.as_str()),
            (Value::Int(i), Type::Bool) => f.write_str(if *i != 0 { "true" } else { "false" }),
            (Value::Int(us), Type::Duration) => fmt_duration(*us, f),
            (Value::Int(i), _) => write!(f, "{i}"),
            (Value::Float(x), _) => fmt_float(*x, f),
            (Value::Str(s), _) => f.write_str(s.as_str()),
        }
    }
}

/// Floats print as the shortest text that reads back as the same number,
/// always with a `.` or an exponent so that every reader (JSON included)
/// takes them for floats: `2.0`, `0.25`, `1e301`, `1.5e-7`. Very large and
/// very small magnitudes use the exponent, so no float prints as hundreds
/// of digits.
pub fn fmt_float(x: f64, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    let a = x.abs();
    if !x.is_finite() {
        write!(f, "{x}")
    } else if a != 0.0 && !(1e-5..1e16).contains(&a) {
        write!(f, "{x:e}")
    } else if x == libm::trunc(x) {
        write!(f, "{x:.1}")
    } else {
        write!(f, "{x}")
    }
}

/// A duration in its canonical form (`1h10min`, `1s500ms`, `7us`; see
/// [`crate::duration`]).
pub fn fmt_duration(us: i64, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    crate::duration::write(us, f)
}

impl StrMeter {
    /// A meter for a fork of the VM this one meters: its own counts,
    /// starting where this one's are, with the same limits. [`Forker`]
    /// moves the fork's values onto it.
    pub fn fork(&self) -> StrMeter {
        let counts = Counts {
            strings: AtomicUsize::new(self.used()),
            total: AtomicUsize::new(self.total()),
        };
        StrMeter {
            counts: Arc::new(counts),
            limit: self.limit,
            memory_limit: self.memory_limit,
        }
    }
}

impl Charge {
    /// This charge, as held on a fork's meter `to` (made by
    /// [`StrMeter::fork`] of `from`, which already counts it): nothing if
    /// it is not on `from`.
    pub fn fork(&self, from: &StrMeter, to: &StrMeter) -> Charge {
        match &self.counts {
            Some(c) if Arc::ptr_eq(c, &from.counts) => Charge {
                counts: Some(to.counts.clone()),
                bytes: self.bytes,
            },
            _ => Charge::default(),
        }
    }
}

/// Copies a VM's values for a fork of it (a debugger's checkpoint). Each
/// string and aggregate becomes an object of the fork's own, charged to
/// the fork's meter as the original is to its, and values that shared an
/// object share its copy: the fork's reference counts, which decide
/// whether a write copies first and what that costs, are the original's,
/// so the fork runs on exactly as the original does. Objects given to
/// [`Forker::keep`] (the program's constants) stay shared.
pub struct Forker {
    from: StrMeter,
    to: StrMeter,
    /// Copies made, by the address of the object copied (a lookup, never
    /// walked: no order of addresses can show).
    aggs: alloc::collections::BTreeMap<usize, Agg>,
    strs: alloc::collections::BTreeMap<usize, Str>,
}

impl Forker {
    /// A forker from the values metered by `from` to `to` (its
    /// [`StrMeter::fork`]).
    pub fn new(from: &StrMeter, to: &StrMeter) -> Forker {
        Forker {
            from: from.clone(),
            to: to.clone(),
            aggs: Default::default(),
            strs: Default::default(),
        }
    }

    /// `v` and what it holds stay shared between the original and the
    /// fork.
    pub fn keep(&mut self, v: &Value) {
        match v {
            Value::Str(s) => {
                self.strs.insert(Arc::as_ptr(&s.0) as usize, s.clone());
            }
            Value::Agg(a) => {
                self.aggs.insert(Arc::as_ptr(&a.0) as usize, a.clone());
                for x in a.items() {
                    self.keep(x);
                }
            }
            Value::Int(_) | Value::Float(_) => {}
        }
    }

    fn meter(&self, m: &Option<Arc<Counts>>) -> Option<Arc<Counts>> {
        match m {
            Some(c) if Arc::ptr_eq(c, &self.from.counts) => Some(self.to.counts.clone()),
            other => other.clone(),
        }
    }

    /// Replaces `v` with its copy for the fork.
    pub fn value(&mut self, v: &mut Value) {
        match v {
            Value::Str(s) => {
                let key = Arc::as_ptr(&s.0) as usize;
                if let Some(c) = self.strs.get(&key) {
                    *s = c.clone();
                    return;
                }
                let copy = Str(Arc::new(StrObj {
                    text: s.0.text.clone(),
                    meter: self.meter(&s.0.meter),
                }));
                self.strs.insert(key, copy.clone());
                *s = copy;
            }
            Value::Agg(a) => {
                let key = Arc::as_ptr(&a.0) as usize;
                if let Some(c) = self.aggs.get(&key) {
                    *a = c.clone();
                    return;
                }
                let mut items = Vec::with_capacity((a.0.cap as usize).max(a.0.items.len()));
                items.extend(a.0.items.iter().cloned());
                for x in &mut items {
                    self.value(x);
                }
                let copy = Agg(Arc::new(AggObj {
                    items,
                    cap: a.0.cap,
                    meter: self.meter(&a.0.meter),
                }));
                self.aggs.insert(key, copy.clone());
                *a = copy;
            }
            Value::Int(_) | Value::Float(_) => {}
        }
    }

    /// [`Forker::value`] on each of `vs`.
    pub fn values(&mut self, vs: &mut [Value]) {
        for v in vs {
            self.value(v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[allow(unused_imports)]
    use crate::prelude::*;

    /// Strings are equal by their text: a clone (the same allocation,
    /// taken without reading it) and a copy made apart both are; another
    /// text of the same length is not.
    #[test]
    fn strings_are_equal_by_text() {
        let a = Str::unmetered("idle");
        assert_eq!(a, a.clone());
        assert_eq!(a, Str::unmetered(String::from("id") + "le"));
        assert_ne!(a, Str::unmetered("busy"));
        assert_ne!(Value::Str(a), Value::from("busy"));
    }
    use crate::Type;

    #[test]
    fn a_value_is_two_words() {
        // A tag and a payload: an i64, an f64 or one pointer.
        assert_eq!(core::mem::size_of::<Value>(), 16);
    }

    #[test]
    fn the_meter_counts_live_strings_only() {
        let m = StrMeter::new(10);
        let a = m.make("hello").unwrap();
        assert_eq!(m.used(), 5);
        assert!(m.make("worlds").is_none(), "5 + 6 > 10");
        let b = a.clone();
        drop(a);
        assert_eq!(m.used(), 5, "a clone keeps it alive");
        drop(b);
        assert_eq!(m.used(), 0);
        assert!(m.make("0123456789").is_some());
    }

    #[test]
    fn registers_and_strings_share_the_memory_limit() {
        let m = StrMeter::with_memory(100, 40);
        assert!(m.charge(32));
        assert_eq!((m.used(), m.total()), (0, 32));
        assert!(m.make("123456789").is_none(), "32 + 9 > 40");
        let s = m.make("12345678").unwrap();
        assert_eq!((m.used(), m.total(), m.room()), (8, 40, 0));
        assert!(!m.charge(1));
        m.release(32);
        drop(s);
        assert_eq!((m.used(), m.total()), (0, 0));
        assert!(!m.charge(usize::MAX), "no overflow");
    }

    #[test]
    fn a_charge_follows_its_owner() {
        let m = StrMeter::with_memory(0, 100);
        let mut c = Charge::default();
        assert!(c.set(&m, 60));
        assert!(!c.set(&m, 101), "past the limit");
        assert_eq!((c.bytes(), m.total()), (60, 60), "the old charge stays");
        let d = c.clone();
        assert_eq!((d.bytes(), m.total()), (0, 60), "a clone charges nothing");
        assert!(c.set(&m, 10));
        assert_eq!(m.total(), 10);
        let other = StrMeter::with_memory(0, 100);
        assert!(c.set(&other, 30));
        assert_eq!((m.total(), other.total()), (0, 30), "moved");
        drop(c);
        assert_eq!(other.total(), 0, "dropped");
    }

    #[test]
    fn display_follows_the_static_type() {
        assert_eq!(Value::Int(1).display(Type::Bool).to_string(), "true");
        assert_eq!(
            Value::Int(1_500_000).display(Type::Duration).to_string(),
            "1s500ms"
        );
        assert_eq!(
            Value::Int(120_000_000).display(Type::Duration).to_string(),
            "2min"
        );
        assert_eq!(
            Value::Int(250_000).display(Type::Duration).to_string(),
            "250ms"
        );
        assert_eq!(Value::Int(7).display(Type::Duration).to_string(), "7us");
        assert_eq!(
            Value::Int(-1_000_001).display(Type::Duration).to_string(),
            "-1s1us"
        );
        assert_eq!(
            Value::Int(90_000_000).display(Type::Duration).to_string(),
            "1min30s"
        );
        assert_eq!(
            Value::Int(7_200_000_000)
                .display(Type::Duration)
                .to_string(),
            "2h"
        );
        assert_eq!(Value::Float(2.0).display(Type::Float).to_string(), "2.0");
        assert_eq!(Value::Float(0.1).display(Type::Float).to_string(), "0.1");
        assert_eq!(
            Value::Float(f64::NAN).display(Type::Float).to_string(),
            "NaN"
        );
        let text = |x: f64| Value::Float(x).display(Type::Float).to_string();
        assert_eq!(text(1e301), "1e301");
        assert_eq!(text(-2.5e20), "-2.5e20");
        assert_eq!(text(1.5e-7), "1.5e-7");
        assert_eq!(text(123456.0), "123456.0");
        assert_eq!(text(-0.0), "-0.0");
        assert_eq!(text(0.22999999999999998), "0.22999999999999998");
    }

    /// Every finite float, by its bits, prints as text that reads back to
    /// the same bits and reads as a float (a `.` or an exponent), in at
    /// most 24 characters.
    #[test]
    fn floats_print_shortest_exact_and_as_floats() {
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        // Fewer under Miri, which interprets every step.
        for _ in 0..if cfg!(miri) { 500 } else { 200_000 } {
            // xorshift: a spread over every exponent and sign.
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if !v.is_finite() {
                continue;
            }
            let t = Value::Float(v).display(Type::Float).to_string();
            assert_eq!(t.parse::<f64>().map(f64::to_bits), Ok(x), "{t}");
            assert!(t.contains('.') || t.contains('e'), "{t}");
            assert!(t.len() <= 24, "{t}");
        }
    }

    #[test]
    fn zero_values_fit_their_types() {
        for t in [
            Type::Int,
            Type::Float,
            Type::Bool,
            Type::String,
            Type::Duration,
        ] {
            assert!(Value::zero(t).fits(t));
        }
        assert!(!Value::Int(2).fits(Type::Bool));
    }
}
