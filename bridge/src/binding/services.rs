//! `[services.NAME]` (served) and `[externs.NAME]` bound to a service or
//! a queryable (called).

use super::*;

/// `[services.NAME]`: the event `@NAME(id: int, …)` that each request
/// raises, and the sync extern `reply = "f"`, `extern fn f(id: int, …)`,
/// whose call answers it.
pub(super) fn parse_serve(
    c: &mut Ctx,
    k: &mut Keys,
    p: Protocol,
    name: &str,
    module: &Module,
) -> Result<ServeBinding, BindError> {
    let at = k.at;
    let (event, outs) = id_event(c, k, name, module, "request")?;
    let want = &outs[1..];
    let (_, _, service) = k.need_str(c, "service")?;
    let (rkey, rat, reply_name) = k.need_str(c, "reply")?;
    let reply = module
        .externs
        .iter()
        .position(|x| x.name == reply_name)
        .ok_or_else(|| {
            c.err(
                rat,
                &rkey,
                format!("the program has no extern `{reply_name}`"),
            )
        })?;
    let def = &module.externs[reply];
    let Some((&Type::Int, resp_want)) = def
        .params
        .split_first()
        .filter(|_| !def.is_async && def.ret == Type::Unit)
    else {
        return Err(c.err(
            rat,
            &rkey,
            format!("a reply extern is sync, returns nothing and takes the request's id first: `extern fn {reply_name}(id: int, …)`"),
        ));
    };
    let enc = k.str(c, "encoding")?;
    let srv = match k.str(c, "type")? {
        None => None,
        Some((key, at, n)) => Some(
            c.store
                .service(&n)
                .map_err(|e| c.err(at, &key, format!("service type `{n}`: {e}")))?,
        ),
    };
    let cdr = match (p, enc.as_ref().map(|e| e.2.as_str()), &srv) {
        (Protocol::Ros2, None | Some("cdr"), Some(_)) | (Protocol::Zenoh, Some("cdr"), Some(_)) => {
            true
        }
        (Protocol::Ros2, _, None) => {
            return Err(c.err(
                at,
                &k.key("type"),
                "is missing (a ROS 2 service has a service type)",
            ))
        }
        (Protocol::Zenoh, None | Some("json"), _) => false,
        (_, Some(e), _) => {
            let (key, at) = enc.as_ref().map(|x| (x.0.clone(), x.1)).unwrap_or_default();
            return Err(c.err(at, &key, format!("encoding `{e}` is not possible here (ROS 2: cdr; zenoh: json, or cdr with a `type`)")));
        }
    };
    let (request, response) = match &srv {
        None => (Codec::Raw(want.to_vec()), Codec::Raw(resp_want.to_vec())),
        Some(t) => {
            let wrap = |pl: Plan| {
                if cdr {
                    Codec::Cdr(Arc::new(pl))
                } else {
                    Codec::Json(Arc::new(pl))
                }
            };
            let (paths, key, kat) = paths_at(c, k, "args", &t.request, want)?;
            let targets: Vec<(&str, Type)> = paths
                .iter()
                .map(String::as_str)
                .zip(want.iter().copied())
                .collect();
            let req = plan_of(c, &key, kat, &t.request, &targets, &module.types)?;
            let (paths, key, kat) = paths_at(c, k, "result", &t.response, resp_want)?;
            let targets: Vec<(&str, Type)> = paths
                .iter()
                .map(String::as_str)
                .zip(resp_want.iter().copied())
                .collect();
            let resp = plan_of(c, &key, kat, &t.response, &targets, &module.types)?;
            (wrap(req), wrap(resp))
        }
    };
    let timeout_ms = match k.int(c, "timeout_ms")? {
        None => DEFAULT_TIMEOUT_MS,
        Some((_, n)) if n >= 1 => n as u64,
        Some((at, _)) => return Err(c.err(at, &k.key("timeout_ms"), "must be at least 1")),
    };
    Ok(ServeBinding {
        event,
        service,
        srv,
        request,
        reply: ExternId(reply as u32),
        response,
        timeout_ms,
    })
}

