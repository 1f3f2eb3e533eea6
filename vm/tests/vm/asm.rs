//! Tests as data: every `vm/tests/asm/*.rplasm` file is a list of cases,
//! each a listing (assembled on top of `prelude.rplasm`) with the
//! outcomes it must have written under it as `; verb: expected` lines.
//! `RPL_BLESS=1 cargo test -p rpl-vm --test vm asm::` rewrites the expected
//! side from what ran. The verbs:
//!
//! - `; verify: ok` or `; verify: Rule at fnF pc P`: what the verifier says
//!   (a case with runs and no `verify` line must verify);
//! - `; run (ARGS): OUTCOME`, `; run with fuel N (ARGS): OUTCOME`: a fresh
//!   instance runs fn0 on ARGS (constants as the listing writes them);
//! - `; run again (ARGS): OUTCOME`: a new thread on fn0 in the same
//!   instance (its globals, sites and so on), its effects cleared first;
//! - `; resume: …`, `; resume with fuel N: …`, `; complete VALUE: …`,
//!   `; time out VALUE: …`: the same thread goes on;
//! - `; fuel left: N`, `; global gN: VALUE`, `; emitted: …`, `; fired: …`,
//!   `; ops: …`, `; sites: …`, `; logs: …`: the state after the last run.
//!
//! Bounds: like `common::module`, a case's declared bounds are replaced by
//! the computed ones where the module has them, unless it says
//! `; keep bounds`.
//!
//! Also here: every compiled example, corpus and conformance program
//! assembles back from its own listing to the same module.

use rpl_bytecode::asm::{assemble, constants};
use rpl_bytecode::disasm::disassemble;
use rpl_bytecode::module::{Const, Module};
use rpl_bytecode::Value;
use rpl_vm::{verify, Instance, Limits, Linker, Op, Outcome, Thread};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/asm")
}

/// A value as the expectations write it.
fn show(v: &Value) -> String {
    match v {
        Value::Int(i) => format!("int {i}"),
        Value::Float(x) => format!("float {x:?}"),
        Value::Str(s) => format!("string {:?}", s.as_str()),
        Value::Agg(a) => {
            let items: Vec<String> = a.items().iter().map(show).collect();
            format!("[{}]", items.join(", "))
        }
    }
}

fn show_all(vs: &[Value]) -> String {
    let v: Vec<String> = vs.iter().map(show).collect();
    format!("[{}]", v.join(", "))
}

fn outcome(o: &Outcome) -> String {
    match o {
        Outcome::Finished(None) => "none".into(),
        Outcome::Finished(Some(v)) => show(v),
        Outcome::Wait(us) => format!("wait {us}"),
        Outcome::WaitTick => "wait tick".into(),
        Outcome::WaitSensor(s) => format!("wait sensor {s}"),
        Outcome::Async {
            ext,
            args,
            within_us,
        } => {
            let mut s = format!("async x{ext} {}", show_all(args));
            if let Some(w) = within_us {
                let _ = write!(s, " within {w}");
            }
            s
        }
        Outcome::OutOfFuel => "out of fuel".into(),
        Outcome::Paused => "paused".into(),
        Outcome::Faulted(f) => format!("fault {} at fn{} pc {}", f.kind, f.func, f.pc),
    }
}

fn linker() -> Linker {
    let mut l = Linker::new();
    l.func(
        "ext",
        &[rpl_bytecode::Type::Int],
        rpl_bytecode::Type::Int,
        |a| match a {
            [Value::Int(x)] if *x >= 0 => Ok(Value::Int(x * 10)),
            _ => Err("negative".into()),
        },
    );
    l.async_func("aext", &[rpl_bytecode::Type::Int], rpl_bytecode::Type::Int);
    l.allow_missing = true;
    l
}

struct Run {
    vm: Instance,
    thread: Thread,
    fuel: u64,
}

struct Case {
    name: String,
    /// The file's line where the case starts (its `===` line), from 1.
    first: usize,
    lines: Vec<String>,
}

/// One `; verb: expected` line.
struct Expect {
    line: usize,
    verb: String,
    want: String,
}

