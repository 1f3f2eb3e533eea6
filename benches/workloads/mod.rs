//! The execution workloads, in RPL, Lua 5.4 and Rhai, shared by the
//! criterion bench (`benches/execute.rs`) and the callgrind driver
//! (`examples/vm_workloads.rs`).
#![allow(dead_code)]

use rpl::{Instance, Limits, Linker, Type, Value};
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