pub(super) fn parse_call(
    c: &mut Ctx,
    k: &mut Keys,
    p: Protocol,
    ext: ExternId,
    params: &[Type],
    ret: Type,
    types: &[TypeDef],
) -> Result<CallBinding, BindError> {
    let at = k.at;
    let (_, _, service) = k.need_str(c, "service")?;
    let enc = k.str(c, "encoding")?;
    let srv = match k.str(c, "type")? {
        None => None,
        Some((key, at, name)) => Some(
            c.store
                .service(&name)
                .map_err(|e| c.err(at, &key, format!("service type `{name}`: {e}")))?,
        ),
    };
    let cdr = match (p, enc.as_ref().map(|e| e.2.as_str()), &srv) {
        (Protocol::Ros2, None | Some("cdr"), Some(_)) => true,
        (Protocol::Ros2, _, None) => {
            return Err(c.err(
                at,
                &k.key("type"),
                "is missing (a ROS 2 service has a service type)",
            ))
        }
        (Protocol::Zenoh, Some("cdr"), Some(_)) => true,
        (Protocol::Zenoh, None | Some("json"), _) => false,
        (_, Some(e), _) => {
            let (key, at) = enc.as_ref().map(|x| (x.0.clone(), x.1)).unwrap_or_default();
            return Err(c.err(at, &key, format!("encoding `{e}` is not possible here (ROS 2: cdr; zenoh: json, or cdr with a `type`)")));
        }
    };
    let (request, response) = match &srv {
        None => {
            if let Some((key, _)) = k.take("result") {
                return Err(c.err(at, &key, "needs a service `type`"));
            }
            let rets: Vec<Type> = if ret == Type::Unit {
                Vec::new()
            } else {
                vec![ret]
            };
            (Codec::Raw(params.to_vec()), Codec::Raw(rets))
        }
        Some(s) => {
            let (paths, key, kat) = paths_for(c, k, &s.request, params)?;
            let targets: Vec<(&str, Type)> = paths
                .iter()
                .map(String::as_str)
                .zip(params.iter().copied())
                .collect();
            let req = plan_of(c, &key, kat, &s.request, &targets, types)?;
            let result = match (k.str(c, "result")?, ret) {
                (None, Type::Unit) => None,
                (Some((key, at, f)), Type::Unit) => {
                    return Err(c.err(
                        at,
                        &key,
                        format!("the extern returns nothing; `{f}` has nowhere to go"),
                    ))
                }
                (Some((key, at, f)), _) => Some((f, key, at)),
                (None, t) => {
                    // The one top-level field that can carry the result.
                    let fits: Vec<&str> = s
                        .response
                        .fields
                        .iter()
                        .filter(|f| Plan::new(&s.response, &[(&f.name, t)], types).is_ok())
                        .map(|f| f.name.as_str())
                        .collect();
                    match fits.as_slice() {
                        [one] => Some(((*one).to_owned(), k.key("result"), at)),
                        _ => {
                            return Err(c.err(
                                at,
                                &k.key("result"),
                                format!(
                                    "is missing: which field of `{}` is the {} result? (its fields: {})",
                                    s.response.name,
                                    rpl_bytecode::type_name(types, t),
                                    s.response.field_names()
                                ),
                            ))
                        }
                    }
                }
            };
            let resp = match result {
                None => plan_of(c, "", at, &s.response, &[], types)?,
                Some((f, key, at)) => plan_of(c, &key, at, &s.response, &[(&f, ret)], types)?,
            };
            let wrap = |p: Plan| {
                if cdr {
                    Codec::Cdr(Arc::new(p))
                } else {
                    Codec::Json(Arc::new(p))
                }
            };
            (wrap(req), wrap(resp))
        }
    };
    let timeout_ms = match k.int(c, "timeout_ms")? {
        None => DEFAULT_TIMEOUT_MS,
        Some((_, n)) if n >= 1 => n as u64,
        Some((at, _)) => return Err(c.err(at, &k.key("timeout_ms"), "must be at least 1")),
    };
    let wait_ms = match k.int(c, "wait_ms")? {
        None => 0,
        Some((_, n)) if n >= 0 => n as u64,
        Some((at, _)) => return Err(c.err(at, &k.key("wait_ms"), "must be 0 or more")),
    };
    let control = k.str(c, "control")?.map(|x| x.2);
    Ok(CallBinding {
        ext,
        service,
        srv,
        request,
        response,
        timeout_ms,
        wait_ms,
        control,
    })
}
