//! How a C host configures a VM: an `RplConfig` with the period, the
//! start time of day, the seed and the limits by name, each checked when
//! it is set; and the message of the last failure of a call that has no
//! VM to keep it (`rpl_last_error`).

use crate::{guard, text, write_c, RplStatus};
use rpl_vm::Config;
use std::cell::RefCell;
use std::ffi::c_char;

thread_local! {
    /// The message of this thread's last failed call that has no VM: the
    /// `rpl_vm_new_*` constructors, `rpl_config_*`, `rpl_check`.
    static LAST: RefCell<String> = const { RefCell::new(String::new()) };
}

/// Keeps `msg` for `rpl_last_error`.
pub(crate) fn set_last(msg: &str) {
    LAST.with(|l| {
        let mut l = l.borrow_mut();
        l.clear();
        l.push_str(msg);
    });
}

/// Copies the message of this thread's last failed call that has no VM
/// (a constructor, a config setter, `rpl_check`) into `buf`, truncated
/// and NUL-terminated, and returns the bytes it needs with its NUL, so
/// that a call with `len` 0 asks the size: `snprintf`'s convention.
/// A VM's own failures are in `rpl_vm_last_error`.
///
/// # Safety
/// `buf` is null or `len` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn rpl_last_error(buf: *mut c_char, len: usize) -> usize {
    LAST.with(|l| {
        let l = l.borrow();
        write_c(&l, buf, len);
        l.len() + 1
    })
}

/// A VM's configuration: `rpl_config_new` gives the defaults (10 ms a
/// tick, starting at 00:00, seed 0, the default limits).
pub struct RplConfig {
    pub(crate) config: Config,
}

/// A configuration with the defaults. Free it with `rpl_config_free`; the
/// `rpl_vm_new_*_config` constructors read it and do not take it.
#[no_mangle]
pub extern "C" fn rpl_config_new() -> *mut RplConfig {
    Box::into_raw(Box::new(RplConfig {
        config: Config::default(),
    }))
}

/// Frees a configuration.
///
/// # Safety
/// `c` is null or came from `rpl_config_new` and was not freed.
#[no_mangle]
pub unsafe extern "C" fn rpl_config_free(c: *mut RplConfig) {
    if !c.is_null() {
        // SAFETY: a live box, by the contract.
        drop(unsafe { Box::from_raw(c) });
    }
}

/// Applies `set` to `c`'s configuration and keeps it only if the whole
/// configuration is then in range (`Config::check`).
///
/// # Safety
/// `c` is null or live.
unsafe fn set(c: *mut RplConfig, f: impl FnOnce(&mut Config) -> Result<(), String>) -> RplStatus {
    guard(|| {
        // SAFETY: null or live, by the contract.
        let Some(c) = (unsafe { c.as_mut() }) else {
            set_last("a null configuration");
            return RplStatus::BadArgument;
        };
        let mut next = c.config.clone();
        match f(&mut next).and_then(|()| next.check()) {
            Ok(()) => {
                c.config = next;
                RplStatus::Ok
            }
            Err(m) => {
                set_last(&m);
                RplStatus::BadArgument
            }
        }
    })
}

/// The tick period, in microseconds (at least 1).
///
/// # Safety
/// `c` is null or live.
#[no_mangle]
pub unsafe extern "C" fn rpl_config_set_period_us(c: *mut RplConfig, period_us: i64) -> RplStatus {
    // SAFETY: by the contract.
    unsafe {
        set(c, |k| {
            k.period_us = period_us;
            Ok(())
        })
    }
}

/// The clock at tick 0, in microseconds since midnight (below 24 h).
///
/// # Safety
/// `c` is null or live.
#[no_mangle]
pub unsafe extern "C" fn rpl_config_set_start_us(c: *mut RplConfig, start_us: i64) -> RplStatus {
    // SAFETY: by the contract.
    unsafe {
        set(c, |k| {
            k.start_us = start_us;
            Ok(())
        })
    }
}

/// The seed of `random()`.
///
/// # Safety
/// `c` is null or live.
#[no_mangle]
pub unsafe extern "C" fn rpl_config_set_seed(c: *mut RplConfig, seed: u64) -> RplStatus {
    // SAFETY: by the contract.
    unsafe {
        set(c, |k| {
            k.seed = seed;
            Ok(())
        })
    }
}

/// Sets the limit named `key` (NUL-terminated) to `n`. The names are a
/// scenario's `[limits]` keys: `threads`, `budget`, `slice`,
/// `string_bytes`, `queued_events`, `bounded_budget`, `log_bytes`,
/// `memory_bytes`. An unknown name or a value out of range is
/// `RPL_BAD_ARGUMENT`, with the message in `rpl_last_error`.
///
/// # Safety
/// `c` is null or live; `key` is null or NUL-terminated.
#[no_mangle]
pub unsafe extern "C" fn rpl_config_set_limit(
    c: *mut RplConfig,
    key: *const c_char,
    n: u64,
) -> RplStatus {
    // SAFETY: null or NUL-terminated, by the contract.
    let key = unsafe { text(key) };
    // SAFETY: by the contract.
    unsafe {
        set(c, |k| {
            let key = key.ok_or("a null or non-UTF-8 limit name")?;
            if k.set_limit(key, n) {
                Ok(())
            } else {
                Err(format!(
                    "no limit is named `{key}` (the limits are {})",
                    Config::LIMIT_KEYS.join(", ")
                ))
            }
        })
    }
}
