//! The execution workloads, in RPL, Lua 5.4 and Rhai, shared by the
//! criterion bench (`benches/execute.rs`) and the callgrind driver
//! (`examples/vm_workloads.rs`).
#![allow(dead_code)]

use rpl::{Config, Instance, Limits, Linker, TickInputs, Type, Value, Vm};
use rpl_vm::{Outcome, Thread};

pub const RPL_SRC: &str = r#"
extern fn inc(x: int) -> int;
fn fib(n: int) -> int { if n < 2 { return n; } return fib(n - 1) + fib(n - 2); }
fn sum_loop(n: int) -> int { let s = 0; for i in 0..n { s += i; } return s; }
fn host_calls(n: int) -> int { let s = 0; for i in 0..n { s = inc(s); } return s; }
type Wp = { x: float, y: float };
fn waypoints(n: int) -> int {
    let route: [Wp; 16] = [];
    for i in 0..16 { route.push(Wp { x: float(i), y: float(i * 2) }); }
    let total = 0.0;
    for k in 0..n { let w = route[k % 16]; total += w.x * 0.5 + w.y; }
    return int(total);
}
fn formatting(n: int) -> int {
    let total = 0;
    for i in 0..n { total += len(format("lap {} at {:.2}", i, float(i) * 0.25)); }
    return total;
}
// The performance issue's workloads: a state machine, a PID step, sqrt and
// sin, string building and small calls, the same work as the Lua below.
fn machine(n: int) -> int {
    let s = 0;
    let count = 0;
    for i in 0..n {
        if s == 0 {
            if i % 3 == 0 { s = 1; }
        } else if s == 1 {
            count += 1;
            if count % 5 == 0 { s = 2; }
        } else if s == 2 {
            s = 3;
        } else {
            s = 0;
        }
    }
    return count;
}
fn pid(n: int) -> int {
    let kp = 0.8;
    let ki = 0.1;
    let kd = 0.05;
    let x = 0.0;
    let integral = 0.0;
    let prev = 0.0;
    for i in 0..n {
        let e = 1.0 - x;
        integral += e * 0.01;
        let d = (e - prev) / 0.01;
        x += (kp * e + ki * integral + kd * d) * 0.01;
        prev = e;
    }
    return int(x * 1000000.0);
}
fn trig(n: int) -> int {
    let total = 0.0;
    for i in 0..n { let x = float(i) * 0.001; total += sqrt(x) + sin(x); }
    return int(total);
}
fn strings(n: int) -> int {
    let total = 0;
    for i in 0..n { total += len("id-" + string(i) + "-ok"); }
    return total;
}
fn add3(a: int, b: int, c: int) -> int { return a + b + c; }
fn small_calls(n: int) -> int {
    let s = 0;
    for i in 0..n { s = add3(s, i, 1) % 1000003; }
    return s;
}
// The review's workloads (issue 35): a nearest-of-16-poses scan, an enum
// `match` machine, a 3-float log line, and `format` of a value that is not
// an exact decimal.
type Pose = { x: float, y: float };
fn nearest(n: int) -> int {
    let poses: [Pose; 16] = [];
    for i in 0..16 { poses.push(Pose { x: float(i) * 1.5, y: float(15 - i) * 0.5 }); }
    let hits = 0;
    for k in 0..n {
        let px = float(k % 7);
        let py = float(k % 5);
        let best = 0;
        let bd = 1000000000.0;
        for i in 0..16 {
            let p = poses[i];
            let dx = p.x - px;
            let dy = p.y - py;
            let d = dx * dx + dy * dy;
            if d < bd { bd = d; best = i; }
        }
        hits += best;
    }
    return hits;
}
enum Mode { Idle, Seek, Grab, Home }
fn machine_enum(n: int) -> int {
    let m = Mode::Idle;
    let count = 0;
    for i in 0..n {
        match m {
            Mode::Idle => { if i % 3 == 0 { m = Mode::Seek; } }
            Mode::Seek => { count += 1; if count % 5 == 0 { m = Mode::Grab; } }
            Mode::Grab => { m = Mode::Home; }
            Mode::Home => { m = Mode::Idle; }
        }
    }
    return count;
}
fn log3(n: int) -> int {
    let total = 0;
    for i in 0..n {
        let x = float(i) * 0.001;
        total += len(format("pose {:.3} {:.3} {:.3}", x, x * 2.0, x + 0.5));
    }
    return total;
}
fn formatting2(n: int) -> int {
    let total = 0;
    for i in 0..n { total += len(format("lap {} at {:.2}", i, float(i) * 0.001)); }
    return total;
}
@Never;
$Yielder { loop { wait until false; } }
#@Never { join $Yielder; }
"#;

