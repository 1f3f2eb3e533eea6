//! The C ABI driven from Rust, as a C host would (these run under Miri:
//! the callbacks are Rust `extern "C"` functions).

use super::*;
use std::ffi::CString;

unsafe extern "C" fn add_speed(
    user: *mut c_void,
    args: *const RplValue,
    nargs: usize,
    result: *mut RplValue,
    err: *mut c_char,
    err_len: usize,
) -> i32 {
    // SAFETY: the VM passes `nargs` arguments and a result slot; `user` is
    // the `f64` this test registered.
    unsafe {
        let args = std::slice::from_raw_parts(args, nargs);
        if args[0].f < 0.0 {
            write_c("negative speed", err, err_len);
            return 1;
        }
        *user.cast::<f64>() += args[0].f;
        (*result).ty = RplType::Bool as i32;
        (*result).i = 1;
    }
    0
}

fn c(s: &str) -> CString {
    CString::new(s).expect("no NUL")
}

const SRC: &str = "sensor battery: float; @Go (v: float);
    extern fn drive(v: float) -> bool; extern async fn dock() -> bool;
    $Run(v: float) { let ok = drive(v); let d = dock(); }
    #@Go(v) { join $Run(v); }";

/// Injects `@Go(speed)` into `vm` and runs one tick, both `Ok`.
///
/// # Safety
/// `vm` is a live VM of [`SRC`]'s kind (an event `Go(float)`).
unsafe fn go_and_tick(vm: *mut RplVm, speed: f64) {
    let v = RplValue {
        ty: RplType::Float as i32,
        i: 0,
        f: speed,
        s: std::ptr::null(),
    };
    let mut go = 0;
    // SAFETY: the caller's live VM, a NUL-terminated name, our out
    // pointer and one value.
    unsafe {
        assert_eq!(rpl_vm_event(vm, c("Go").as_ptr(), &mut go), RplStatus::Ok);
        assert_eq!(rpl_vm_inject(vm, go, &v, 1), RplStatus::Ok);
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
    }
}

/// `rpl_vm_new_source` of `src` as `file` on linker `l` (consumed), with
/// 10,000 fuel; fails the test, with the message, unless it is `Ok`.
///
/// # Safety
/// `l` is a live linker of `rpl_linker_new`.
unsafe fn new_source(src: &str, file: &str, l: *mut RplLinker) -> *mut RplVm {
    let mut vm = std::ptr::null_mut();
    let mut err = [0 as c_char; 512];
    // SAFETY: the caller's linker; NUL-terminated strings and a buffer
    // of its size, out pointers of ours.
    let s = unsafe {
        rpl_vm_new_source(
            c(src).as_ptr(),
            c(file).as_ptr(),
            l,
            10_000,
            &mut vm,
            err.as_mut_ptr(),
            err.len(),
        )
    };
    // SAFETY: `err` is NUL-terminated by the call (or zeroed).
    let msg = unsafe { CStr::from_ptr(err.as_ptr()) };
    assert_eq!(s, RplStatus::Ok, "{msg:?}");
    vm
}

fn vm_with(user: *mut f64) -> *mut RplVm {
    vm_calling(Some(add_speed), user.cast())
}

/// A VM of [`SRC`] whose `drive` is `drive` with `user`.
fn vm_calling(drive: RplExternFn, user: *mut c_void) -> *mut RplVm {
    let l = rpl_linker_new();
    let p = [RplType::Float];
    // SAFETY: live linker, NUL-terminated strings, buffers of their sizes.
    unsafe {
        assert_eq!(
            rpl_linker_func(
                l,
                c("drive").as_ptr(),
                p.as_ptr(),
                1,
                RplType::Bool as i32,
                drive,
                user
            ),
            RplStatus::Ok
        );
        assert_eq!(
            rpl_linker_async(
                l,
                c("dock").as_ptr(),
                std::ptr::null(),
                0,
                RplType::Bool as i32
            ),
            RplStatus::Ok
        );
        new_source(SRC, "t.rpl", l)
    }
}

#[test]
fn a_c_host_links_ticks_and_completes() {
    let mut speed = 0.0f64;
    let vm = vm_with(&mut speed);
    // SAFETY: `vm` is live until freed at the end; out pointers are ours.
    unsafe {
        go_and_tick(vm, 0.5);
        assert_eq!(speed, 0.5, "the callback ran with its user pointer");
        let n = rpl_vm_record_count(vm);
        let lines: Vec<String> = (0..n)
            .map(|i| {
                CStr::from_ptr(rpl_vm_record(vm, i))
                    .to_string_lossy()
                    .into_owned()
            })
            .collect();
        assert!(lines[0].contains("\"event\":\"Go\""), "{lines:?}");
        assert!(rpl_vm_record(vm, n).is_null());
        assert_eq!(rpl_vm_async_count(vm), 1);
        let (mut t, mut x, mut na) = (0, 0, 9);
        assert_eq!(
            rpl_vm_async_call(vm, 0, &mut t, &mut x, &mut na),
            RplStatus::Ok
        );
        let mut dock = 0;
        assert_eq!(
            rpl_vm_extern(vm, c("dock").as_ptr(), &mut dock),
            RplStatus::Ok
        );
        assert_eq!((x, na), (dock, 0));
        let done = RplValue {
            ty: RplType::Bool as i32,
            i: 1,
            f: 0.0,
            s: std::ptr::null(),
        };
        assert_eq!(
            rpl_vm_complete(vm, t, &done, std::ptr::null()),
            RplStatus::Ok
        );
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
        let n = rpl_vm_record_count(vm);
        let ended = (0..n).any(|i| {
            CStr::from_ptr(rpl_vm_record(vm, i))
                .to_string_lossy()
                .contains("\"to\":\"finished\"")
        });
        assert!(ended, "the completion let $Run finish");
        rpl_vm_free(vm);
    }
}