fn cases(text: &str) -> Vec<Case> {
    let mut out: Vec<Case> = Vec::new();
    for (i, l) in text.lines().enumerate() {
        if let Some(name) = l.strip_prefix("=== ") {
            out.push(Case {
                name: name.trim().to_string(),
                first: i + 1,
                lines: Vec::new(),
            });
        } else if let Some(c) = out.last_mut() {
            c.lines.push(l.to_string());
        }
    }
    out
}

const VERBS: [&str; 13] = [
    "verify",
    "run",
    "resume",
    "complete",
    "time out",
    "fuel left",
    "global",
    "emitted",
    "fired",
    "ops",
    "sites",
    "logs",
    "keep bounds",
];

fn expectations(c: &Case) -> Vec<Expect> {
    let mut out = Vec::new();
    for (i, l) in c.lines.iter().enumerate() {
        let Some(rest) = l.strip_prefix("; ") else {
            continue;
        };
        // A verb is a whole word (`; globals` is a section title).
        let is_verb = |v: &&str| {
            rest.strip_prefix(*v)
                .is_some_and(|r| r.is_empty() || r.starts_with([' ', ':']))
        };
        if !VERBS.iter().any(is_verb) {
            continue;
        }
        // The expected side is after the last `: ` outside quotes and
        // brackets of the verb's own part: verbs' arguments never hold
        // `): ` or end in `:`, so the first `: ` after the verb's head is it.
        let head_end = match rest.find("): ") {
            Some(k) if rest.starts_with("run") => k + 1,
            _ => rest.find(": ").unwrap_or(rest.len()),
        };
        let (verb, want) = rest.split_at(head_end);
        out.push(Expect {
            line: c.first + 1 + i,
            verb: verb.to_string(),
            want: want.strip_prefix(": ").unwrap_or(want).to_string(),
        });
    }
    out
}

fn values(m: &Module, text: &str) -> Result<Vec<Value>, String> {
    Ok(constants(text)?
        .iter()
        .map(|c: &Const| c.value(&m.types))
        .collect())
}

