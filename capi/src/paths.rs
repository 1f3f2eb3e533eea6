//! Records and lists across the C API, by path: `pose.x`, `route[2].x`,
//! `route` (a list's length with `rpl_vm_len`). A C host reads a global's
//! or a sensor's leaf values one by one, and builds a record or list
//! sensor the same way, leaf by leaf, instead of through a tree of
//! structs whose ownership C would have to manage.

use crate::{c_value, text, value_of, with_vm, RplStatus, RplValue, RplVm, VmState};
use rpl_bytecode::{type_name, Type, TypeDef, Value};
use std::ffi::c_char;

/// One step of a path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Step<'a> {
    /// `.name`: a record's field.
    Field(&'a str),
    /// `[i]`: a list's element.
    Index(usize),
}

/// `root.a[2].b` as `("root", [Field a, Index 2, Field b])`; a path that
/// starts with a step (`.x`, `[0]`) has an empty root.
///
/// # Errors
/// Where the path is malformed.
pub(crate) fn parse(path: &str) -> Result<(&str, Vec<Step<'_>>), String> {
    let end = path.find(['.', '[']).unwrap_or(path.len());
    let (root, mut rest) = path.split_at(end);
    if !root.chars().all(|c| c.is_alphanumeric() || c == '_') {
        return Err(format!("`{path}`: `{root}` is not a name"));
    }
    let mut steps = Vec::new();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix('.') {
            let n = r.find(['.', '[']).unwrap_or(r.len());
            if n == 0 {
                return Err(format!("`{path}`: a `.` without a field name"));
            }
            steps.push(Step::Field(&r[..n]));
            rest = &r[n..];
        } else if let Some(r) = rest.strip_prefix('[') {
            let close = r
                .find(']')
                .ok_or_else(|| format!("`{path}`: a `[` without its `]`"))?;
            let i = r[..close]
                .parse::<usize>()
                .map_err(|_| format!("`{path}`: `[{}]` is not an index", &r[..close]))?;
            steps.push(Step::Index(i));
            rest = &r[close + 1..];
        } else {
            return Err(format!("`{path}`: expected `.` or `[`"));
        }
    }
    Ok((root, steps))
}

