//! Bytes as a C host's calls on records, lists and enums: paths (any
//! bytes, NUL-terminated), values of any `ty` (numbers, strings, enum
//! names), through `rpl_vm_read`, `rpl_vm_len`, `rpl_vm_set_sensor_at`,
//! `rpl_vm_set_sensor_len`, `rpl_vm_inject_at` and `rpl_vm_set_sensor`,
//! with ticks between. Every call answers with a status, never a panic
//! (`RPL_STATUS_PANIC` is what a caught one would be), and the VM keeps
//! ticking.

use rpl_c::{
    rpl_linker_new, rpl_vm_free, rpl_vm_inject_at, rpl_vm_last_error, rpl_vm_len,
    rpl_vm_new_source, rpl_vm_read, rpl_vm_set_sensor, rpl_vm_set_sensor_at, rpl_vm_set_sensor_len,
    rpl_vm_tick, RplStatus, RplValue,
};
use std::ffi::{c_char, CString};

const PROGRAM: &str = "type Point = { x: float, y: float };
    type Stop = { name: string, pos: Point };
    enum Mode { Idle, Busy }
    sensor route: [Stop; 4];
    sensor mode: Mode;
    sensor level: float;
    var last: Stop = Stop { name: \"\", pos: Point { x: 0.0, y: 0.0 } };
    var m: Mode = Mode::Idle;
    @Go (name: string, stops: [Point; 3], n: int);
    @T every 10ms;
    #@T { if route.len() > 0 { last = route[route.len() - 1]; } m = mode; }
    #@Go(name, stops, n) { if stops.len() > 0 { last.pos = stops[0]; } }";

/// The path words the input's bytes pick from, so that some calls reach
/// deep into the values (the rest of the bytes make arbitrary paths).
const WORDS: [&str; 12] = [
    "route", "mode", "level", "last", "m", "name", "pos", ".x", ".y", "[0]", "[3]", "stops",
];

/// One input, as the fuzz target and the regression test run it.
pub fn run(data: &[u8]) {
    let src = CString::new(PROGRAM).expect("no NUL");
    let file = CString::new("fuzz.rpl").expect("no NUL");
    let mut vm = std::ptr::null_mut();
    // SAFETY: NUL-terminated strings, a fresh linker, our out pointer.
    let made = unsafe {
        rpl_vm_new_source(
            src.as_ptr(),
            file.as_ptr(),
            rpl_linker_new(),
            10_000,
            &mut vm,
            std::ptr::null_mut(),
            0,
        )
    };
    assert_eq!(made, RplStatus::Ok, "the fixed program loads");
    let mut at = 0;
    let mut next = || {
        let b = data.get(at).copied();
        at += 1;
        b
    };
    let mut calls = 0;
    while let Some(op) = next() {
        calls += 1;
        if calls > 256 {
            break;
        }
        // A path: words and raw bytes, up to 8 pieces.
        let mut path = Vec::new();
        for _ in 0..(op >> 5) {
            match next() {
                Some(w) if w & 0x80 != 0 => path.extend(WORDS[w as usize % WORDS.len()].bytes()),
                Some(0) | None => {}
                Some(b) => path.push(b),
            }
        }
        let path = CString::new(path).unwrap_or_default();
        let text = CString::new(["Busy", "Idle", "Mode::Busy", "dock", "", "x"][op as usize % 6])
            .expect("no NUL");
        let n = next().unwrap_or(0);
        let value = RplValue {
            ty: i32::from(next().unwrap_or(0) % 9) - 1,
            i: i64::from(n) - 2,
            f: f64::from(n) / 7.0,
            s: if n & 1 == 0 {
                text.as_ptr()
            } else {
                std::ptr::null()
            },
        };
        let sensor = u32::from(n % 4);
        let paths = [path.as_ptr()];
        let values = [value];
        let mut out = RplValue {
            ty: 0,
            i: 0,
            f: 0.0,
            s: std::ptr::null(),
        };
        let mut len = 0usize;
        // SAFETY: a live VM of ours; NUL-terminated paths; one path and
        // one value behind their pointers; our out pointers; strings in
        // `text`, which lives past every call.
        let status = unsafe {
            match op % 8 {
                0 => rpl_vm_read(vm, path.as_ptr(), &mut out),
                1 => rpl_vm_len(vm, path.as_ptr(), &mut len),
                2 => rpl_vm_set_sensor_at(vm, sensor, path.as_ptr(), value),
                3 => rpl_vm_set_sensor_len(vm, sensor, path.as_ptr(), usize::from(n % 7)),
                4 => rpl_vm_inject_at(vm, u32::from(n % 3), paths.as_ptr(), values.as_ptr(), 1),
                5 => rpl_vm_set_sensor(vm, sensor, value),
                _ => rpl_vm_tick(vm),
            }
        };
        if status == RplStatus::Panic {
            let mut msg = [0 as c_char; 512];
            // SAFETY: a live VM; a buffer of its size.
            unsafe { rpl_vm_last_error(vm, msg.as_mut_ptr(), msg.len()) };
            panic!("a C call panicked (op {}): {:?}", op % 8, unsafe {
                // SAFETY: NUL-terminated by `rpl_vm_last_error`.
                std::ffi::CStr::from_ptr(msg.as_ptr())
            });
        }
        if status == RplStatus::Ok && op % 8 == 0 && (out.ty == 4 || out.ty == 6) {
            // A string or an enum's name points into the VM: readable.
            // SAFETY: valid until the next call into the VM, which is later.
            assert!(
                !out.s.is_null() && unsafe { std::ffi::CStr::from_ptr(out.s) }.to_str().is_ok()
            );
        }
    }
    // Whatever was staged, the VM still ticks (a refused tick is a status).
    for _ in 0..3 {
        // SAFETY: a live VM of ours.
        let s = unsafe { rpl_vm_tick(vm) };
        assert_ne!(s, RplStatus::Panic);
    }
    // SAFETY: ours, freed once.
    unsafe { rpl_vm_free(vm) };
}