/// Runs one case; returns (line, expected, actual) for each expectation.
fn run_case(prelude: &str, c: &Case) -> Result<Vec<(usize, String, String)>, String> {
    let text = format!("{prelude}\n{}", c.lines.join("\n"));
    let mut m = assemble(&text).map_err(|e| {
        // Name the line in the case file, not in prelude + case.
        let pl = prelude.lines().count() + 1;
        match e.line.checked_sub(pl + 1) {
            Some(k) => format!("line {}: {}", c.first + 1 + k, e.message),
            None => format!("prelude line {}: {}", e.line, e.message),
        }
    })?;
    let exp = expectations(c);
    if !exp.iter().any(|e| e.verb == "keep bounds") {
        if let Ok(bounds) = rpl_bytecode::bound::compute_all(&m) {
            for (f, b) in m.funcs.iter_mut().zip(bounds) {
                f.bound = b;
            }
        }
    }
    let verified = verify(m.clone());
    let mut results = Vec::new();
    let mut run: Option<Run> = None;
    for e in &exp {
        let verb = e.verb.as_str();
        let got = if verb == "keep bounds" {
            continue;
        } else if verb == "verify" {
            match &verified {
                Ok(_) => "ok".to_string(),
                Err(err) => {
                    let mut s = format!("{:?}", err.rule);
                    if let Some(f) = err.func {
                        let _ = write!(s, " at fn{f}");
                    }
                    if let Some(pc) = err.pc {
                        let _ = write!(s, " pc {pc}");
                    }
                    s
                }
            }
        } else if let Some(args) = verb.strip_prefix("run again ") {
            let r = run
                .as_mut()
                .ok_or_else(|| format!("line {}: `run again` before a run", e.line))?;
            let args = args
                .trim()
                .strip_prefix('(')
                .and_then(|a| a.strip_suffix(')'))
                .ok_or_else(|| format!("line {}: `run again (ARGS)`", e.line))?;
            let args = values(&m, args).map_err(|x| format!("line {}: {x}", e.line))?;
            r.vm.clear_effects();
            r.thread = Thread::new(r.vm.program(), 0, &args)
                .map_err(|x| format!("line {}: thread: {x}", e.line))?;
            r.fuel = 1000;
            let o = r.vm.run(&mut r.thread, &mut r.fuel);
            outcome(&o)
        } else if let Some(rest) = verb.strip_prefix("run") {
            let v = verified
                .clone()
                .map_err(|err| format!("line {}: the case does not verify: {err}", e.line))?;
            let (fuel, args) = match rest.trim().strip_prefix("with fuel ") {
                Some(r) => {
                    let (n, a) = r.split_once(' ').ok_or("`run with fuel N (ARGS)`")?;
                    (n.parse().map_err(|_| "a bad fuel")?, a)
                }
                None => (1000, rest.trim()),
            };
            let args = args
                .trim()
                .strip_prefix('(')
                .and_then(|a| a.strip_suffix(')'))
                .ok_or_else(|| format!("line {}: `run (ARGS)`", e.line))?;
            let args = values(&m, args).map_err(|x| format!("line {}: {x}", e.line))?;
            let mut vm = Instance::new(v, linker(), Limits::default())
                .map_err(|x| format!("line {}: links: {x}", e.line))?;
            vm.set_sensor(0, Value::Float(0.75))
                .map_err(|x| format!("line {}: sensor 0: {x}", e.line))?;
            let thread = Thread::new(vm.program(), 0, &args)
                .map_err(|x| format!("line {}: thread: {x}", e.line))?;
            let mut r = Run { vm, thread, fuel };
            let o = r.vm.run(&mut r.thread, &mut r.fuel);
            let s = outcome(&o);
            run = Some(r);
            s
        } else {
            let r = run
                .as_mut()
                .ok_or_else(|| format!("line {}: `{verb}` before a run", e.line))?;
            let go_on = |r: &mut Run, fuel: Option<u64>| {
                if let Some(f) = fuel {
                    r.fuel = f;
                } else {
                    r.fuel = 1000;
                }
                r.vm.run(&mut r.thread, &mut r.fuel)
            };
            if let Some(rest) = verb.strip_prefix("resume") {
                let fuel = match rest.trim().strip_prefix("with fuel ") {
                    Some(n) => Some(n.trim().parse().map_err(|_| "a bad fuel")?),
                    None => None,
                };
                let o = go_on(r, fuel);
                outcome(&o)
            } else if let Some(v) = verb.strip_prefix("complete ") {
                let v = values(&m, v)?.pop().ok_or("`complete VALUE`")?;
                r.thread.complete_async(v);
                let o = go_on(r, None);
                outcome(&o)
            } else if let Some(v) = verb.strip_prefix("time out ") {
                let v = values(&m, v)?.pop().ok_or("`time out VALUE`")?;
                r.thread.time_out_async(v);
                let o = go_on(r, None);
                outcome(&o)
            } else if verb == "fuel left" {
                r.fuel.to_string()
            } else if let Some(g) = verb.strip_prefix("global g") {
                let g: usize = g.trim().parse().map_err(|_| "`global gN`")?;
                r.vm.globals().get(g).map_or("none".into(), show)
            } else if verb == "emitted" {
                let v: Vec<String> =
                    r.vm.effects()
                        .emitted
                        .iter()
                        .map(|(e, a)| format!("@{e} {}", show_all(a)))
                        .collect();
                if v.is_empty() {
                    "none".into()
                } else {
                    v.join("; ")
                }
            } else if verb == "fired" {
                match &r.vm.effects().fired {
                    Some((e, a)) => format!("@{e} {}", show_all(a)),
                    None => "none".into(),
                }
            } else if verb == "ops" {
                let v: Vec<String> =
                    r.vm.effects()
                        .ops
                        .iter()
                        .map(|op| match op {
                            Op::Join(b, a) => format!("join ${b} {}", show_all(a)),
                            Op::Suspend(b) => format!("suspend ${b}"),
                            Op::Resume(b) => format!("resume ${b}"),
                            Op::Quit(b) => format!("quit ${b}"),
                            Op::Restart(b, a) => format!("restart ${b} {}", show_all(a)),
                        })
                        .collect();
                if v.is_empty() {
                    "none".into()
                } else {
                    v.join("; ")
                }
            } else if verb == "sites" {
                format!("{:?}", r.vm.sites())
            } else if verb == "logs" {
                format!("{:?}", r.vm.logs())
            } else {
                return Err(format!("line {}: unknown verb `{verb}`", e.line));
            }
        };
        results.push((e.line, e.want.clone(), got));
    }
    Ok(results)
}