#[test]
fn misuse_is_a_status_with_a_message_never_a_crash() {
    let mut speed = 0.0f64;
    let vm = vm_with(&mut speed);
    let mut buf = [0 as c_char; 128];
    // SAFETY: `vm` is live until freed; buffers are ours.
    unsafe {
        let mut i = 0;
        assert_eq!(
            rpl_vm_sensor(vm, c("batery").as_ptr(), &mut i),
            RplStatus::Host
        );
        rpl_vm_last_error(vm, buf.as_mut_ptr(), buf.len());
        assert_eq!(
            CStr::from_ptr(buf.as_ptr()).to_str(),
            Ok("the program has no sensor `batery`")
        );
        let wrong = RplValue {
            ty: RplType::Int as i32,
            i: 3,
            f: 0.0,
            s: std::ptr::null(),
        };
        assert_eq!(rpl_vm_set_sensor(vm, 0, wrong), RplStatus::Host);
        assert_eq!(rpl_vm_set_sensor(vm, 7, wrong), RplStatus::Host);
        assert_eq!(
            rpl_vm_inject(vm, 1, std::ptr::null(), 0),
            RplStatus::Host,
            "@Go takes a value"
        );
        // Issue 32, item 5: a ticket never issued is refused when it is
        // staged, and the inputs staged before it still apply.
        let level = RplValue {
            ty: RplType::Float as i32,
            i: 0,
            f: 0.1,
            s: std::ptr::null(),
        };
        assert_eq!(rpl_vm_set_sensor(vm, 0, level), RplStatus::Ok);
        assert_eq!(
            rpl_vm_complete(vm, 999, std::ptr::null(), std::ptr::null()),
            RplStatus::BadArgument
        );
        rpl_vm_last_error(vm, buf.as_mut_ptr(), buf.len());
        assert_eq!(
            CStr::from_ptr(buf.as_ptr()).to_str(),
            Ok("ticket 999 was never issued by this VM")
        );
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok, "nothing else was dropped");
        assert_eq!(rpl_vm_tick(std::ptr::null_mut()), RplStatus::BadArgument);
        // Issue 32, item 5: a type from C is an integer, checked: 99 in a
        // value, -7 as a result type and 99 in a parameter list are
        // refused (they were undefined behaviour: a Rust enum read from C).
        let odd = RplValue {
            ty: 99,
            i: 0,
            f: 0.5,
            s: std::ptr::null(),
        };
        assert_ne!(rpl_vm_set_sensor(vm, 0, odd), RplStatus::Ok);
        let l = rpl_linker_new();
        let ok = [RplType::Int];
        assert_eq!(
            rpl_linker_async(l, c("x").as_ptr(), ok.as_ptr(), 1, -7),
            RplStatus::BadArgument
        );
        let raw: [i32; 1] = [99];
        assert_eq!(
            rpl_linker_async(l, c("x").as_ptr(), raw.as_ptr().cast::<RplType>(), 1, 0),
            RplStatus::BadArgument
        );
        assert_eq!(
            rpl_linker_async(l, c("x").as_ptr(), ok.as_ptr(), 1, RplType::Bool as i32),
            RplStatus::Ok
        );
        rpl_linker_free(l);
        assert_eq!(
            rpl_vm_sensor(vm, std::ptr::null(), &mut i),
            RplStatus::BadArgument
        );
        let mut t = 0;
        assert_eq!(
            rpl_vm_ticket(vm, RplTickets::Cancelled as i32, 0, &mut t),
            RplStatus::BadArgument,
            "no tick yet"
        );
        // A failing callback faults its behaviour: the VM goes on.
        go_and_tick(vm, -1.0);
        let faulted = (0..rpl_vm_record_count(vm)).any(|i| {
            CStr::from_ptr(rpl_vm_record(vm, i))
                .to_string_lossy()
                .contains("extern `drive` failed: negative speed")
        });
        assert!(faulted);
        rpl_vm_free(vm);
    }
    // A program with errors: the message names the line.
    let l = rpl_linker_new();
    let mut vm = std::ptr::null_mut();
    let mut err = [0 as c_char; 256];
    // SAFETY: as above.
    unsafe {
        let s = rpl_vm_new_source(
            c("$B { x = 1; }").as_ptr(),
            c("bad.rpl").as_ptr(),
            l,
            10_000,
            &mut vm,
            err.as_mut_ptr(),
            err.len(),
        );
        assert_eq!(s, RplStatus::Compile);
        let msg = CStr::from_ptr(err.as_ptr()).to_string_lossy();
        assert!(msg.contains("bad.rpl:1"), "{msg}");
        assert!(vm.is_null());
        // Bytes that are not a module.
        let l = rpl_linker_new();
        let junk = [1u8, 2, 3];
        assert_eq!(
            rpl_vm_new_bytecode(
                junk.as_ptr(),
                junk.len(),
                l,
                10_000,
                &mut vm,
                err.as_mut_ptr(),
                err.len()
            ),
            RplStatus::Decode
        );
        // A message cut to a tiny buffer stays NUL-terminated.
        let mut tiny = [7 as c_char; 4];
        write_c("héllo", tiny.as_mut_ptr(), tiny.len());
        assert_eq!(CStr::from_ptr(tiny.as_ptr()).to_bytes(), b"h\xc3\xa9");
    }
}

/// What a callback that calls into its own VM saw.
#[derive(Default)]
struct Reentry {
    vm: *mut RplVm,
    tick: Option<RplStatus>,
    records: Option<usize>,
    inject: Option<RplStatus>,
    error_len: Option<usize>,
}

unsafe extern "C" fn reenter(
    user: *mut c_void,
    _args: *const RplValue,
    _nargs: usize,
    result: *mut RplValue,
    _err: *mut c_char,
    _err_len: usize,
) -> i32 {
    // SAFETY: `user` is the test's `Reentry`; the VM in it is the one
    // running this callback, and every call below is refused as busy.
    unsafe {
        let r = &mut *user.cast::<Reentry>();
        r.tick = Some(rpl_vm_tick(r.vm));
        r.records = Some(rpl_vm_record_count(r.vm));
        let v = RplValue {
            ty: RplType::Float as i32,
            i: 0,
            f: 1.0,
            s: std::ptr::null(),
        };
        r.inject = Some(rpl_vm_inject(r.vm, 1, &v, 1));
        r.error_len = Some(rpl_vm_last_error(r.vm, std::ptr::null_mut(), 0));
        // Freeing it from inside does nothing.
        rpl_vm_free(r.vm);
        (*result).ty = RplType::Bool as i32;
        (*result).i = 1;
    }
    0
}

/// Issue 32, item 5: a callback that calls into the VM that is calling it
/// would get a second live `&mut` to one VM (a behaviour was silently
/// lost). Every such call is refused (`RPL_BUSY`, or nothing to read), the
/// VM is unchanged by it, and it runs on normally after.
#[test]
fn a_callback_cannot_call_into_its_own_vm() {
    // Reached only through this pointer, as a C host's user data would be.
    let seen: *mut Reentry = Box::into_raw(Box::default());
    let vm = vm_calling(Some(reenter), seen.cast());
    // SAFETY: live VM, NUL-terminated strings, our buffers; `seen` is a
    // live box until the end, outliving the VM.
    unsafe {
        (*seen).vm = vm;
        go_and_tick(vm, 0.5);
        let r = &*seen;
        assert_eq!(r.tick, Some(RplStatus::Busy));
        assert_eq!(r.inject, Some(RplStatus::Busy));
        assert_eq!(r.records, Some(0));
        assert_eq!(r.error_len, Some(0));
        // The VM went on: the behaviour called drive and now waits on dock.
        assert_eq!(rpl_vm_async_count(vm), 1);
        assert!(rpl_vm_record_count(vm) > 0);
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok, "not left busy");
        rpl_vm_free(vm);
        drop(Box::from_raw(seen));
    }
}