pub const LUA_SRC: &str = r#"
function fib(n) if n < 2 then return n end return fib(n - 1) + fib(n - 2) end
function sum_loop(n) local s = 0 for i = 0, n - 1 do s = s + i end return s end
function host_calls(n) local s = 0 for i = 0, n - 1 do s = inc(s) end return s end
function waypoints(n)
  local route = {}
  for i = 0, 15 do route[i + 1] = { x = i + 0.0, y = i * 2.0 } end
  local total = 0.0
  for k = 0, n - 1 do local w = route[k % 16 + 1] total = total + w.x * 0.5 + w.y end
  return math.floor(total)
end
function formatting(n)
  local total = 0
  for i = 0, n - 1 do total = total + #string.format("lap %d at %.2f", i, i * 0.25) end
  return total
end
function machine(n)
  local s, count = 0, 0
  for i = 0, n - 1 do
    if s == 0 then
      if i % 3 == 0 then s = 1 end
    elseif s == 1 then
      count = count + 1
      if count % 5 == 0 then s = 2 end
    elseif s == 2 then
      s = 3
    else
      s = 0
    end
  end
  return count
end
function pid(n)
  local kp, ki, kd = 0.8, 0.1, 0.05
  local x, integral, prev = 0.0, 0.0, 0.0
  for i = 0, n - 1 do
    local e = 1.0 - x
    integral = integral + e * 0.01
    local d = (e - prev) / 0.01
    x = x + (kp * e + ki * integral + kd * d) * 0.01
    prev = e
  end
  return math.floor(x * 1000000.0)
end
function trig(n)
  local total = 0.0
  for i = 0, n - 1 do local x = i * 0.001 total = total + math.sqrt(x) + math.sin(x) end
  return math.floor(total)
end
function strings(n)
  local total = 0
  for i = 0, n - 1 do total = total + #("id-" .. tostring(i) .. "-ok") end
  return total
end
function add3(a, b, c) return a + b + c end
function small_calls(n)
  local s = 0
  for i = 0, n - 1 do s = add3(s, i, 1) % 1000003 end
  return s
end
function nearest(n)
  local poses = {}
  for i = 0, 15 do poses[i + 1] = { x = i * 1.5, y = (15 - i) * 0.5 } end
  local hits = 0
  for k = 0, n - 1 do
    local px, py = (k % 7) + 0.0, (k % 5) + 0.0
    local best, bd = 0, 1000000000.0
    for i = 0, 15 do
      local p = poses[i + 1]
      local dx, dy = p.x - px, p.y - py
      local d = dx * dx + dy * dy
      if d < bd then bd = d best = i end
    end
    hits = hits + best
  end
  return hits
end
local IDLE, SEEK, GRAB, HOME = 0, 1, 2, 3
function machine_enum(n)
  local m, count = IDLE, 0
  for i = 0, n - 1 do
    if m == IDLE then
      if i % 3 == 0 then m = SEEK end
    elseif m == SEEK then
      count = count + 1
      if count % 5 == 0 then m = GRAB end
    elseif m == GRAB then
      m = HOME
    else
      m = IDLE
    end
  end
  return count
end
function log3(n)
  local total = 0
  for i = 0, n - 1 do
    local x = i * 0.001
    total = total + #string.format("pose %.3f %.3f %.3f", x, x * 2.0, x + 0.5)
  end
  return total
end
function formatting2(n)
  local total = 0
  for i = 0, n - 1 do total = total + #string.format("lap %d at %.2f", i, i * 0.001) end
  return total
end
function switches(n)
  local a = coroutine.create(function() while true do coroutine.yield() end end)
  local b = coroutine.create(function() while true do coroutine.yield() end end)
  for i = 1, n do coroutine.resume(a) coroutine.resume(b) end
end
"#;

pub const RHAI_SRC: &str = r#"
fn fib(n) { if n < 2 { return n; } return fib(n - 1) + fib(n - 2); }
fn sum_loop(n) { let s = 0; for i in 0..n { s += i; } s }
fn host_calls(n) { let s = 0; for i in 0..n { s = inc(s); } s }
"#;