fn files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir())
        .expect("vm/tests/asm")
        .map(|e| e.expect("entry").path())
        .filter(|p| {
            p.extension().is_some_and(|e| e == "rplasm")
                && p.file_name().is_some_and(|n| n != "prelude.rplasm")
        })
        .collect();
    v.sort();
    v
}

#[test]
fn every_rplasm_case_has_its_written_outcomes() {
    let prelude = std::fs::read_to_string(dir().join("prelude.rplasm")).expect("prelude");
    let bless = std::env::var_os("RPL_BLESS").is_some();
    let mut failures = Vec::new();
    let mut count = 0;
    for path in files() {
        let text = std::fs::read_to_string(&path).expect("read");
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let name = path
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        for c in cases(&text) {
            count += 1;
            match run_case(&prelude, &c) {
                Err(e) => failures.push(format!("{name} `{}`: {e}", c.name)),
                Ok(results) => {
                    if results.is_empty() {
                        failures.push(format!("{name} `{}`: no expectations", c.name));
                    }
                    for (line, want, got) in results {
                        if want != got {
                            if bless {
                                let l = &mut lines[line - 1];
                                let cut = l.len() - want.len();
                                l.truncate(cut);
                                l.push_str(&got);
                            } else {
                                failures.push(format!(
                                    "{name}:{line} `{}`\n    expected: {want}\n    actual:   {got}",
                                    c.name
                                ));
                            }
                        }
                    }
                }
            }
        }
        if bless {
            std::fs::write(&path, lines.join("\n") + "\n").expect("bless");
        }
    }
    assert!(count > 0, "no cases found in {}", dir().display());
    assert!(
        failures.is_empty(),
        "{} of {count} cases differ (RPL_BLESS=1 to accept):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The mnemonics the cases run (in a fn0 of a case with at least one
/// expectation), for `instructions.rs`'s coverage check.
pub fn mnemonics_in_cases() -> Vec<String> {
    let mut out = Vec::new();
    for path in files() {
        let text = std::fs::read_to_string(&path).expect("read");
        for c in cases(&text) {
            if expectations(&c).is_empty() {
                continue;
            }
            for l in &c.lines {
                let mut w = l.split_whitespace();
                if w.next()
                    .is_some_and(|pc| pc.len() == 4 && pc.parse::<u32>().is_ok())
                {
                    let mut m = w.next().unwrap_or("");
                    if m.starts_with('L') && m[1..].parse::<u32>().is_ok() {
                        m = w.next().unwrap_or("");
                    }
                    out.push(m.to_string());
                }
            }
        }
    }
    out
}

#[test]
fn the_cases_run_every_opcode() {
    let used = mnemonics_in_cases();
    let missing: Vec<&str> = rpl_bytecode::instr::OPS
        .iter()
        .map(|o| o.name)
        .filter(|n| !used.iter().any(|u| u == n))
        .collect();
    assert!(missing.is_empty(), "no .rplasm case runs {missing:?}");
}

/// Every program the repository compiles comes back from its listing: the
/// listing says everything the module holds, and the assembler reads it.
#[test]
fn every_compiled_program_round_trips_through_its_listing() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut n = 0;
    for sub in ["examples", "tests/programs/ok", "spec/conformance"] {
        for p in crate::rpl_files::in_dir(&root.join(sub)) {
            let Ok((src, diags)) = rpl_compiler::sources::Sources::load_in(
                &p,
                std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")),
            ) else {
                continue;
            };
            let Ok(out) = rpl_compiler::compile_sources(&src, diags) else {
                continue;
            };
            let m = out.module;
            let listing = disassemble(&m);
            let back =
                assemble(&listing).unwrap_or_else(|e| panic!("{}: {e}\n{listing}", p.display()));
            assert_eq!(
                normalized(&back),
                normalized(&m),
                "{}: the listing assembles to another module",
                p.display()
            );
            n += 1;
        }
    }
    assert!(n >= 20, "only {n} programs compiled");
}

/// The module with each function's line table as the line of every pc
/// (the listing shows a line where it changes, so equal tables may be
/// written differently), as text (NaN constants compare equal).
fn normalized(m: &Module) -> String {
    let mut m = m.clone();
    for f in &mut m.funcs {
        f.lines = (0..f.code.len())
            .map(|pc| (pc as u32, f.line_at(pc).unwrap_or(0)))
            .collect();
    }
    format!("{m:?}")
}
