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

fn vm_with(user: *mut f64) -> *mut RplVm {
    let l = rpl_linker_new();
    let p = [RplType::Float];
    let mut vm = std::ptr::null_mut();
    let mut err = [0 as c_char; 512];
    // SAFETY: live linker, NUL-terminated strings, buffers of their sizes.
    unsafe {
        assert_eq!(
            rpl_linker_func(
                l,
                c("drive").as_ptr(),
                p.as_ptr(),
                1,
                RplType::Bool as i32,
                Some(add_speed),
                user.cast()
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
        let s = rpl_vm_new_source(
            c(SRC).as_ptr(),
            c("t.rpl").as_ptr(),
            l,
            10_000,
            &mut vm,
            err.as_mut_ptr(),
            err.len(),
        );
        assert_eq!(s, RplStatus::Ok, "{:?}", CStr::from_ptr(err.as_ptr()));
    }
    vm
}

#[test]
fn a_c_host_links_ticks_and_completes() {
    let mut speed = 0.0f64;
    let vm = vm_with(&mut speed);
    // SAFETY: `vm` is live until freed at the end; out pointers are ours.
    unsafe {
        let mut go = 0;
        assert_eq!(rpl_vm_event(vm, c("Go").as_ptr(), &mut go), RplStatus::Ok);
        let v = RplValue {
            ty: RplType::Float as i32,
            i: 0,
            f: 0.5,
            s: std::ptr::null(),
        };
        assert_eq!(rpl_vm_inject(vm, go, &v, 1), RplStatus::Ok);
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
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
            rpl_vm_cancelled(vm, 0, &mut t),
            RplStatus::BadArgument,
            "no tick yet"
        );
        // A failing callback faults its behaviour: the VM goes on.
        let mut go = 0;
        rpl_vm_event(vm, c("Go").as_ptr(), &mut go);
        let neg = RplValue {
            ty: RplType::Float as i32,
            i: 0,
            f: -1.0,
            s: std::ptr::null(),
        };
        assert_eq!(rpl_vm_inject(vm, go, &neg, 1), RplStatus::Ok);
        assert_eq!(rpl_vm_tick(vm), RplStatus::Ok);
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