pub fn rpl_instance() -> Instance {
    let module = rpl::compile(RPL_SRC, "bench.rpl")
        .expect("bench program compiles")
        .module;
    let program = rpl::verify(module).expect("verifies");
    let mut l = Linker::new();
    l.func("inc", &[Type::Int], Type::Int, |a| match a {
        [Value::Int(x)] => Ok(Value::Int(x + 1)),
        _ => Err("bad argument".into()),
    });
    Instance::new(program, l, Limits::default()).expect("links")
}

/// The same program with `inc` as a typed closure (`Linker::func_wrap`);
/// `uncaught`: without catching host panics.
pub fn rpl_instance_typed(uncaught: bool) -> Instance {
    let module = rpl::compile(RPL_SRC, "bench.rpl")
        .expect("bench program compiles")
        .module;
    let program = rpl::verify(module).expect("verifies");
    let mut l = Linker::new();
    if uncaught {
        l.uncaught_panics();
    }
    l.func_wrap("inc", |x: i64| x + 1);
    Instance::new(program, l, Limits::default()).expect("links")
}

pub fn rpl_call(vm: &mut Instance, f: &str, n: i64) -> i64 {
    match vm.call(f, &[Value::Int(n)]) {
        Ok(Some(Value::Int(x))) => x,
        other => panic!("{f}({n}) gave {other:?}"),
    }
}

/// Two behaviour threads that yield every tick, resumed alternately:
/// `n` rounds are `2n` switches.
pub struct RplSwitch {
    vm: Instance,
    a: Thread,
    b: Thread,
}

impl RplSwitch {
    pub fn new() -> RplSwitch {
        let vm = rpl_instance();
        let body = vm.program().module().behaviours[0].body;
        let a = Thread::new(vm.program(), body, &[]).expect("thread");
        let b = Thread::new(vm.program(), body, &[]).expect("thread");
        RplSwitch { vm, a, b }
    }

    pub fn rounds(&mut self, n: u64) {
        for _ in 0..n {
            for t in [&mut self.a, &mut self.b] {
                let mut fuel = 100;
                let o = self.vm.run(t, &mut fuel);
                debug_assert_eq!(o, Outcome::WaitTick);
            }
        }
    }
}

impl Default for RplSwitch {
    fn default() -> Self {
        RplSwitch::new()
    }
}

pub fn lua() -> mlua::Lua {
    let lua = mlua::Lua::new();
    let inc = lua.create_function(|_, x: i64| Ok(x + 1)).expect("inc");
    lua.globals().set("inc", inc).expect("set inc");
    lua.load(LUA_SRC).exec().expect("lua program loads");
    lua
}

/// Lua with `inc` registered through Lua's own C API (what a C host does
/// with `lua_pushcfunction`), without mlua's callback layer: the peer of
/// an RPL extern, which the VM calls directly.
pub fn lua_c_api() -> mlua::Lua {
    unsafe extern "C-unwind" fn inc(l: *mut mlua::lua_State) -> std::ffi::c_int {
        // SAFETY: Lua calls a C function with its own state, the arguments
        // on its stack (one, an integer, in `host_calls`).
        unsafe {
            let x = mlua::ffi::lua_tointeger(l, 1);
            mlua::ffi::lua_pushinteger(l, x + 1);
        }
        1
    }
    let lua = mlua::Lua::new();
    // SAFETY: `inc` reads its one argument and pushes one result, as a
    // `lua_CFunction` must; it raises no Lua error.
    let f = unsafe { lua.create_c_function(inc) }.expect("inc");
    lua.globals().set("inc", f).expect("set inc");
    lua.load(LUA_SRC).exec().expect("lua program loads");
    lua
}

/// Two behaviours that yield every tick (`wait until false`), woken by
/// the scheduler: each `vm.tick` is two switches through arbitration, the
/// ready queue and the trace, what a real behaviour's wake costs.
pub fn scheduled_switches() -> Vm {
    let src = crowd("", 2, "loop { wait until false; }");
    started(&src, Config::default())
}

pub fn lua_call(lua: &mlua::Lua, f: &str, n: i64) -> i64 {
    let func: mlua::Function = lua.globals().get(f).expect("lua function");
    func.call::<i64>(n).expect("lua call")
}

pub fn lua_switches(lua: &mlua::Lua, n: i64) {
    let func: mlua::Function = lua.globals().get("switches").expect("switches");
    func.call::<()>(n).expect("lua switches");
}