unsafe extern "C" fn report_bool(
    user: *mut c_void,
    args: *const RplValue,
    nargs: usize,
    _result: *mut RplValue,
    _err: *mut c_char,
    _err_len: usize,
) -> i32 {
    // SAFETY: one bool argument; `user` is the test's `i64`.
    unsafe {
        let args = std::slice::from_raw_parts(args, nargs);
        *user.cast::<i64>() = args[0].i;
    }
    0
}

/// Issue 32, item 5: a C bool of 2 (any non-zero) enters RPL as `true`,
/// which is 1, not as the integer 2.
#[test]
fn a_c_bool_is_normalised_to_true() {
    let seen: *mut i64 = Box::into_raw(Box::new(-1));
    let l = rpl_linker_new();
    let p = [RplType::Bool];
    let src = "sensor armed: bool; extern fn report(b: bool); @Go; $R { report(armed); } #@Go { join $R; }";
    // SAFETY: live linker and VM, NUL-terminated strings, our buffers;
    // `seen` is a live box until the end.
    unsafe {
        assert_eq!(
            rpl_linker_func(
                l,
                c("report").as_ptr(),
                p.as_ptr(),
                1,
                RplType::Unit as i32,
                Some(report_bool),
                seen.cast()
            ),
            RplStatus::Ok
        );
        let vm = new_source(src, "b.rpl", l);
        let (mut armed, mut go) = (0, 0);
        assert_eq!(
            rpl_vm_sensor(vm, c("armed").as_ptr(), &mut armed),
            RplStatus::Ok
        );
        assert_eq!(rpl_vm_event(vm, c("Go").as_ptr(), &mut go), RplStatus::Ok);
        let two = RplValue {
            ty: RplType::Bool as i32,
            i: 2,
            f: 0.0,
            s: std::ptr::null(),
        };
        assert_eq!(rpl_vm_set_sensor(vm, armed, two), RplStatus::Ok);
        assert_eq!(rpl_vm_inject(vm, go, std::ptr::null(), 0), RplStatus::Ok);
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
        assert_eq!(*seen, 1, "true is 1");
        rpl_vm_free(vm);
        drop(Box::from_raw(seen));
    }
}

/// Issue 33: four rules of the C API, each with its own test (planted
/// mutants of each survived): a module that decodes but fails verification
/// is `RPL_VERIFY`, not `RPL_DECODE`; `rpl_vm_last_error` returns the
/// length with its NUL; an async call's arguments are typed by their own
/// parameters; an event given too many values is refused, as too few is.
#[test]
fn statuses_lengths_argument_types_and_counts_are_exact() {
    let src = "extern async fn go(n: int, x: float) -> bool; @E(v: int); $B { let ok = go(3, 2.5); } #@E(v) { join $B; }";
    let module = rpl_compiler::compile(src, "a.rpl")
        .expect("compiles")
        .module;
    // SAFETY: live linkers and VM, NUL-terminated strings, our buffers.
    unsafe {
        // Decodes, but a function's bound is not the one declared.
        let mut bad = module.clone();
        if let Some(f) = bad.funcs.iter_mut().find(|f| f.kind.is_bounded()) {
            f.bound += 1;
        }
        let bytes = rpl_bytecode::encode(&bad);
        let mut vm = std::ptr::null_mut();
        let mut err = [0 as c_char; 512];
        let s = rpl_vm_new_bytecode(
            bytes.as_ptr(),
            bytes.len(),
            rpl_linker_new(),
            10_000,
            &mut vm,
            err.as_mut_ptr(),
            err.len(),
        );
        assert_eq!(s, RplStatus::Verify, "{:?}", CStr::from_ptr(err.as_ptr()));
        let bytes = rpl_bytecode::encode(&module);
        let l = rpl_linker_new();
        let p = [RplType::Int, RplType::Float];
        assert_eq!(
            rpl_linker_async(l, c("go").as_ptr(), p.as_ptr(), 2, RplType::Bool as i32),
            RplStatus::Ok
        );
        let s = rpl_vm_new_bytecode(
            bytes.as_ptr(),
            bytes.len(),
            l,
            10_000,
            &mut vm,
            err.as_mut_ptr(),
            err.len(),
        );
        assert_eq!(s, RplStatus::Ok, "{:?}", CStr::from_ptr(err.as_ptr()));
        let mut e = 0;
        assert_eq!(rpl_vm_event(vm, c("E").as_ptr(), &mut e), RplStatus::Ok);
        let one = RplValue {
            ty: RplType::Int as i32,
            i: 1,
            f: 0.0,
            s: std::ptr::null(),
        };
        // Too many values is refused, with a message whose length counts
        // its NUL.
        assert_ne!(rpl_vm_inject(vm, e, [one, one].as_ptr(), 2), RplStatus::Ok);
        let n = rpl_vm_last_error(vm, std::ptr::null_mut(), 0);
        let mut buf = vec![0 as c_char; n];
        assert_eq!(rpl_vm_last_error(vm, buf.as_mut_ptr(), n), n);
        let text = CStr::from_ptr(buf.as_ptr()).to_string_lossy().into_owned();
        assert_eq!(text.len() + 1, n, "{text}");
        assert_eq!(text, "@E takes 1 value, not 2", "the whole message");
        assert_eq!(rpl_vm_inject(vm, e, [one].as_ptr(), 1), RplStatus::Ok);
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
        assert_eq!(rpl_vm_async_count(vm), 1);
        let mut a = RplValue {
            ty: 0,
            i: 0,
            f: 0.0,
            s: std::ptr::null(),
        };
        assert_eq!(rpl_vm_async_arg(vm, 0, 0, &mut a), RplStatus::Ok);
        assert_eq!((a.ty, a.i), (RplType::Int as i32, 3));
        assert_eq!(rpl_vm_async_arg(vm, 0, 1, &mut a), RplStatus::Ok);
        assert_eq!((a.ty, a.f), (RplType::Float as i32, 2.5));
        rpl_vm_free(vm);
    }
}

