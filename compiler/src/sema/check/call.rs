//! Calls: functions, externs and natives resolved by name once, here,
//! and their arguments checked against the signature.

#[allow(unused_imports)]
use super::*;
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;
use crate::suggest::did_you_mean;
use rpl_bytecode::Type;
use rpl_stdlib::{overloads, Params};

impl<'a> BodyChecker<'a> {
    pub(super) fn call(
        &mut self,
        span: Span,
        callee: &Ident,
        args: &[Expr],
        target: &std::cell::Cell<CallTarget>,
    ) -> Option<Type> {
        if self.kind == BodyKind::GlobalInit {
            self.err(
                Diagnostic::error(
                    Code::NotConstant,
                    span,
                    "a global's initial value must be a constant",
                )
                .with_help(
                    "use literals and operators only; compute it in a rule or behaviour instead",
                ),
            );
            return None;
        }
        let syms = self.syms;
        if let Some(f) = syms.function(&callee.name) {
            target.set(CallTarget::Fn(f));
            let info = &syms.fns[f.ix()];
            self.fixed_args(span, &callee.name, &info.params, args);
            return Some(info.ret);
        }
        if let Some(x) = syms.extern_fn(&callee.name) {
            target.set(CallTarget::Extern(x));
            let info = &syms.externs[x.ix()];
            if info.is_async && self.kind != BodyKind::Behaviour {
                self.err(
                    Diagnostic::error(
                        Code::AsyncOutsideBehaviour,
                        span,
                        format!("`{}` is async: it blocks until the host completes it, which {} cannot do", callee.name, self.kind.name()),
                    )
                    .with_help("call it from a behaviour's body, which can wait"),
                );
            }
            self.fixed_args(span, &callee.name, &info.params, args);
            return Some(info.ret);
        }
        let candidates: Vec<_> = overloads(&callee.name).collect();
        if candidates.is_empty() {
            let mut d = Diagnostic::error(
                Code::UnknownFunction,
                callee.span,
                format!("no function named `{}`", callee.name),
            );
            if let Some(c) = did_you_mean(&callee.name, syms.function_names()) {
                d = d.with_help(format!("did you mean `{c}`?"));
            } else {
                d = d.with_help(format!(
                    "declare it with `fn {0}(...)` or `extern fn {0}(...);`",
                    callee.name
                ));
            }
            self.err(d);
            self.args_unchecked(args);
            return None;
        }
        // Overloaded natives: type the arguments on their own, then let
        // integer literals become floats if that is what makes one match.
        let mut types = Vec::with_capacity(args.len());
        for a in args {
            types.push(self.value(a, None));
        }
        let types: Vec<Type> = types.into_iter().collect::<Option<_>>()?;
        let mut chosen = None;
        for (id, sig) in &candidates {
            match sig.params {
                Params::Variadic => chosen = Some((*id, sig.ret)),
                Params::Fixed(p) if p == types.as_slice() => chosen = Some((*id, sig.ret)),
                Params::Fixed(_) => continue,
            }
            break;
        }
        if chosen.is_none() {
            for (id, sig) in &candidates {
                let Params::Fixed(p) = sig.params else {
                    continue;
                };
                let fits = p.len() == args.len()
                    && p.iter()
                        .zip(args.iter().zip(&types))
                        .all(|(want, (a, got))| {
                            want == got
                                || (*want == Type::Float && *got == Type::Int && is_flexible(a))
                        });
                if fits {
                    for (want, a) in p.iter().zip(args) {
                        if *want == Type::Float {
                            self.expr(a, Some(Type::Float));
                        }
                    }
                    chosen = Some((*id, sig.ret));
                    break;
                }
            }
        }
        if chosen.is_none()
            && callee.name == "string"
            && types.len() == 1
            && types[0].def().is_some()
        {
            target.set(CallTarget::ToText);
            return Some(Type::String);
        }
        match chosen {
            Some((id, ret)) => {
                target.set(CallTarget::Native(id));
                Some(ret)
            }
            None => {
                let shown: Vec<String> = types.iter().map(|t| self.tn(*t)).collect();
                let mut d = Diagnostic::error(
                    Code::NoOverload,
                    span,
                    format!("`{}` does not take ({})", callee.name, shown.join(", ")),
                );
                for (_, sig) in &candidates {
                    if let Params::Fixed(p) = sig.params {
                        let ps: Vec<&str> = p.iter().map(|t| t.name()).collect();
                        d = d.with_note(format!(
                            "`{}({}) -> {}`",
                            callee.name,
                            ps.join(", "),
                            sig.ret
                        ));
                    }
                }
                self.err(d);
                None
            }
        }
    }

    pub(super) fn fixed_args(&mut self, span: Span, name: &str, params: &[Type], args: &[Expr]) {
        if params.len() != args.len() {
            self.err(Diagnostic::error(
                Code::CallArity,
                span,
                format!(
                    "`{name}` takes {} argument{}, but {} {} given",
                    params.len(),
                    plural(params.len()),
                    args.len(),
                    was_were(args.len())
                ),
            ));
        }
        for (a, p) in args.iter().zip(params) {
            self.expect(a, *p);
        }
        self.args_unchecked(args.get(params.len()..).unwrap_or(&[]));
    }
}