/// The value and type at `steps` below `v` (of type `ty`).
///
/// # Errors
/// A step its type does not have: an unknown field, an index past the
/// list's end, a step into a scalar.
pub(crate) fn get(
    types: &[TypeDef],
    ty: Type,
    v: &Value,
    steps: &[Step<'_>],
) -> Result<(Type, Value), String> {
    let Some((first, rest)) = steps.split_first() else {
        return Ok((ty, v.clone()));
    };
    let (child_ty, k) = child(types, ty, *first)?;
    let items = v.items().ok_or("a value of the wrong shape")?;
    let item = items.get(k).ok_or_else(|| match first {
        Step::Index(i) => format!(
            "index {i} is past the end of the list ({} items)",
            items.len()
        ),
        Step::Field(f) => format!("no field `{f}`"),
    })?;
    get(types, child_ty, item, rest)
}

/// The type of step `s` into a value of type `ty`, and the position it
/// names.
fn child(types: &[TypeDef], ty: Type, s: Step<'_>) -> Result<(Type, usize), String> {
    match (ty, s) {
        (Type::Record(r), Step::Field(f)) => match types.get(r as usize) {
            Some(TypeDef::Record { name, fields }) => fields
                .iter()
                .position(|(n, _)| n == f)
                .map(|k| (fields[k].1, k))
                .ok_or_else(|| {
                    let names: Vec<&str> = fields.iter().map(|(n, _)| n.as_str()).collect();
                    format!("`{name}` has no field `{f}` (it has {})", names.join(", "))
                }),
            _ => Err("a record of no known type".into()),
        },
        (Type::List(l), Step::Index(i)) => match types.get(l as usize) {
            Some(TypeDef::List { elem, cap }) if i < *cap as usize => Ok((*elem, i)),
            Some(TypeDef::List { cap, .. }) => {
                Err(format!("index {i} is past the list's bound ({cap})"))
            }
            _ => Err("a list of no known type".into()),
        },
        (t, Step::Field(f)) => Err(format!("a `{}` has no field `{f}`", type_name(types, t))),
        (t, Step::Index(_)) => Err(format!("a `{}` is not a list", type_name(types, t))),
    }
}

/// `v` with the value at `steps` replaced by `leaf` (of the leaf's type,
/// checked by the caller). An index one past a list's end appends.
///
/// # Errors
/// As [`get`], and an index more than one past the end.
pub(crate) fn set(
    types: &[TypeDef],
    ty: Type,
    v: &Value,
    steps: &[Step<'_>],
    leaf: Value,
) -> Result<Value, String> {
    let Some((first, rest)) = steps.split_first() else {
        return Ok(leaf);
    };
    let (child_ty, k) = child(types, ty, *first)?;
    let Value::Agg(a) = v else {
        return Err("a value of the wrong shape".into());
    };
    let mut items = a.items().to_vec();
    if k == items.len() && matches!(first, Step::Index(_)) {
        items.push(Value::zero_in(child_ty, types));
    }
    let Some(item) = items.get(k) else {
        return Err(format!(
            "index {k} is more than one past the end of the list ({} items)",
            items.len()
        ));
    };
    items[k] = set(types, child_ty, item, rest, leaf)?;
    Ok(Value::Agg(rpl_bytecode::Agg::unmetered(items, a.cap())))
}

/// `v` with the list at `steps` cut or grown (with zero values) to `n`.
///
/// # Errors
/// As [`get`], a path that names no list, or an `n` past its bound.
pub(crate) fn resize(
    types: &[TypeDef],
    ty: Type,
    v: &Value,
    steps: &[Step<'_>],
    n: usize,
) -> Result<Value, String> {
    let (list_ty, list) = get(types, ty, v, steps)?;
    let Some(TypeDef::List { elem, cap }) = (match list_ty {
        Type::List(l) => types.get(l as usize),
        _ => None,
    }) else {
        return Err(format!("a `{}` is not a list", type_name(types, list_ty)));
    };
    if n > *cap as usize {
        return Err(format!(
            "a `{}` holds at most {cap}",
            type_name(types, list_ty)
        ));
    }
    let mut items = list.items().unwrap_or(&[]).to_vec();
    items.resize(n, Value::zero_in(*elem, types));
    let new = Value::list(items, *cap);
    set(types, ty, v, steps, new)
}

/// The length of the list at the path (or a record's field count).
pub(crate) fn len(v: &Value) -> Option<usize> {
    v.items().map(<[Value]>::len)
}

/// The value and type of `root` (a global's or a sensor's name) now.
fn root_of(v: &VmState, root: &str) -> Result<(Type, Value), (RplStatus, String)> {
    let m = v.vm.module();
    if let Some(g) = m.global(root) {
        if let Some(x) = v.vm.global(g) {
            return Ok((m.globals[g.ix()].ty, x.clone()));
        }
    }
    if let Some(s) = m.sensor(root) {
        if let Some(x) = v.vm.sensor_value(s) {
            return Ok((m.sensors[s.ix()].ty, x.clone()));
        }
    }
    Err((
        RplStatus::Host,
        format!("the program has no global or sensor `{root}`"),
    ))
}

/// The value at `path` and its type: the path parsed, its root looked up,
/// its steps followed.
fn at(v: &VmState, path: *const c_char) -> Result<(Type, Value), (RplStatus, String)> {
    // SAFETY: null or NUL-terminated, by the callers' contract.
    let path = unsafe { text(path) }
        .ok_or((RplStatus::BadArgument, "a null pointer or bad UTF-8".into()))?;
    let (root, steps) = parse(path).map_err(|e| (RplStatus::BadArgument, e))?;
    let (ty, value) = root_of(v, root)?;
    get(&v.vm.module().types, ty, &value, &steps)
        .map_err(|e| (RplStatus::Host, format!("`{path}`: {e}")))
}

/// Reads the scalar at `path`: a global or sensor by name, then fields
/// and items (`pose.x`, `route[2].name`, `mode`), as `rpl_vm_global` does
/// (a string or enum name's `s` points into the VM until the next call).
/// A path that ends at a record or list is `RPL_STATUS_HOST`: read its
/// leaves, and a list's length with `rpl_vm_len`.
///
/// # Safety
/// `vm` is live; `path` is null or NUL-terminated; `out` is null or
/// writable.
#[no_mangle]
pub unsafe extern "C" fn rpl_vm_read(
    vm: *mut RplVm,
    path: *const c_char,
    out: *mut RplValue,
) -> RplStatus {
    // SAFETY: null or live, by the contract.
    unsafe {
        with_vm(vm, |v| {
            if out.is_null() {
                return Err((RplStatus::BadArgument, "a null out pointer".into()));
            }
            let (ty, value) = at(v, path)?;
            let what = text(path).unwrap_or("the path").to_owned();
            let r = c_value(
                v.vm.module(),
                ty,
                Some(value),
                &mut v.read,
                &format!("`{what}`"),
            )?;
            // SAFETY: checked non-null; writable by the contract.
            *out = r;
            Ok(())
        })
    }
}

/// Writes the length of the list at `path` (or a record's field count)
/// to `*len`.
///
/// # Safety
/// As `rpl_vm_read`; `len` is null or writable.
#[no_mangle]
pub unsafe extern "C" fn rpl_vm_len(
    vm: *mut RplVm,
    path: *const c_char,
    len: *mut usize,
) -> RplStatus {
    // SAFETY: null or live, by the contract.
    unsafe {
        with_vm(vm, |v| {
            if len.is_null() {
                return Err((RplStatus::BadArgument, "a null out pointer".into()));
            }
            let (ty, value) = at(v, path)?;
            let n = self::len(&value).ok_or_else(|| {
                let shown = type_name(&v.vm.module().types, ty);
                (RplStatus::Host, format!("a `{shown}` has no length"))
            })?;
            // SAFETY: checked non-null; writable by the contract.
            *len = n;
            Ok(())
        })
    }
}

/// The value sensor `sensor` will have at the next tick, as staged so
/// far: the last value staged for it, or the one it has.
fn staged(v: &VmState, sensor: u32) -> Option<(usize, Value)> {
    let id = rpl::SensorId(sensor);
    if let Some(i) = v.inputs.sensors.iter().rposition(|(s, _)| *s == id) {
        return Some((i, v.inputs.sensors[i].1.clone()));
    }
    v.vm.sensor_value(id).map(|x| (usize::MAX, x.clone()))
}

/// Stages `new` as sensor `sensor`'s next value, over what was staged.
fn restage(v: &mut VmState, sensor: u32, at: usize, new: Value) {
    match v.inputs.sensors.get_mut(at) {
        Some(slot) => slot.1 = new,
        None => v.inputs.sensors.push((rpl::SensorId(sensor), new)),
    }
}

/// Sets one leaf of record or list sensor `sensor` for the next tick:
/// `path` below the sensor (`pos.x`, `[2].name`; an index one past a
/// list's end appends), `value` of the leaf's type. The rest of the
/// sensor keeps what was staged this tick, or else its value now, so a
/// host builds a record sensor leaf by leaf. An empty path sets a scalar
/// sensor, as `rpl_vm_set_sensor` does.
///
/// # Safety
/// `vm` is live; `path` is null or NUL-terminated; a string or enum
/// value's `s` is null or NUL-terminated.
#[no_mangle]
pub unsafe extern "C" fn rpl_vm_set_sensor_at(
    vm: *mut RplVm,
    sensor: u32,
    path: *const c_char,
    value: RplValue,
) -> RplStatus {
    // SAFETY: null or live, by the contract.
    unsafe {
        with_vm(vm, |v| {
            let (slot, steps, ty, current) = prepare(v, sensor, path)?;
            let types = &v.vm.module().types;
            let leaf_ty = leaf_type(types, ty, &steps).map_err(|e| (RplStatus::Host, e))?;
            // SAFETY: by the contract.
            let leaf = value_of(&value, leaf_ty, types).ok_or_else(|| {
                (
                    RplStatus::Host,
                    format!("that place takes a `{}`", type_name(types, leaf_ty)),
                )
            })?;
            let new = set(types, ty, &current, &steps, leaf).map_err(|e| (RplStatus::Host, e))?;
            restage(v, sensor, slot, new);
            Ok(())
        })
    }
}

/// Cuts or grows (with zero values) the list at `path` below sensor
/// `sensor` to `n` items for the next tick, as `rpl_vm_set_sensor_at`
/// stages its leaves.
///
/// # Safety
/// As `rpl_vm_set_sensor_at`.
#[no_mangle]
pub unsafe extern "C" fn rpl_vm_set_sensor_len(
    vm: *mut RplVm,
    sensor: u32,
    path: *const c_char,
    n: usize,
) -> RplStatus {
    // SAFETY: null or live, by the contract.
    unsafe {
        with_vm(vm, |v| {
            let (slot, steps, ty, current) = prepare(v, sensor, path)?;
            let new = resize(&v.vm.module().types, ty, &current, &steps, n)
                .map_err(|e| (RplStatus::Host, e))?;
            restage(v, sensor, slot, new);
            Ok(())
        })
    }
}

/// Stages event `event` for the next tick with its values given by path:
/// `paths[i]` names a value of the event by its name and, below it, a
/// field or item (`"goal.pos.x"`, `"stops[0].name"`, `"n"`), and
/// `values[i]` is that leaf. A value not named is its type's zero (an
/// empty list, a record of zero fields); an index one past a list's end
/// appends. So an event with record or list values is injected leaf by
/// leaf, as `rpl_vm_set_sensor_at` writes a sensor.
///
/// # Safety
/// `vm` is live; `paths` and `values` point to `n` items each (or `n` is
/// 0); each path is null or NUL-terminated; a string or enum value's `s`
/// is null or NUL-terminated.
#[no_mangle]
pub unsafe extern "C" fn rpl_vm_inject_at(
    vm: *mut RplVm,
    event: u32,
    paths: *const *const c_char,
    values: *const RplValue,
    n: usize,
) -> RplStatus {
    // SAFETY: null or live, by the contract.
    unsafe {
        with_vm(vm, |v| {
            if n > 0 && (paths.is_null() || values.is_null()) {
                return Err((RplStatus::BadArgument, "null paths or values".into()));
            }
            let m = v.vm.module();
            let def = m
                .events
                .get(event as usize)
                .ok_or_else(|| (RplStatus::Host, format!("no event {event}")))?;
            let types = &m.types;
            let mut vals: Vec<Value> = def
                .outputs
                .iter()
                .map(|(_, t)| Value::zero_in(*t, types))
                .collect();
            let (ps, vs) = if n == 0 {
                (&[][..], &[][..])
            } else {
                // SAFETY: `n` items each, by the contract.
                (
                    std::slice::from_raw_parts(paths, n),
                    std::slice::from_raw_parts(values, n),
                )
            };
            for (p, val) in ps.iter().zip(vs) {
                let path =
                    text(*p).ok_or((RplStatus::BadArgument, "a null or non-UTF-8 path".into()))?;
                let (root, steps) = parse(path).map_err(|e| (RplStatus::BadArgument, e))?;
                let k = def
                    .outputs
                    .iter()
                    .position(|(name, _)| name == root)
                    .ok_or_else(|| {
                        let names: Vec<&str> =
                            def.outputs.iter().map(|(x, _)| x.as_str()).collect();
                        (
                            RplStatus::Host,
                            format!(
                                "@{} has no value `{root}` (it has {})",
                                def.name,
                                names.join(", ")
                            ),
                        )
                    })?;
                let ty = def.outputs[k].1;
                let leaf_ty = leaf_type(types, ty, &steps)
                    .map_err(|e| (RplStatus::Host, format!("`{path}`: {e}")))?;
                // SAFETY: by the contract.
                let leaf = value_of(val, leaf_ty, types).ok_or_else(|| {
                    (
                        RplStatus::Host,
                        format!("`{path}` takes a `{}`", type_name(types, leaf_ty)),
                    )
                })?;
                vals[k] = set(types, ty, &vals[k], &steps, leaf)
                    .map_err(|e| (RplStatus::Host, format!("`{path}`: {e}")))?;
            }
            v.inputs.events.push((rpl::EventId(event), vals));
            Ok(())
        })
    }
}

/// What a setter works on: the sensor's staged slot, the path's steps,
/// the sensor's type and its next value.
type Prepared<'p> = (usize, Vec<Step<'p>>, Type, Value);

/// A sensor's staged slot, the path's steps, the sensor's type and its
/// next value, for the setters.
///
/// # Safety
/// `path` is null or NUL-terminated.
unsafe fn prepare<'p>(
    v: &VmState,
    sensor: u32,
    path: *const c_char,
) -> Result<Prepared<'p>, (RplStatus, String)> {
    // SAFETY: by the contract.
    let path = unsafe { text(path) }
        .ok_or((RplStatus::BadArgument, "a null pointer or bad UTF-8".into()))?;
    let (root, steps) = parse(path).map_err(|e| (RplStatus::BadArgument, e))?;
    if !root.is_empty() {
        return Err((
            RplStatus::BadArgument,
            format!("`{path}`: a path below the sensor starts with `.` or `[`"),
        ));
    }
    let def =
        v.vm.module()
            .sensors
            .get(sensor as usize)
            .ok_or_else(|| (RplStatus::Host, format!("no sensor {sensor}")))?;
    let (slot, current) =
        staged(v, sensor).ok_or_else(|| (RplStatus::Host, format!("no sensor {sensor}")))?;
    Ok((slot, steps, def.ty, current))
}

/// The type at `steps` below type `ty`, from the types alone (so a path
/// into an item not there yet, which a write appends, has one).
fn leaf_type(types: &[TypeDef], ty: Type, steps: &[Step<'_>]) -> Result<Type, String> {
    steps
        .iter()
        .try_fold(ty, |t, s| child(types, t, *s).map(|(c, _)| c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_parse_into_steps_and_malformed_ones_say_where() {
        assert_eq!(
            parse("route[2].pos.x"),
            Ok((
                "route",
                vec![Step::Index(2), Step::Field("pos"), Step::Field("x")]
            ))
        );
        assert_eq!(parse("battery"), Ok(("battery", vec![])));
        assert_eq!(parse(".x"), Ok(("", vec![Step::Field("x")])));
        assert!(parse("a[").unwrap_err().contains("without its `]`"));
        assert!(parse("a[x]").unwrap_err().contains("not an index"));
        assert!(parse("a..b").unwrap_err().contains("without a field name"));
        assert!(parse("a]").unwrap_err().contains("is not a name"));
        assert!(parse("a[1]x").unwrap_err().contains("expected"));
    }
}