/// The three ticket lists, each read through `rpl_vm_ticket`: a suspension
/// pauses the call, a resumption resumes it, its deadline cancels it.
#[test]
fn a_c_host_hears_of_paused_resumed_and_cancelled_calls() {
    const WALK: &str = "extern async fn walk_to(x: float) -> bool;
        @Go; @Hold; @Free;
        $Walk { let ok = walk_to(1.0) within 50ms else false; }
        #@Go { join $Walk; @Hold { suspend $Walk; } @Free { resume $Walk; } }";
    let l = rpl_linker_new();
    let p = [RplType::Float];
    // SAFETY: live linker and VM, NUL-terminated strings, buffers of their
    // sizes, out pointers of ours.
    unsafe {
        let ty = RplType::Bool as i32;
        let linked = rpl_linker_async(l, c("walk_to").as_ptr(), p.as_ptr(), 1, ty);
        assert_eq!(linked, RplStatus::Ok);
        let vm = new_source(WALK, "walk.rpl", l);
        let tick_on = |name: &str| {
            if !name.is_empty() {
                let mut e = 0;
                assert_eq!(rpl_vm_event(vm, c(name).as_ptr(), &mut e), RplStatus::Ok);
                assert_eq!(rpl_vm_inject(vm, e, std::ptr::null(), 0), RplStatus::Ok);
            }
            assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
            let lists = [
                RplTickets::Cancelled,
                RplTickets::Paused,
                RplTickets::Resumed,
            ];
            lists.map(|w| {
                let n = rpl_vm_ticket_count(vm, w as i32);
                let read = |i| {
                    let mut t = u64::MAX;
                    let s = rpl_vm_ticket(vm, w as i32, i, &mut t);
                    (s == RplStatus::Ok).then_some(t)
                };
                assert_eq!(read(n), None, "past the end");
                (0..n)
                    .map(read)
                    .collect::<Option<Vec<u64>>>()
                    .expect("each")
            })
        };
        assert_eq!(tick_on("Go"), [vec![], vec![], vec![]]);
        assert_eq!(rpl_vm_async_count(vm), 1);
        let (mut t, mut x, mut na) = (0, 0, 0);
        assert_eq!(
            rpl_vm_async_call(vm, 0, &mut t, &mut x, &mut na),
            RplStatus::Ok
        );
        assert_eq!(tick_on("Hold"), [vec![], vec![t], vec![]]);
        assert_eq!(tick_on("Free"), [vec![], vec![], vec![t]]);
        // Ticks 1-3 of the 5 the deadline allows (its clock stopped while
        // held) have passed; two more and the call is cancelled.
        let lasts: Vec<_> = (0..4).map(|_| tick_on("")).collect();
        assert!(lasts.contains(&[vec![t], vec![], vec![]]), "{lasts:?}");
        assert_eq!(rpl_vm_ticket_count(vm, 3), 0, "no fourth list");
        assert_eq!(rpl_vm_ticket_count(vm, -1), 0);
        assert_eq!(rpl_vm_ticket(vm, 3, 0, &mut t), RplStatus::BadArgument);
        assert_eq!(
            rpl_vm_ticket(vm, RplTickets::Cancelled as i32, 0, std::ptr::null_mut()),
            RplStatus::BadArgument
        );
        assert_eq!(rpl_vm_ticket_count(std::ptr::null(), 0), 0);
        rpl_vm_free(vm);
    }
}