pub fn rhai() -> (rhai::Engine, rhai::AST) {
    let mut engine = rhai::Engine::new();
    engine.register_fn("inc", |x: i64| x + 1);
    engine.set_max_call_levels(64);
    let ast = engine.compile(RHAI_SRC).expect("rhai program compiles");
    (engine, ast)
}

pub fn rhai_call(e: &(rhai::Engine, rhai::AST), f: &str, n: i64) -> i64 {
    let mut scope = rhai::Scope::new();
    e.0.call_fn::<i64>(&mut scope, &e.1, f, (n,))
        .expect("rhai call")
}

/// The workloads that are one call `f(n)` in both RPL and Lua, with the
/// `n` the benches use: (function, n).
pub const PAIRED: [(&str, i64); 9] = [
    ("machine", 1_000_000),
    ("machine_enum", 1_000_000),
    ("nearest", 100_000),
    ("log3", 100_000),
    ("formatting2", 100_000),
    ("pid", 1_000_000),
    ("trig", 1_000_000),
    ("strings", 100_000),
    ("small_calls", 1_000_000),
];

/// `prelude`, then `k` behaviours `$W0`, `$W1`, … with body `body`, all
/// joined by the rule on `@Go` (which `prelude` must not declare).
pub fn crowd(prelude: &str, k: usize, body: &str) -> String {
    let mut s = format!("{prelude}\n@Go;\n");
    for i in 0..k {
        s.push_str(&format!("$W{i} {{ {body} }}\n"));
    }
    s.push_str("#@Go {\n");
    for i in 0..k {
        s.push_str(&format!("join $W{i};\n"));
    }
    s.push_str("}\n");
    s
}

/// `k` behaviours waiting a day and a button whose press joins `$React`;
/// with `preemptor`, a `>>` rule is live as well (`@Go` starts it with the
/// crowd; its behaviour waits a day), over a rule that owns none of them.
pub fn press_crowd(k: usize, preemptor: bool) -> String {
    let mut prelude = String::from(
        "sensor button: bool;\n@Press [button] { when button { fire(); } }\n$React { }\n#@Press { join $React; }",
    );
    if preemptor {
        prelude.push_str(
            "\n@Other;\n$Siren { wait 24h; }\n$Quiet { wait 24h; }\n#(>>(Other)) @Go { join $Siren; }\n#@Other { join $Quiet; }",
        );
    }
    crowd(&prelude, k, "wait 24h;")
}

/// A VM of `src` (externs it lacks allowed) after the tick that raises
/// `@Go`, with room for all its behaviours.
pub fn started(src: &str, mut config: Config) -> Vm {
    let module = rpl::compile(src, "bench.rpl").expect("compiles").module;
    let program = rpl::verify(module).expect("verifies");
    let mut l = Linker::new();
    l.allow_missing = true;
    let n = program.module().behaviour_slots();
    config.limits.threads = config.limits.threads.max(n);
    let mut vm = Vm::new(program, l, config).expect("links");
    let go = vm.module().event("Go").expect("Go");
    vm.tick(&TickInputs {
        events: vec![(go, vec![])],
        ..TickInputs::default()
    })
    .expect("tick");
    vm
}

/// The config of `k` behaviours that each run every tick: a budget they
/// all fit in.
/// The fleet dispatcher of issue 36: `k` robot instances, one activation
/// of the order rule per robot and a queue of 64; each job takes 70 ms
/// (7 ticks at 10 ms) and its robot is free again in the tick after.
pub fn dispatcher(k: usize) -> String {
    format!(
        "@Go;\n@Job(id: int);\nvar done: int = 0;\n\
         $Robot[{k}](id: int) {{ wait 70ms; done += 1; }}\n\
         #(parallel({k}) queue(64)) @Job(id) {{ join $Robot(id); }}\n"
    )
}

/// One burst of `n` jobs, numbered from `first`.
pub fn jobs(vm: &Vm, first: i64, n: usize) -> TickInputs {
    let job = vm.module().event("Job").expect("Job");
    TickInputs {
        events: (0..n as i64)
            .map(|i| (job, vec![Value::Int(first + i)]))
            .collect(),
        ..TickInputs::default()
    }
}

pub fn crowd_config(k: usize) -> Config {
    Config {
        budget: 10 * k as u64 + 1_000,
        ..Config::default()
    }
}
