//! A rule's occurrence policies (`#(queue(64) parallel(8)) @Job …`) and a
//! behaviour's instance bound (`$Go[8]`), checked and turned into what the
//! bytecode's tables hold (semantics §2.4, §2.5).
use crate::ast::{Policy, RuleDecl};
use crate::diagnostic::{Code, Diagnostic};
use crate::span::Span;
use crate::suggest::help_for;
use rpl_bytecode::limits::MAX_INSTANCES;
use rpl_bytecode::module::Overflow;

/// The policies' names, each with whether it takes a count.
const POLICIES: [(&str, bool); 4] = [
    ("drop", false),
    ("queue", true),
    ("latest", false),
    ("parallel", true),
];

/// A rule's `parallel` and overflow policy; each malformed policy is
/// reported and left out.
/// `nested`: whether the rule has a nested handler.
pub fn of_rule(decl: &RuleDecl, nested: bool, diags: &mut Vec<Diagnostic>) -> (u16, Overflow) {
    let mut parallel: Option<(u16, Span)> = None;
    let mut overflow: Option<(Overflow, Span)> = None;
    for p in &decl.policies {
        let Some(&(name, counted)) = POLICIES.iter().find(|(n, _)| *n == p.name.name) else {
            let mut d = Diagnostic::error(
                Code::BadPolicy,
                p.name.span,
                format!("no occurrence policy named `{}`", p.name.name),
            );
            d = d.with_help(
                help_for(&p.name.name, POLICIES.iter().map(|(n, _)| *n), "").unwrap_or_else(|| {
                    "the policies are `drop`, `queue(n)`, `latest` and `parallel(n)`".to_owned()
                }),
            );
            diags.push(d);
            continue;
        };
        let Some(n) = count(p, name, counted, diags) else {
            continue;
        };
        if name == "parallel" {
            if let Some((_, first)) = parallel {
                diags.push(twice(p, "parallel", first));
                continue;
            }
            parallel = Some((n, p.span));
            continue;
        }
        let o = match name {
            "queue" => Overflow::Queue(n),
            "latest" => Overflow::Latest,
            _ => Overflow::Drop,
        };
        if let Some((_, first)) = overflow {
            diags.push(twice(p, "overflow", first));
            continue;
        }
        overflow = Some((o, p.span));
    }
    let parallel = parallel.map_or(1, |(n, span)| {
        if n > 1 && nested {
            diags.push(
                Diagnostic::error(
                    Code::ParallelNested,
                    span,
                    "a rule with several activations live cannot have nested handlers",
                )
                .with_help(
                    "an occurrence for a nested handler would not know which activation it is for; \
                     move the nested handlers into a rule of their own, or drop `parallel`",
                ),
            );
            return 1;
        }
        n
    });
    (parallel, overflow.map_or(Overflow::Drop, |o| o.0))
}

/// A policy's count: 1 for one that takes none; `None` (reported) if it
/// lacks one it needs, has one it does not take, or one out of range.
fn count(p: &Policy, name: &str, counted: bool, diags: &mut Vec<Diagnostic>) -> Option<u16> {
    let most = if name == "parallel" {
        MAX_INSTANCES as i64
    } else {
        u16::MAX as i64
    };
    match (counted, p.count) {
        (false, None) => Some(1),
        (false, Some((_, span))) => {
            diags.push(Diagnostic::error(
                Code::BadPolicy,
                span,
                format!("`{name}` takes no count"),
            ));
            None
        }
        (true, None) => {
            diags.push(
                Diagnostic::error(Code::BadPolicy, p.span, format!("`{name}` needs a count"))
                    .with_help(format!("for example `{name}(8)`")),
            );
            None
        }
        (true, Some((n, span))) if !(1..=most).contains(&n) => {
            diags.push(Diagnostic::error(
                Code::BadPolicy,
                span,
                format!("`{name}({n})`: the count must be from 1 to {most}"),
            ));
            None
        }
        (true, Some((n, _))) => Some(n as u16),
    }
}

fn twice(p: &Policy, what: &str, first: Span) -> Diagnostic {
    Diagnostic::error(Code::BadPolicy, p.span, format!("a second {what} policy"))
        .with_label(first, "the first")
        .with_help("a rule has one `parallel` and one of `drop`, `queue(n)` and `latest`")
}

/// A behaviour's instance bound: 0 for none, else from 1 to
/// [`MAX_INSTANCES`] (reported otherwise, and taken as 1).
pub fn instances(bound: Option<(i64, Span)>, diags: &mut Vec<Diagnostic>) -> u16 {
    match bound {
        None => 0,
        Some((n, _)) if (1..=MAX_INSTANCES as i64).contains(&n) => n as u16,
        Some((n, span)) => {
            diags.push(Diagnostic::error(
                Code::BadInstances,
                span,
                format!("`[{n}]`: an instance bound must be from 1 to {MAX_INSTANCES}"),
            ));
            1
        }
    }
}
