//! `[externs.NAME]` bound to an action (the client) and `[actions.NAME]`
//! (the server), and the id-first externs and events they use.

use super::*;

/// `[externs.NAME]` with `action = "/name"`: the goal from the extern's
/// parameters (`args`, paths in the action's Goal), the call's result
/// (`result`, a path in its Result; without it a `bool` extern returns
/// whether the goal succeeded, a unit one nothing), and the feedback event
/// (`feedback = "Event"`, its values from `feedback_args`, paths in the
/// Feedback).
pub(super) fn parse_action(
    c: &mut Ctx,
    k: &mut Keys,
    ext: ExternId,
    module: &Module,
) -> Result<ActionBinding, BindError> {
    let at = k.at;
    let def = &module.externs[ext.ix()];
    let (_, _, action) = k.need_str(c, "action")?;
    let (tkey, tat, tname) = k.str(c, "type")?.ok_or_else(|| {
        c.err(
            at,
            &k.key("type"),
            "is missing (an action has an action type)",
        )
    })?;
    let ty = action_type(c, (&tkey, tat, &tname))?;
    let (types, cdr) = (&module.types, |p: Plan| Codec::Cdr(Arc::new(p)));
    // The goal: paths in the Goal, under `goal.` in the SendGoal request.
    let (paths, key, kat) = paths_at(c, k, "args", &ty.goal, &def.params)?;
    let under = |prefix: &str, p: &str| {
        if p.is_empty() {
            prefix.to_owned()
        } else {
            format!("{prefix}.{p}")
        }
    };
    let goal_paths: Vec<String> = paths.iter().map(|p| under("goal", p)).collect();
    let targets: Vec<(&str, Type)> = goal_paths
        .iter()
        .map(String::as_str)
        .zip(def.params.iter().copied())
        .collect();
    let send_goal = cdr(plan_of(
        c,
        &key,
        kat,
        &ty.send_goal.request,
        &targets,
        types,
    )?);
    // The result: `status`, then the named Result field.
    let result_path = match (k.str(c, "result")?, def.ret) {
        (Some((key, at, f)), Type::Unit) => {
            return Err(c.err(at, &key, format!("the extern returns nothing; `{f}` has nowhere to go")))
        }
        (Some((key, at, f)), t) => Some((under("result", &f), key, at, t)),
        (None, Type::Unit | Type::Bool) => None,
        (None, t) => {
            return Err(c.err(
                at,
                &k.key("result"),
                format!(
                    "is missing: which field of `{}` is the {} result? (its fields: {}; a bool extern without `result` returns whether the goal succeeded)",
                    ty.result.name,
                    rpl_bytecode::type_name(types, t),
                    ty.result.field_names()
                ),
            ))
        }
    };
    let get_result = match &result_path {
        None => plan_of(
            c,
            "",
            at,
            &ty.get_result.response,
            &[("status", Type::Int)],
            types,
        )?,
        Some((p, key, at, t)) => plan_of(
            c,
            key,
            *at,
            &ty.get_result.response,
            &[("status", Type::Int), (p, *t)],
            types,
        )?,
    };
    let feedback = match k.str(c, "feedback")? {
        None => {
            if let Some((key, _)) = k.take("feedback_args") {
                return Err(c.err(at, &key, "needs `feedback`, the event the feedback raises"));
            }
            None
        }
        Some((key, fat, name)) => {
            let e = raisable(module, &name).ok_or_else(|| {
                c.err(
                    fat,
                    &key,
                    format!("the program has no event `{name}` feedback can raise"),
                )
            })?;
            let want: Vec<Type> = module.events[e.ix()].outputs.iter().map(|o| o.1).collect();
            let (paths, key, kat) = paths_at(c, k, "feedback_args", &ty.feedback, &want)?;
            let fb_paths: Vec<String> = paths.iter().map(|p| under("feedback", p)).collect();
            let targets: Vec<(&str, Type)> = fb_paths
                .iter()
                .map(String::as_str)
                .zip(want.iter().copied())
                .collect();
            Some((
                e,
                cdr(plan_of(
                    c,
                    &key,
                    kat,
                    &ty.feedback_message,
                    &targets,
                    types,
                )?),
            ))
        }
    };
    let timeout_ms = match k.int(c, "timeout_ms")? {
        None => DEFAULT_ACTION_TIMEOUT_MS,
        Some((_, n)) if n >= 1 => n as u64,
        Some((at, _)) => return Err(c.err(at, &k.key("timeout_ms"), "must be at least 1")),
    };
    let wait_ms = match k.int(c, "wait_ms")? {
        None => 0,
        Some((_, n)) if n >= 0 => n as u64,
        Some((at, _)) => return Err(c.err(at, &k.key("wait_ms"), "must be 0 or more")),
    };
    Ok(ActionBinding {
        ext,
        action,
        ty,
        send_goal,
        get_result: cdr(get_result),
        feedback,
        timeout_ms,
        wait_ms,
        ret: def.ret,
    })
}

/// A sync extern `(id: int, …)` named by `key`, returning nothing: its
/// index and the parameters after the id.
pub(super) fn id_extern<'m>(
    c: &Ctx,
    k: &mut Keys,
    key: &str,
    module: &'m Module,
    shape: &str,
) -> Result<Option<(ExternId, &'m [Type])>, BindError> {
    let Some((rkey, rat, name)) = k.str(c, key)? else {
        return Ok(None);
    };
    let x = module
        .externs
        .iter()
        .position(|x| x.name == name)
        .ok_or_else(|| c.err(rat, &rkey, format!("the program has no extern `{name}`")))?;
    let def = &module.externs[x];
    match def.params.split_first() {
        Some((&Type::Int, rest)) if !def.is_async && def.ret == Type::Unit => {
            Ok(Some((ExternId(x as u32), rest)))
        }
        _ => Err(c.err(
            rat,
            &rkey,
            format!("`{name}` must be sync, return nothing and take the goal's id first: `extern fn {name}(id: int, {shape})`"),
        )),
    }
}

