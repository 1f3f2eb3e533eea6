use rpl_vm::{verify, Config, Linker, TickInputs, Vm};
#[test]
fn smoke() {
    let src = include_str!("../../examples/elder_assistant.rpl");
    let m = rpl_compiler::compile(src, "ea").unwrap().module;
    let mut l = Linker::new();
    l.allow_missing = true;
    let mut vm = Vm::new(verify(m).unwrap(), l, Config { start_us: 8 * 3_600_000_000 + 59 * 60_000_000, ..Config::default() }).unwrap();
    let module = vm.module().clone();
    let mut inputs = TickInputs::default();
    inputs.sensors.push((0, rpl_bytecode::Value::Float(1.0)));
    for t in 0..(2 * 360_000u64) {
        if t == 360_500 { inputs.sensors.push((2, rpl_bytecode::Value::Int(1))); }
        if t == 361_000 { inputs.sensors.push((2, rpl_bytecode::Value::Int(0))); }
        let r = vm.tick(&inputs).unwrap();
        for rec in r.records { println!("{}", rec.to_json(&module)); }
        inputs.clear();
    }
}