/// A C host reads the program back without JSON: a global of each scalar
/// type, a behaviour's (and an instance's) state; what does not cross
/// yet, a misspelt name and null pointers are statuses with a message,
/// and every status has its text.
#[test]
fn a_host_reads_globals_and_states_back() {
    const READ: &str = "@Go; var n: int = 0; var x: float = 0.5; var lit: bool = false;
        var name: string = \"idle\"; var span: duration = 2s; var xs: [int; 2] = [];
        $Count { n += 1; lit = true; name = \"busy\"; wait 1s; }
        $Pool[2] { wait 1s; }
        #@Go { join $Count; join $Pool; }";
    let l = rpl_linker_new();
    // SAFETY: a live linker, then the VM it made; NUL-terminated names and
    // out pointers of ours; the string read is copied before the next call.
    unsafe {
        let vm = new_source(READ, "read.rpl", l);
        let mut go = 0;
        assert_eq!(rpl_vm_event(vm, c("Go").as_ptr(), &mut go), RplStatus::Ok);
        assert_eq!(rpl_vm_inject(vm, go, std::ptr::null(), 0), RplStatus::Ok);
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
        let mut v = RplValue {
            ty: -1,
            i: 0,
            f: 0.0,
            s: std::ptr::null(),
        };
        assert_eq!(rpl_vm_global(vm, c("n").as_ptr(), &mut v), RplStatus::Ok);
        assert_eq!((v.ty, v.i), (RplType::Int as i32, 1));
        assert_eq!(rpl_vm_global(vm, c("x").as_ptr(), &mut v), RplStatus::Ok);
        assert_eq!((v.ty, v.f), (RplType::Float as i32, 0.5));
        assert_eq!(rpl_vm_global(vm, c("lit").as_ptr(), &mut v), RplStatus::Ok);
        assert_eq!((v.ty, v.i), (RplType::Bool as i32, 1));
        assert_eq!(rpl_vm_global(vm, c("span").as_ptr(), &mut v), RplStatus::Ok);
        assert_eq!((v.ty, v.i), (RplType::Duration as i32, 2_000_000));
        assert_eq!(rpl_vm_global(vm, c("name").as_ptr(), &mut v), RplStatus::Ok);
        assert_eq!(v.ty, RplType::String as i32);
        assert_eq!(CStr::from_ptr(v.s).to_str(), Ok("busy"));
        // A list does not cross yet; nor does a name the program lacks.
        let mut err = [0 as c_char; 160];
        assert_eq!(rpl_vm_global(vm, c("xs").as_ptr(), &mut v), RplStatus::Host);
        rpl_vm_last_error(vm, err.as_mut_ptr(), err.len());
        let msg = CStr::from_ptr(err.as_ptr()).to_string_lossy().into_owned();
        assert!(msg.contains("`[int; 2]`"), "{msg}");
        assert_eq!(rpl_vm_global(vm, c("m").as_ptr(), &mut v), RplStatus::Host);
        assert_eq!(
            rpl_vm_global(vm, std::ptr::null(), &mut v),
            RplStatus::BadArgument
        );
        assert_eq!(
            rpl_vm_global(vm, c("n").as_ptr(), std::ptr::null_mut()),
            RplStatus::BadArgument
        );
        let mut st = -1;
        assert_eq!(
            rpl_vm_behaviour_state(vm, c("Count").as_ptr(), &mut st),
            RplStatus::Ok
        );
        assert_eq!(st, RplState::Waiting as i32);
        assert_eq!(
            rpl_vm_behaviour_state(vm, c("Pool#1").as_ptr(), &mut st),
            RplStatus::Ok
        );
        assert_eq!(
            st,
            RplState::Inactive as i32,
            "one join starts one instance, the lowest"
        );
        assert_eq!(
            rpl_vm_behaviour_state(vm, c("Pool#2").as_ptr(), &mut st),
            RplStatus::Host
        );
        assert_eq!(
            rpl_vm_behaviour_state(vm, c("Count").as_ptr(), std::ptr::null_mut()),
            RplStatus::BadArgument
        );
        for (s, text) in [
            (0, "ok"),
            (6, "host error"),
            (8, "busy: a callback called into its own VM"),
            (99, "unknown status"),
            (-1, "unknown status"),
        ] {
            assert_eq!(CStr::from_ptr(rpl_status_str(s)).to_str(), Ok(text));
        }
        rpl_vm_free(vm);
    }
}

/// A C host reads a sensor back, learns when the VM next has work, and
/// jumps there; staged inputs must go to a tick first.
#[test]
fn a_host_reads_sensors_and_jumps_over_idle_ticks() {
    const IDLE: &str = "sensor battery: float; sensor mode: string; @Go;
        $Nap { wait 1s; } #@Go { join $Nap; }";
    let l = rpl_linker_new();
    // SAFETY: a live linker, then the VM it made; NUL-terminated names and
    // out pointers of ours.
    unsafe {
        let vm = new_source(IDLE, "idle.rpl", l);
        let (mut battery, mut mode, mut go) = (0, 0, 0);
        assert_eq!(
            rpl_vm_sensor(vm, c("battery").as_ptr(), &mut battery),
            RplStatus::Ok
        );
        assert_eq!(
            rpl_vm_sensor(vm, c("mode").as_ptr(), &mut mode),
            RplStatus::Ok
        );
        assert_eq!(rpl_vm_event(vm, c("Go").as_ptr(), &mut go), RplStatus::Ok);
        let mut v = RplValue {
            ty: -1,
            i: 0,
            f: 0.0,
            s: std::ptr::null(),
        };
        // Before the first tick: the type's zero.
        assert_eq!(rpl_vm_sensor_value(vm, battery, &mut v), RplStatus::Ok);
        assert_eq!((v.ty, v.f), (RplType::Float as i32, 0.0));
        let b = RplValue {
            ty: RplType::Float as i32,
            i: 0,
            f: 0.75,
            s: std::ptr::null(),
        };
        let text = c("dock");
        let m = RplValue {
            ty: RplType::String as i32,
            i: 0,
            f: 0.0,
            s: text.as_ptr(),
        };
        assert_eq!(rpl_vm_set_sensor(vm, battery, b), RplStatus::Ok);
        assert_eq!(rpl_vm_set_sensor(vm, mode, m), RplStatus::Ok);
        assert_eq!(rpl_vm_inject(vm, go, std::ptr::null(), 0), RplStatus::Ok);
        // Staged inputs are for the next tick: no jump over them.
        let mut reached = 0;
        assert_eq!(rpl_vm_advance_to(vm, 50, &mut reached), RplStatus::Host);
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
        assert_eq!(rpl_vm_sensor_value(vm, battery, &mut v), RplStatus::Ok);
        assert_eq!(v.f, 0.75);
        assert_eq!(rpl_vm_sensor_value(vm, mode, &mut v), RplStatus::Ok);
        assert_eq!(CStr::from_ptr(v.s).to_str(), Ok("dock"));
        assert_eq!(rpl_vm_sensor_value(vm, 9, &mut v), RplStatus::Host);
        assert_eq!(
            rpl_vm_sensor_value(vm, battery, std::ptr::null_mut()),
            RplStatus::BadArgument
        );
        // `$Nap` wakes 1 s on, at tick 100 of 10 ms: the host may jump.
        let mut due = 0;
        assert_eq!(rpl_vm_next_due_tick(vm, &mut due), RplStatus::Ok);
        assert_eq!(due, 100);
        assert_eq!(rpl_vm_advance_to(vm, 1_000, &mut reached), RplStatus::Ok);
        assert_eq!(reached, 100, "never past the wake");
        assert_eq!(
            rpl_vm_next_due_tick(vm, std::ptr::null_mut()),
            RplStatus::BadArgument
        );
        rpl_vm_free(vm);
    }
}

/// This thread's `rpl_last_error`, whole (the size asked first).
fn last_error() -> String {
    // SAFETY: a null buffer of length 0 asks the size; then a buffer of
    // that size.
    unsafe {
        let n = rpl_last_error(std::ptr::null_mut(), 0);
        let mut buf = vec![0 as c_char; n];
        assert_eq!(rpl_last_error(buf.as_mut_ptr(), buf.len()), n);
        CStr::from_ptr(buf.as_ptr()).to_string_lossy().into_owned()
    }
}

#[test]
fn a_configuration_sets_the_start_the_seed_and_the_limits_and_checks_each() {
    const CLOCK: &str = "@T every 1s; var seen: string = \"\"; var r: float = 0.0;
        #@T { seen = time_of_day(clock()); r = random(); }";
    // SAFETY: configurations and VMs of ours, NUL-terminated names, out
    // pointers of ours; each freed once.
    unsafe {
        let cfg = rpl_config_new();
        assert_eq!(rpl_config_set_period_us(cfg, 0), RplStatus::BadArgument);
        assert!(last_error().contains("period_us"), "{}", last_error());
        assert_eq!(
            rpl_config_set_start_us(cfg, 25 * 3_600_000_000),
            RplStatus::BadArgument
        );
        assert!(last_error().contains("start_us"), "{}", last_error());
        assert_eq!(
            rpl_config_set_limit(cfg, c("stack").as_ptr(), 3),
            RplStatus::BadArgument
        );
        assert!(
            last_error().contains("no limit is named `stack`"),
            "{}",
            last_error()
        );
        assert_eq!(
            rpl_config_set_limit(cfg, c("slice").as_ptr(), 0),
            RplStatus::BadArgument
        );
        assert_eq!(
            rpl_config_set_limit(cfg, std::ptr::null(), 3),
            RplStatus::BadArgument
        );
        assert_eq!(
            rpl_config_set_period_us(std::ptr::null_mut(), 10),
            RplStatus::BadArgument
        );
        // A refused setting left the configuration as it was.
        assert_eq!(rpl_config_set_period_us(cfg, 100_000), RplStatus::Ok);
        assert_eq!(
            rpl_config_set_start_us(cfg, (8 * 60 + 30) * 60_000_000),
            RplStatus::Ok
        );
        assert_eq!(rpl_config_set_seed(cfg, 7), RplStatus::Ok);
        let read = |seed: u64| {
            assert_eq!(rpl_config_set_seed(cfg, seed), RplStatus::Ok);
            let mut vm = std::ptr::null_mut();
            let s = rpl_vm_new_source_config(
                c(CLOCK).as_ptr(),
                c("clock.rpl").as_ptr(),
                rpl_linker_new(),
                cfg,
                &mut vm,
                std::ptr::null_mut(),
                0,
            );
            assert_eq!(s, RplStatus::Ok, "{}", last_error());
            for _ in 0..11 {
                assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
            }
            let mut v = RplValue {
                ty: -1,
                i: 0,
                f: 0.0,
                s: std::ptr::null(),
            };
            assert_eq!(rpl_vm_global(vm, c("seen").as_ptr(), &mut v), RplStatus::Ok);
            let seen = CStr::from_ptr(v.s).to_string_lossy().into_owned();
            assert_eq!(rpl_vm_global(vm, c("r").as_ptr(), &mut v), RplStatus::Ok);
            let r = v.f;
            rpl_vm_free(vm);
            (seen, r)
        };
        let (seen, r7) = read(7);
        assert_eq!(seen, "08:30:01", "ten ticks of 100 ms past the start");
        let (_, again) = read(7);
        let (_, r8) = read(8);
        assert_eq!(
            r7.to_bits(),
            again.to_bits(),
            "the same seed draws the same"
        );
        assert_ne!(r7.to_bits(), r8.to_bits(), "another seed draws otherwise");
        // A limit the program passes refuses the VM, whole message kept.
        assert_eq!(
            rpl_config_set_limit(cfg, c("threads").as_ptr(), 1),
            RplStatus::Ok
        );
        let mut vm = std::ptr::null_mut();
        let mut small = [0 as c_char; 8];
        let s = rpl_vm_new_source_config(
            c("$A { wait 1s; } $B { wait 1s; }").as_ptr(),
            c("two.rpl").as_ptr(),
            rpl_linker_new(),
            cfg,
            &mut vm,
            small.as_mut_ptr(),
            small.len(),
        );
        assert_eq!(s, RplStatus::Link);
        assert!(vm.is_null());
        assert_eq!(
            CStr::from_ptr(small.as_ptr()).to_bytes().len(),
            7,
            "truncated"
        );
        assert!(last_error().contains("thread"), "{}", last_error());
        assert_eq!(
            rpl_vm_new_source_config(
                c("$A { }").as_ptr(),
                c("a.rpl").as_ptr(),
                rpl_linker_new(),
                std::ptr::null(),
                &mut vm,
                std::ptr::null_mut(),
                0,
            ),
            RplStatus::BadArgument
        );
        assert!(last_error().contains("null configuration"));
        rpl_config_free(cfg);
        rpl_config_free(std::ptr::null_mut());
    }
}

#[test]
fn compile_errors_come_as_values_with_their_places() {
    let src = "sensor s: float;\nvar x: int = \"five\";\nvar unused: int = 0;\n";
    // SAFETY: diagnostics of ours, read while live and freed once; out
    // pointers of ours.
    unsafe {
        let d = rpl_check(c(src).as_ptr(), c("bad.rpl").as_ptr());
        assert!(!d.is_null());
        assert!(rpl_diagnostics_count(d) >= 1);
        assert_eq!(rpl_diagnostics_errors(d), 1);
        let mut x = RplDiagnostic {
            code: std::ptr::null(),
            is_error: -1,
            file: std::ptr::null(),
            line: 0,
            column: 0,
            message: std::ptr::null(),
            help: std::ptr::null(),
        };
        assert_eq!(rpl_diagnostics_get(d, 0, &mut x), RplStatus::Ok);
        let s = |p: *const c_char| CStr::from_ptr(p).to_string_lossy().into_owned();
        assert_eq!(x.is_error, 1);
        assert!(s(x.code).starts_with('E'), "{}", s(x.code));
        assert_eq!((s(x.file).as_str(), x.line, x.column), ("bad.rpl", 2, 14));
        assert!(s(x.message).contains("string"), "{}", s(x.message));
        let n = rpl_diagnostics_count(d);
        assert_eq!(rpl_diagnostics_get(d, n, &mut x), RplStatus::BadArgument);
        assert_eq!(
            rpl_diagnostics_get(d, 0, std::ptr::null_mut()),
            RplStatus::BadArgument
        );
        // The rendered text, its size asked first.
        let need = rpl_diagnostics_render(d, std::ptr::null_mut(), 0);
        let mut buf = vec![0 as c_char; need];
        assert_eq!(rpl_diagnostics_render(d, buf.as_mut_ptr(), buf.len()), need);
        let text = s(buf.as_ptr());
        assert_eq!(text.len() + 1, need);
        assert!(text.contains("bad.rpl:2:14"), "{text}");
        rpl_diagnostics_free(d);
        // A program that compiles has no errors, maybe warnings.
        let ok = rpl_check(
            c("var n: int = 1; @T every 1s; #@T { n += 1; }").as_ptr(),
            c("ok.rpl").as_ptr(),
        );
        assert_eq!(rpl_diagnostics_errors(ok), 0);
        rpl_diagnostics_free(ok);
        assert!(rpl_check(std::ptr::null(), c("x.rpl").as_ptr()).is_null());
        assert!(last_error().contains("null pointer"));
        assert_eq!(rpl_diagnostics_count(std::ptr::null()), 0);
        assert_eq!(
            rpl_diagnostics_render(std::ptr::null(), std::ptr::null_mut(), 0),
            0
        );
        rpl_diagnostics_free(std::ptr::null_mut());
    }
}

#[test]
fn an_async_string_argument_reaches_the_host() {
    const SAY: &str = "extern async fn say(text: string, times: int) -> bool; @Go;
        $Talk { let ok = say(\"hello, dock\", 2); } #@Go { join $Talk; }";
    let l = rpl_linker_new();
    let params = [RplType::String, RplType::Int];
    // SAFETY: a live linker and the VM it made; out pointers of ours; the
    // string is read before the next tick.
    unsafe {
        assert_eq!(
            rpl_linker_async(
                l,
                c("say").as_ptr(),
                params.as_ptr(),
                2,
                RplType::Bool as i32
            ),
            RplStatus::Ok
        );
        let vm = new_source(SAY, "say.rpl", l);
        let mut go = 0;
        assert_eq!(rpl_vm_event(vm, c("Go").as_ptr(), &mut go), RplStatus::Ok);
        assert_eq!(rpl_vm_inject(vm, go, std::ptr::null(), 0), RplStatus::Ok);
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
        assert_eq!(rpl_vm_async_count(vm), 1);
        let mut v = RplValue {
            ty: -1,
            i: 0,
            f: 0.0,
            s: std::ptr::null(),
        };
        assert_eq!(rpl_vm_async_arg(vm, 0, 0, &mut v), RplStatus::Ok);
        assert_eq!(v.ty, RplType::String as i32);
        assert!(!v.s.is_null());
        assert_eq!(CStr::from_ptr(v.s).to_str(), Ok("hello, dock"));
        assert_eq!(rpl_vm_async_arg(vm, 0, 1, &mut v), RplStatus::Ok);
        assert_eq!((v.ty, v.i), (RplType::Int as i32, 2));
        assert_eq!(rpl_vm_async_arg(vm, 0, 2, &mut v), RplStatus::BadArgument);
        rpl_vm_free(vm);
    }
}

unsafe extern "C" fn wrong_result(
    user: *mut c_void,
    _args: *const RplValue,
    _nargs: usize,
    result: *mut RplValue,
    _err: *mut c_char,
    _err_len: usize,
) -> i32 {
    // SAFETY: the VM passes a result slot; `user` is the `i32` this test
    // registered, the type to claim.
    unsafe {
        (*result).ty = *user.cast::<i32>();
        (*result).f = 1.0;
    }
    0
}

#[test]
fn a_callback_result_of_the_wrong_type_is_named_in_rpl_terms() {
    for (claimed, want) in [
        (
            RplType::Float as i32,
            "the callback returned a float, not a bool",
        ),
        (
            77,
            "set result->ty to 77, which names no RplType (a bool was due)",
        ),
    ] {
        let mut user = claimed;
        let vm = vm_calling(Some(wrong_result), (&raw mut user).cast());
        // SAFETY: a live VM of SRC; the records are read before the next
        // tick.
        unsafe {
            go_and_tick(vm, 1.0);
            let lines: Vec<String> = (0..rpl_vm_record_count(vm))
                .map(|i| {
                    CStr::from_ptr(rpl_vm_record(vm, i))
                        .to_string_lossy()
                        .into_owned()
                })
                .collect();
            let fault = lines.iter().find(|l| l.contains(r#""kind":"fault""#));
            assert!(fault.is_some_and(|f| f.contains(want)), "{lines:?}");
            rpl_vm_free(vm);
        }
    }
}

#[test]
fn records_lists_and_enums_cross_by_path() {
    const ROUTE: &str = "type Point = { x: float, y: float };
        type Stop = { name: string, pos: Point };
        enum Mode { Idle, Busy }
        sensor route: [Stop; 4];
        sensor mode: Mode;
        var stops: int = 0;
        var last: Stop = Stop { name: \"none\", pos: Point { x: 0.0, y: 0.0 } };
        var m: Mode = Mode::Idle;
        @T every 10ms;
        #@T { stops = route.len(); if route.len() > 0 { last = route[route.len() - 1]; } m = mode; }";
    let value = |ty: RplType, i: i64, f: f64, s: *const c_char| RplValue {
        ty: ty as i32,
        i,
        f,
        s,
    };
    let (name, busy, bogus) = (c("dock"), c("Busy"), c("Asleep"));
    let (hall, mode_busy) = (c("hall"), c("Mode::Busy"));
    // SAFETY: a VM of ours; NUL-terminated paths; strings read before the
    // next call into the VM.
    unsafe {
        let vm = new_source(ROUTE, "route.rpl", rpl_linker_new());
        let (mut route, mut mode) = (0, 0);
        assert_eq!(
            rpl_vm_sensor(vm, c("route").as_ptr(), &mut route),
            RplStatus::Ok
        );
        assert_eq!(
            rpl_vm_sensor(vm, c("mode").as_ptr(), &mut mode),
            RplStatus::Ok
        );
        let set = |path: &str, v: RplValue| rpl_vm_set_sensor_at(vm, route, c(path).as_ptr(), v);
        assert_eq!(
            rpl_vm_set_sensor_len(vm, route, c("").as_ptr(), 2),
            RplStatus::Ok
        );
        assert_eq!(
            set("[0].name", value(RplType::String, 0, 0.0, name.as_ptr())),
            RplStatus::Ok
        );
        assert_eq!(
            set("[0].pos.x", value(RplType::Float, 0, 1.5, std::ptr::null())),
            RplStatus::Ok
        );
        assert_eq!(
            set("[1].pos.y", value(RplType::Float, 0, 2.5, std::ptr::null())),
            RplStatus::Ok
        );
        // One past the end appends; further is refused.
        assert_eq!(
            set("[2].name", value(RplType::String, 0, 0.0, hall.as_ptr())),
            RplStatus::Ok
        );
        assert_eq!(
            set("[4].name", value(RplType::String, 0, 0.0, hall.as_ptr())),
            RplStatus::Host
        );
        assert_eq!(
            set("[0].pos.x", value(RplType::Int, 3, 0.0, std::ptr::null())),
            RplStatus::Host
        );
        let mut err = [0 as c_char; 200];
        rpl_vm_last_error(vm, err.as_mut_ptr(), err.len());
        assert!(CStr::from_ptr(err.as_ptr())
            .to_string_lossy()
            .contains("takes a `float`"));
        assert_eq!(
            set("[0].speed", value(RplType::Float, 0, 1.0, std::ptr::null())),
            RplStatus::Host
        );
        assert_eq!(
            set("pos", value(RplType::Float, 0, 1.0, std::ptr::null())),
            RplStatus::BadArgument
        );
        // An enum by name, by `Mode::` name, or by number.
        let e =
            |s: *const c_char, i: i64| rpl_vm_set_sensor(vm, mode, value(RplType::Enum, i, 0.0, s));
        assert_eq!(e(bogus.as_ptr(), 0), RplStatus::Host);
        assert_eq!(e(std::ptr::null(), 2), RplStatus::Host);
        assert_eq!(e(mode_busy.as_ptr(), 0), RplStatus::Ok);
        assert_eq!(e(busy.as_ptr(), 0), RplStatus::Ok);
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);

        let mut v = value(RplType::Unit, 0, 0.0, std::ptr::null());
        let read = |path: &str, v: &mut RplValue| rpl_vm_read(vm, c(path).as_ptr(), v);
        assert_eq!(read("stops", &mut v), RplStatus::Ok);
        assert_eq!(v.i, 3);
        assert_eq!(read("last.name", &mut v), RplStatus::Ok);
        assert_eq!(CStr::from_ptr(v.s).to_str(), Ok("hall"));
        assert_eq!(read("route[0].pos.x", &mut v), RplStatus::Ok);
        assert_eq!((v.ty, v.f), (RplType::Float as i32, 1.5));
        assert_eq!(read("route[1].pos.y", &mut v), RplStatus::Ok);
        assert_eq!(v.f, 2.5);
        assert_eq!(read("route[0].name", &mut v), RplStatus::Ok);
        assert_eq!(CStr::from_ptr(v.s).to_str(), Ok("dock"));
        assert_eq!(read("m", &mut v), RplStatus::Ok);
        assert_eq!((v.ty, v.i), (RplType::Enum as i32, 1));
        assert_eq!(CStr::from_ptr(v.s).to_str(), Ok("Busy"));
        assert_eq!(rpl_vm_global(vm, c("m").as_ptr(), &mut v), RplStatus::Ok);
        assert_eq!(v.ty, RplType::Enum as i32);
        let mut n = 0usize;
        assert_eq!(rpl_vm_len(vm, c("route").as_ptr(), &mut n), RplStatus::Ok);
        assert_eq!(n, 3);
        assert_eq!(rpl_vm_len(vm, c("stops").as_ptr(), &mut n), RplStatus::Host);
        // Paths that do not fit, each a status with a message.
        assert_eq!(read("route", &mut v), RplStatus::Host);
        assert_eq!(read("route[3].name", &mut v), RplStatus::Host);
        assert_eq!(read("route[9]", &mut v), RplStatus::Host);
        assert_eq!(read("last.where", &mut v), RplStatus::Host);
        rpl_vm_last_error(vm, err.as_mut_ptr(), err.len());
        assert!(
            CStr::from_ptr(err.as_ptr())
                .to_string_lossy()
                .contains("`Stop` has no field `where` (it has name, pos)"),
            "{:?}",
            CStr::from_ptr(err.as_ptr())
        );
        assert_eq!(read("nope.x", &mut v), RplStatus::Host);
        assert_eq!(read("route[", &mut v), RplStatus::BadArgument);
        assert_eq!(
            rpl_vm_read(vm, std::ptr::null(), &mut v),
            RplStatus::BadArgument
        );
        assert_eq!(
            rpl_vm_read(vm, c("m").as_ptr(), std::ptr::null_mut()),
            RplStatus::BadArgument
        );
        // Shrinking a list.
        assert_eq!(
            rpl_vm_set_sensor_len(vm, route, c("").as_ptr(), 1),
            RplStatus::Ok
        );
        assert_eq!(
            rpl_vm_set_sensor_len(vm, route, c("").as_ptr(), 5),
            RplStatus::Host
        );
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
        assert_eq!(read("stops", &mut v), RplStatus::Ok);
        assert_eq!(v.i, 1);
        rpl_vm_free(vm);
    }
}

#[test]
fn an_event_with_record_and_list_values_is_injected_by_path() {
    const GO: &str = "type Point = { x: float, y: float };
        @Go (name: string, route: [Point; 3], n: int);
        var got: string = \"\"; var last_y: float = 0.0; var count: int = 0; var k: int = 0;
        #@Go(name, route, n) { got = name; count = route.len(); last_y = route[route.len() - 1].y; k = n; }";
    let (dock, paths) = (
        c("dock"),
        [c("name"), c("route[0].x"), c("route[1].y"), c("n")],
    );
    let ptrs: Vec<*const c_char> = paths.iter().map(|p| p.as_ptr()).collect();
    let vals = [
        RplValue {
            ty: RplType::String as i32,
            i: 0,
            f: 0.0,
            s: dock.as_ptr(),
        },
        RplValue {
            ty: RplType::Float as i32,
            i: 0,
            f: 1.0,
            s: std::ptr::null(),
        },
        RplValue {
            ty: RplType::Float as i32,
            i: 0,
            f: 2.5,
            s: std::ptr::null(),
        },
        RplValue {
            ty: RplType::Int as i32,
            i: 7,
            f: 0.0,
            s: std::ptr::null(),
        },
    ];
    // SAFETY: a VM of ours; `n` paths and values of ours; strings read
    // before the next call.
    unsafe {
        let vm = new_source(GO, "go.rpl", rpl_linker_new());
        let mut go = 0;
        assert_eq!(rpl_vm_event(vm, c("Go").as_ptr(), &mut go), RplStatus::Ok);
        assert_eq!(
            rpl_vm_inject_at(vm, go, ptrs.as_ptr(), vals.as_ptr(), 4),
            RplStatus::Ok
        );
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
        let mut v = RplValue {
            ty: -1,
            i: 0,
            f: 0.0,
            s: std::ptr::null(),
        };
        assert_eq!(rpl_vm_global(vm, c("got").as_ptr(), &mut v), RplStatus::Ok);
        assert_eq!(CStr::from_ptr(v.s).to_str(), Ok("dock"));
        assert_eq!(
            rpl_vm_global(vm, c("count").as_ptr(), &mut v),
            RplStatus::Ok
        );
        assert_eq!(v.i, 2);
        assert_eq!(
            rpl_vm_global(vm, c("last_y").as_ptr(), &mut v),
            RplStatus::Ok
        );
        assert_eq!(v.f, 2.5);
        assert_eq!(rpl_vm_global(vm, c("k").as_ptr(), &mut v), RplStatus::Ok);
        assert_eq!(v.i, 7);
        // No values at all: every one its zero (an empty route, which the
        // handler's index faults on; the tick goes on).
        assert_eq!(
            rpl_vm_inject_at(vm, go, std::ptr::null(), std::ptr::null(), 0),
            RplStatus::Ok
        );
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
        // Misuse: an unknown value, a leaf of the wrong type, null arrays.
        let bad = [c("speed")];
        let bp: Vec<*const c_char> = bad.iter().map(|p| p.as_ptr()).collect();
        assert_eq!(
            rpl_vm_inject_at(vm, go, bp.as_ptr(), vals.as_ptr(), 1),
            RplStatus::Host
        );
        let mut err = [0 as c_char; 200];
        rpl_vm_last_error(vm, err.as_mut_ptr(), err.len());
        assert!(
            CStr::from_ptr(err.as_ptr())
                .to_string_lossy()
                .contains("@Go has no value `speed` (it has name, route, n)"),
            "{:?}",
            CStr::from_ptr(err.as_ptr())
        );
        assert_eq!(
            rpl_vm_inject_at(vm, go, ptrs[1..].as_ptr(), vals.as_ptr(), 1),
            RplStatus::Host
        );
        assert_eq!(
            rpl_vm_inject_at(vm, go, std::ptr::null(), vals.as_ptr(), 1),
            RplStatus::BadArgument
        );
        assert_eq!(
            rpl_vm_inject_at(vm, 99, ptrs.as_ptr(), vals.as_ptr(), 1),
            RplStatus::Host
        );
        rpl_vm_free(vm);
    }
}