/// The event `@NAME(id: int, …)` that a served goal or request (`what`)
/// raises, and its value types (the id's first).
pub(super) fn id_event(
    c: &Ctx,
    k: &Keys,
    name: &str,
    module: &Module,
    what: &str,
) -> Result<(EventId, Vec<Type>), BindError> {
    let event = raisable(module, name).ok_or_else(|| {
        c.err(
            k.at,
            &k.path,
            format!("the program has no event `{name}` a {what} can raise"),
        )
    })?;
    let outs: Vec<Type> = module.events[event.ix()]
        .outputs
        .iter()
        .map(|o| o.1)
        .collect();
    if outs.first() != Some(&Type::Int) {
        return Err(c.err(
            k.at,
            &k.path,
            format!("the event's first value is the {what}'s id: declare `@{name}(id: int, …)`"),
        ));
    }
    Ok((event, outs))
}

/// `[actions.NAME]`: each accepted goal raises `@NAME(id: int, …)` with
/// the Goal's fields (`args`); `feedback = "f"`, `extern fn f(id: int,
/// …)`, publishes feedback (`feedback_args`); `result = "r"`, `extern fn
/// r(id: int, succeeded: bool, …)`, ends the goal (`result_args`); a
/// client's cancel raises `cancel = "C"`, `@C(id: int)`.
pub(super) fn parse_action_server(
    c: &mut Ctx,
    k: &mut Keys,
    name: &str,
    module: &Module,
) -> Result<ActionServerBinding, BindError> {
    let at = k.at;
    let (event, outs) = id_event(c, k, name, module, "goal")?;
    let want = &outs[1..];
    let (_, _, action) = k.need_str(c, "action")?;
    let (tkey, tat, tname) = k.need_str(c, "type")?;
    let ty = action_type(c, (&tkey, tat, &tname))?;
    let (types, cdr) = (&module.types, |p: Plan| Codec::Cdr(Arc::new(p)));
    let under = |prefix: &str, p: &str| {
        if p.is_empty() {
            prefix.to_owned()
        } else {
            format!("{prefix}.{p}")
        }
    };
    let plan_under = |c: &mut Ctx,
                      k: &mut Keys,
                      key: &str,
                      inner: &Arc<MsgType>,
                      outer: &Arc<MsgType>,
                      prefix: &str,
                      lead: &[(&str, Type)],
                      want: &[Type]|
     -> Result<Codec, BindError> {
        let (paths, pkey, kat) = paths_at(c, k, key, inner, want)?;
        let full: Vec<String> = paths.iter().map(|p| under(prefix, p)).collect();
        let mut targets: Vec<(&str, Type)> = lead.to_vec();
        targets.extend(full.iter().map(String::as_str).zip(want.iter().copied()));
        Ok(cdr(plan_of(c, &pkey, kat, outer, &targets, types)?))
    };
    let goal = plan_under(
        c,
        k,
        "args",
        &ty.goal,
        &ty.send_goal.request,
        "goal",
        &[],
        want,
    )?;
    let feedback = match id_extern(c, k, "feedback", module, "…")? {
        None => None,
        Some((x, rest)) => Some((
            x,
            plan_under(
                c,
                k,
                "feedback_args",
                &ty.feedback,
                &ty.feedback_message,
                "feedback",
                &[],
                rest,
            )?,
        )),
    };
    let (rx, rest) = id_extern(c, k, "result", module, "succeeded: bool, …")?.ok_or_else(|| {
        c.err(
            at,
            &k.key("result"),
            "is missing: the extern that ends a goal",
        )
    })?;
    let Some((&Type::Bool, rest)) = rest.split_first() else {
        return Err(c.err(
            at,
            &k.key("result"),
            format!("`{}` takes the goal's id, then whether it succeeded: `(id: int, succeeded: bool, …)`", module.externs[rx.ix()].name),
        ));
    };
    let result = (
        rx,
        plan_under(
            c,
            k,
            "result_args",
            &ty.result,
            &ty.get_result.response,
            "result",
            &[("status", Type::Int)],
            rest,
        )?,
    );
    let cancel = match k.str(c, "cancel")? {
        None => None,
        Some((key, cat, n)) => {
            let e = raisable(module, &n).ok_or_else(|| {
                c.err(
                    cat,
                    &key,
                    format!("the program has no event `{n}` a cancel can raise"),
                )
            })?;
            let o: Vec<Type> = module.events[e.ix()].outputs.iter().map(|o| o.1).collect();
            if o != [Type::Int] {
                return Err(c.err(
                    cat,
                    &key,
                    format!("a cancel event carries the goal's id: declare `@{n}(id: int)`"),
                ));
            }
            Some(e)
        }
    };
    Ok(ActionServerBinding {
        event,
        action,
        ty,
        goal,
        feedback,
        result,
        cancel,
    })
}

/// The action type `name`, which the key `key` (at `at`) names, from the
/// interface store.
fn action_type(
    c: &mut Ctx,
    (key, at, name): (&str, usize, &str),
) -> Result<Arc<ActionType>, BindError> {
    c.store
        .action(name)
        .map_err(|e| c.err(at, key, format!("action type `{name}`: {e}")))
}
