//! What an editor asks of a program, answered from one check of its text:
//! diagnostics, the outline, where a name is declared and used, what it
//! is (hover), what may be typed (completion) and a rename. `rpl lsp`
//! (`src/cli/lsp.rs`) speaks the protocol; this crate knows RPL.
//!
//! Names are found by token: `@Name` is an event, `$Name` a behaviour,
//! and a plain name a sensor, extern, resource, global, constant,
//! function, type or enum (the program's namespaces do not overlap), else
//! an event or behaviour named in a relation list (`#(>>(HelpVoice))`).
//! A name the compiler resolved to a local (`let`, a parameter, a binding,
//! a loop variable) is that local, shadowing included: the checker
//! records each local's uses (`sema::Analysis::locals`), so the editor
//! sees exactly the scopes the compiler does.
#![forbid(unsafe_code)]

pub mod fmt;

use rpl_compiler::lexer::Token;
use rpl_compiler::{Checked, Diagnostic, Severity};
use std::ops::Range;

/// The kind of a declaration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kind {
    /// `sensor x: T;`
    Sensor,
    /// `extern fn f(…)`
    Extern,
    /// `resource r;`
    Resource,
    /// `var g: T = …;`
    Global,
    /// `const C: T = …;`
    Constant,
    /// `fn f(…)`
    Function,
    /// `@E …;`
    Event,
    /// `$B { … }`
    Behaviour,
    /// `#(…) @E { … }`
    Rule,
    /// `let x = …;`, a parameter, a binding or a loop variable.
    Local,
    /// `type P = { … };` or `enum M { … }`.
    Type,
}

impl Kind {
    /// Its name, as a hover or an outline says it.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Sensor => "sensor",
            Kind::Extern => "extern",
            Kind::Resource => "resource",
            Kind::Global => "global",
            Kind::Constant => "constant",
            Kind::Function => "function",
            Kind::Event => "event",
            Kind::Behaviour => "behaviour",
            Kind::Rule => "rule",
            Kind::Local => "local",
            Kind::Type => "type",
        }
    }
}

/// A declaration: what, where its name is, and what a hover says.
#[derive(Clone, Debug, PartialEq)]
pub struct Decl {
    /// What it declares.
    pub kind: Kind,
    /// The name as written (without `@` or `$`); a rule's is `#R @Event`.
    pub name: String,
    /// The file it is in, when it is not the analysed one (an import).
    pub file: Option<String>,
    /// The name's bytes in its file.
    pub at: Range<usize>,
    /// The whole declaration's bytes in its file.
    pub span: Range<usize>,
    /// One line of Markdown: its kind and type.
    pub detail: String,
}

/// One analysis of one text.
pub struct Analysis {
    text: String,
    /// The program's files joined (the analysed one last), as checked.
    joined: String,
    /// Each imported file's name and bytes in `joined`.
    files: Vec<(String, Range<usize>)>,
    /// Where the analysed text starts in `joined`.
    base: usize,
    checked: Checked,
    decls: Vec<Decl>,
    /// Every name token: its bytes and the declaration it names.
    uses: Vec<(Range<usize>, Option<usize>)>,
    /// Every `import "path";`: the path literal's bytes and the path as
    /// written.
    imports: Vec<(Range<usize>, String)>,
    /// Uses of the program's names in the imported files: the file, the
    /// bytes in it, the declaration.
    elsewhere: Vec<(String, Range<usize>, usize)>,
    /// Declarations by namespace (0: values, 1: events, 2: behaviours)
    /// and name: each token is resolved in one look-up.
    /// (Looked up, never iterated: its order cannot show.)
    by_name: std::collections::HashMap<String, [Option<usize>; 3]>,
}

/// The keywords, for completion: the lexer's list.
pub use rpl_compiler::lexer::KEYWORDS;

impl Analysis {
    /// Checks `text` and indexes its names. With the file's `path`, its
    /// imports are read too (relative to it), as `rpl check` reads them.
    pub fn new(text: &str, path: Option<&std::path::Path>) -> Analysis {
        Analysis::new_in(text, path, None)
    }

    /// [`Analysis::new`], imports kept inside `root` (the editor's
    /// workspace folder) when the file is in it, else inside the file's
    /// own folder: an editor's server reads nothing outside them.
    pub fn new_in(
        text: &str,
        path: Option<&std::path::Path>,
        root: Option<&std::path::Path>,
    ) -> Analysis {
        let (checked, joined, files, base) = match path {
            Some(p) => {
                let root = root
                    .filter(|r| {
                        let (r, f) = (std::fs::canonicalize(r), std::fs::canonicalize(p));
                        matches!((r, f), (Ok(r), Ok(f)) if f.starts_with(&r))
                    })
                    .map(std::path::Path::to_path_buf)
                    .unwrap_or_else(|| {
                        p.parent().unwrap_or(std::path::Path::new("")).to_path_buf()
                    });
                let (sources, load) =
                    rpl_compiler::sources::Sources::load_main_in(p, text.to_owned(), &root);
                let checked = rpl_compiler::check_sources(&sources, load);
                let all = sources.files();
                let base = all.last().map_or(0, |f| f.start);
                let files = all[..all.len().saturating_sub(1)]
                    .iter()
                    .map(|f| (f.name.clone(), f.start..f.end))
                    .collect();
                (checked, sources.text().to_owned(), files, base)
            }
            None => (rpl_compiler::check(text), text.to_owned(), Vec::new(), 0),
        };
        let mut a = Analysis {
            text: text.to_owned(),
            joined,
            files,
            base,
            checked,
            decls: Vec::new(),
            uses: Vec::new(),
            imports: Vec::new(),
            elsewhere: Vec::new(),
            by_name: std::collections::HashMap::new(),
        };
        a.declarations();
        for (i, d) in a.decls.iter().enumerate() {
            let ns = match d.kind {
                Kind::Event => 1,
                Kind::Behaviour => 2,
                Kind::Rule | Kind::Local => continue,
                _ => 0,
            };
            let slot = &mut a.by_name.entry(d.name.clone()).or_insert([None; 3])[ns];
            if slot.is_none() {
                *slot = Some(i);
            }
        }
        a.index_uses();
        a.index_locals();
        a
    }

    /// Each local of the analysed text becomes a declaration, and the
    /// tokens the compiler resolved to it name it (over any global of the
    /// same name they were matched to by token).
    fn index_locals(&mut self) {
        let base = self.base;
        let mine = |s: rpl_compiler::Span| -> Option<Range<usize>> {
            let (l, r) = (s.start as usize, s.end as usize);
            (l >= base && r > l).then(|| l - base..r - base)
        };
        let mut by_decl: std::collections::BTreeMap<usize, usize> = Default::default();
        // The fields apart: the checker's list is read while the
        // declarations and uses are written.
        let Analysis {
            checked,
            decls,
            uses,
            text,
            ..
        } = self;
        let refs = &checked.analysis.locals;
        for r in refs.iter().filter(|r| r.at == r.decl) {
            let Some(at) = mine(r.at) else { continue };
            by_decl.entry(at.start).or_insert_with(|| {
                let name = text[at.clone()].to_owned();
                decls.push(Decl {
                    kind: Kind::Local,
                    detail: format!("local `{name}`: {}", r.ty),
                    name,
                    file: None,
                    at: at.clone(),
                    span: at.clone(),
                });
                decls.len() - 1
            });
        }
        for r in refs {
            let (Some(at), Some(decl)) = (mine(r.at), mine(r.decl)) else {
                continue;
            };
            let Some(&d) = by_decl.get(&decl.start) else {
                continue;
            };
            let i = uses.partition_point(|(u, _)| u.start < at.start);
            match uses.get_mut(i) {
                Some((u, slot)) if *u == at => *slot = Some(d),
                _ => {}
            }
        }
    }

    /// A span of the joined text as (file, bytes in that file); `None`
    /// for the analysed text.
    fn locate(&self, r: Range<usize>) -> (Option<String>, Range<usize>) {
        if r.start >= self.base {
            return (None, r.start - self.base..r.end.saturating_sub(self.base));
        }
        match self
            .files
            .iter()
            .find(|(_, f)| f.start <= r.start && r.start < f.end)
        {
            Some((name, f)) => (Some(name.clone()), r.start - f.start..r.end - f.start),
            None => (None, 0..0),
        }
    }

    /// The text analysed.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The compiler's diagnostics in the analysed text, with their
    /// bytes in it (those of imported files are theirs to show).
    pub fn diagnostics(&self) -> Vec<(Range<usize>, &Diagnostic)> {
        self.checked
            .diagnostics
            .iter()
            .filter(|d| d.span.start as usize >= self.base)
            .map(|d| {
                let r = d.span.start as usize - self.base..d.span.end as usize - self.base;
                (r, d)
            })
            .collect()
    }

    /// Whether `d` is an error (else a warning).
    pub fn is_error(d: &Diagnostic) -> bool {
        d.severity() == Severity::Error
    }

    /// Every declaration of the analysed text, in its order.
    pub fn declarations_in_order(&self) -> Vec<&Decl> {
        let mut v: Vec<&Decl> = self
            .decls
            .iter()
            .filter(|d| d.file.is_none() && d.kind != Kind::Local)
            .collect();
        v.sort_by_key(|d| d.span.start);
        v
    }

    /// The first whole-word `name` in `range` of the joined text, or the
    /// range.
    fn name_in(&self, name: &str, range: Range<usize>) -> Range<usize> {
        let hay = self.joined.get(range.clone()).unwrap_or("");
        let word = |c: char| c.is_alphanumeric() || c == '_';
        let mut from = 0;
        while let Some(i) = hay[from..].find(name) {
            let s = from + i;
            let e = s + name.len();
            let before = hay[..s].chars().next_back().is_none_or(|c| !word(c));
            let after = hay[e..].chars().next().is_none_or(|c| !word(c));
            if before && after {
                return range.start + s..range.start + e;
            }
            from = e;
        }
        range
    }

    fn decl(&self, kind: Kind, name: &str, span: rpl_compiler::Span, detail: String) -> Decl {
        let span = span.start as usize..span.end as usize;
        let at = self.name_in(name, span.clone());
        let (file, at) = self.locate(at);
        let (_, span) = self.locate(span);
        Decl {
            kind,
            name: name.to_owned(),
            file,
            at,
            span,
            detail,
        }
    }

    fn declarations(&mut self) {
        let decls = self.collect_declarations();
        self.decls = decls;
    }

    fn collect_declarations(&self) -> Vec<Decl> {
        let s = &self.checked.analysis.symbols;
        let module = &self.checked.module;
        let mut decls = Vec::new();
        let bounds: std::collections::BTreeMap<&str, u32> = module
            .as_ref()
            .map(|m| m.funcs.iter().map(|f| (f.name.as_str(), f.bound)).collect())
            .unwrap_or_default();
        let bound = |func: &str| bounds.get(func).copied();
        let types = |ts: &[rpl_bytecode::Type]| {
            ts.iter()
                .map(|t| t.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        for x in &s.sensors {
            decls.push(self.decl(
                Kind::Sensor,
                &x.name,
                x.span,
                format!("sensor `{}`: {}", x.name, x.ty),
            ));
        }
        for x in &s.externs {
            let ret = if x.ret == rpl_bytecode::Type::Unit {
                String::new()
            } else {
                format!(" -> {}", x.ret)
            };
            let a = if x.is_async { "async " } else { "" };
            let detail = format!("extern {a}fn `{}`({}){ret}", x.name, types(&x.params));
            decls.push(self.decl(Kind::Extern, &x.name, x.span, detail));
        }
        for (name, span) in &s.resources {
            decls.push(self.decl(Kind::Resource, name, *span, format!("resource `{name}`")));
        }
        for g in &s.globals {
            let (kind, word) = if g.is_const {
                (Kind::Constant, "const")
            } else {
                (Kind::Global, "var")
            };
            decls.push(self.decl(
                kind,
                &g.name,
                g.span,
                format!("{word} `{}`: {}", g.name, g.ty),
            ));
        }
        for f in &s.fns {
            let ret = if f.ret == rpl_bytecode::Type::Unit {
                String::new()
            } else {
                format!(" -> {}", f.ret)
            };
            let b = bound(&f.name)
                .filter(|b| *b > 0)
                .map(|b| format!("; at most {b} instructions from bounded code"))
                .unwrap_or_default();
            decls.push(self.decl(
                Kind::Function,
                &f.name,
                f.span,
                format!("fn `{}`({}){ret}{b}", f.name, types(&f.params)),
            ));
        }
        for e in s.events.iter().filter(|e| !e.builtin) {
            let outs = e
                .outputs
                .iter()
                .map(|(n, t)| format!("{n}: {t}"))
                .collect::<Vec<_>>()
                .join(", ");
            let how = match e.kind {
                rpl_compiler::sema::symbols::EventKind::Detector => {
                    let ins: Vec<&str> = e
                        .inputs
                        .iter()
                        .filter_map(|&i| s.sensors.get(i as usize).map(|x| x.name.as_str()))
                        .collect();
                    let b = bound(&format!("@{}.detector", e.name))
                        .map(|b| format!(", at most {b} instructions a run"))
                        .unwrap_or_default();
                    format!("; a detector on {}{b}", ins.join(", "))
                }
                rpl_compiler::sema::symbols::EventKind::Every(..) => "; a timer".to_owned(),
                rpl_compiler::sema::symbols::EventKind::At(..) => "; at a time of day".to_owned(),
                rpl_compiler::sema::symbols::EventKind::Plain => String::new(),
            };
            decls.push(self.decl(
                Kind::Event,
                &e.name,
                e.span,
                format!("event `@{}`({outs}){how}", e.name),
            ));
        }
        for b in &s.behaviours {
            let params = b
                .params
                .iter()
                .map(|(n, t)| format!("{n}: {t}"))
                .collect::<Vec<_>>()
                .join(", ");
            let uses: Vec<&str> = b
                .uses
                .iter()
                .filter_map(|&r| s.resources.get(r as usize).map(|x| x.0.as_str()))
                .collect();
            let uses = if uses.is_empty() {
                String::new()
            } else {
                format!(" uses {}", uses.join(", "))
            };
            let hooks: Vec<String> = ["suspend", "resume", "quit"]
                .iter()
                .filter_map(|h| {
                    bound(&format!("${}.on_{h}", b.name))
                        .map(|n| format!("on {h}: at most {n} instructions"))
                })
                .collect();
            let hooks = if hooks.is_empty() {
                String::new()
            } else {
                format!("; {}", hooks.join(", "))
            };
            decls.push(self.decl(
                Kind::Behaviour,
                &b.name,
                b.span,
                format!("behaviour `${}`({params}){uses}{hooks}", b.name),
            ));
        }
        let show = |t: &Option<rpl_compiler::ast::TypeExpr>| -> String {
            let span = t.as_ref().map(|t| t.span());
            span.and_then(|s| self.joined.get(s.start as usize..s.end as usize))
                .unwrap_or("?")
                .to_owned()
        };
        for item in &self.checked.program.items {
            match item {
                rpl_compiler::ast::Item::Type(t) => {
                    let fields: Vec<String> = t
                        .fields
                        .iter()
                        .map(|f| format!("{}: {}", f.name.name, show(&f.ty)))
                        .collect();
                    let detail = format!("type `{}` = {{ {} }}", t.name.name, fields.join(", "));
                    decls.push(self.decl(Kind::Type, &t.name.name, t.span, detail));
                }
                rpl_compiler::ast::Item::Enum(e) => {
                    let vs: Vec<&str> = e.variants.iter().map(|v| v.name.as_str()).collect();
                    let detail = format!("enum `{}` {{ {} }}", e.name.name, vs.join(", "));
                    decls.push(self.decl(Kind::Type, &e.name.name, e.span, detail));
                }
                _ => {}
            }
        }
        for (i, r) in self.checked.analysis.rules.iter().enumerate() {
            let ev = s
                .events
                .get(r.event as usize)
                .map_or("?".to_owned(), |e| e.name.clone());
            let b = bound(&format!("#{i}.0@{ev}"))
                .map(|n| format!("; its handler runs at most {n} instructions"))
                .unwrap_or_default();
            let span = r.span.start as usize..r.span.end as usize;
            // The rule's own event name, after `@` in its header.
            let head = self.joined.get(span.clone()).unwrap_or("");
            let at = head.find(&format!("@{ev}")).map_or(span.clone(), |p| {
                span.start + p + 1..span.start + p + 1 + ev.len()
            });
            let (file, at) = self.locate(at);
            let (_, span) = self.locate(span);
            decls.push(Decl {
                kind: Kind::Rule,
                name: format!("#{i} @{ev}"),
                file,
                at,
                span,
                detail: format!("rule #{i} on `@{ev}`: priority level {}{b}", r.level),
            });
        }
        decls
    }

    /// The declaration a name token names.
    fn resolve(&self, name: &str, sigil: Option<char>) -> Option<usize> {
        let slots = self.by_name.get(name)?;
        let find = |ns: usize| slots[ns];
        match sigil {
            Some('@') => find(1),
            Some('$') => find(2),
            _ => find(0).or_else(|| find(1)).or_else(|| find(2)),
        }
    }

    fn index_uses(&mut self) {
        let (uses, imports) = self.name_tokens(&self.text);
        self.uses = uses;
        self.imports = imports;
        // The imported files' uses of the program's names.
        let mut elsewhere = Vec::new();
        for (name, r) in &self.files {
            let Some(text) = self.joined.get(r.clone()) else {
                continue;
            };
            for (at, d) in self.name_tokens(text).0 {
                if let Some(d) = d {
                    elsewhere.push((name.clone(), at, d));
                }
            }
        }
        self.elsewhere = elsewhere;
    }

    /// Every name token of `text` and what it names by token (before
    /// locals are known), and its `import` paths.
    #[allow(clippy::type_complexity)]
    fn name_tokens(
        &self,
        text: &str,
    ) -> (
        Vec<(Range<usize>, Option<usize>)>,
        Vec<(Range<usize>, String)>,
    ) {
        let (mut uses, mut imports) = (Vec::new(), Vec::new());
        // The token before, as (kind, end): a sigil names only what it
        // touches.
        let mut prev: (Option<Token>, usize) = (None, usize::MAX);
        for (l, tok, r) in rpl_compiler::lexer::Lexer::new(text).flatten() {
            match &tok {
                Token::Str(path) if matches!(prev.0, Some(Token::Import)) => {
                    imports.push((l..r, path.clone()));
                }
                Token::Ident(name) => {
                    let sigil = match prev {
                        (Some(Token::At), e) if e == l => Some('@'),
                        (Some(Token::Dollar), e) if e == l => Some('$'),
                        _ => None,
                    };
                    uses.push((l..r, self.resolve(name, sigil)));
                }
                _ => {}
            }
            let keep = matches!(tok, Token::At | Token::Dollar | Token::Import);
            prev = (keep.then_some(tok), r);
        }
        (uses, imports)
    }

    /// The name token at byte `offset`, and what it names.
    fn at(&self, offset: usize) -> Option<&(Range<usize>, Option<usize>)> {
        self.uses
            .iter()
            .find(|(r, _)| r.start <= offset && offset <= r.end)
    }

    /// The declaration of the name at `offset`.
    pub fn definition(&self, offset: usize) -> Option<&Decl> {
        let (_, d) = self.at(offset)?;
        let d = &self.decls[(*d)?];
        // A rule's event name is the event's, not the rule's.
        Some(d)
    }

    /// The file an `import` at `offset` names, as written (relative to the
    /// importing file).
    pub fn import_at(&self, offset: usize) -> Option<&str> {
        self.imports
            .iter()
            .find(|(r, _)| r.start <= offset && offset <= r.end)
            .map(|(_, p)| p.as_str())
    }

    /// Every use of the name at `offset`, its declaration's name included.
    pub fn references(&self, offset: usize) -> Vec<Range<usize>> {
        let Some((_, Some(d))) = self.at(offset) else {
            return Vec::new();
        };
        let mut out: Vec<Range<usize>> = self
            .uses
            .iter()
            .filter(|(_, x)| *x == Some(*d))
            .map(|(r, _)| r.clone())
            .collect();
        let decl = &self.decls[*d];
        if decl.file.is_none() && !out.contains(&decl.at) {
            out.push(decl.at.clone());
        }
        out.sort_by_key(|r| r.start);
        out
    }

    /// Every use of the name at `offset` in the program's files: in the
    /// imported files (by file name), then [`Analysis::references`] in
    /// this one (`None`).
    pub fn references_in_files(&self, offset: usize) -> Vec<(Option<String>, Range<usize>)> {
        let Some((_, Some(d))) = self.at(offset) else {
            return Vec::new();
        };
        let decl = &self.decls[*d];
        let mut out: Vec<(Option<String>, Range<usize>)> = self
            .elsewhere
            .iter()
            .filter(|(_, _, x)| x == d)
            .map(|(f, r, _)| (Some(f.clone()), r.clone()))
            .collect();
        if let Some(f) = &decl.file {
            if !out
                .iter()
                .any(|(g, r)| g.as_ref() == Some(f) && *r == decl.at)
            {
                out.push((Some(f.clone()), decl.at.clone()));
            }
        }
        out.sort_by(|a, b| (&a.0, a.1.start).cmp(&(&b.0, b.1.start)));
        out.extend(self.references(offset).into_iter().map(|r| (None, r)));
        out
    }

    /// What a hover at `offset` says: the declaration's detail, and for the
    /// event that starts a rule, the rule's level and bound as well.
    pub fn hover(&self, offset: usize) -> Option<(Range<usize>, String)> {
        let (range, d) = self.at(offset)?;
        let mut text = self.decls[(*d)?].detail.clone();
        for r in self.decls.iter().filter(|x| x.kind == Kind::Rule) {
            if r.file.is_none() && r.at == *range {
                text = format!("{text}\n\n{}", r.detail);
            }
        }
        Some((range.clone(), text))
    }

    /// What may be typed at `offset`: after `@` the events, after `$` the
    /// behaviours, else keywords and every other name.
    pub fn completions(&self, offset: usize) -> Vec<(String, Option<Kind>)> {
        let before = self.text.get(..offset).unwrap_or("");
        let word_start = before
            .char_indices()
            .rev()
            .find(|(_, c)| !(c.is_alphanumeric() || *c == '_'))
            .map_or(0, |(i, c)| i + c.len_utf8());
        let sigil = before[..word_start].chars().next_back();
        let prefix = &before[word_start..];
        let mut out: Vec<(String, Option<Kind>)> = Vec::new();
        let names = |kinds: &[Kind]| -> Vec<(String, Option<Kind>)> {
            self.decls
                .iter()
                .filter(|d| kinds.contains(&d.kind))
                .map(|d| (d.name.clone(), Some(d.kind)))
                .collect()
        };
        match sigil {
            Some('@') => out.extend(names(&[Kind::Event])),
            Some('$') => out.extend(names(&[Kind::Behaviour])),
            _ => {
                // The locals declared before `offset` in the declaration
                // around it (those of blocks already closed included).
                let around = self.decls.iter().find(|d| {
                    d.file.is_none()
                        && d.kind != Kind::Local
                        && d.span.start <= offset
                        && offset <= d.span.end
                });
                if let Some(item) = around {
                    out.extend(
                        self.decls
                            .iter()
                            .filter(|d| {
                                d.kind == Kind::Local
                                    && item.span.start <= d.at.start
                                    && d.at.end <= offset
                            })
                            .map(|d| (d.name.clone(), Some(Kind::Local))),
                    );
                }
                out.extend(KEYWORDS.iter().map(|k| ((*k).to_owned(), None)));
                out.extend(names(&[
                    Kind::Sensor,
                    Kind::Extern,
                    Kind::Resource,
                    Kind::Global,
                    Kind::Constant,
                    Kind::Function,
                    Kind::Type,
                ]));
                out.extend(
                    rpl_stdlib::NATIVES
                        .iter()
                        .map(|n| (n.name.to_owned(), Some(Kind::Function))),
                );
            }
        }
        out.retain(|(n, _)| n.starts_with(prefix));
        out.sort();
        out.dedup();
        out
    }

    /// The edits that rename the name at `offset` to `new`, or why not.
    ///
    /// # Errors
    /// Not a declared name or a local, or `new` is not a name.
    /// (Uses in other files, which the editor has not opened, are not
    /// renamed: a declaration in an imported file is refused.)
    pub fn rename(&self, offset: usize, new: &str) -> Result<Vec<Range<usize>>, String> {
        let ok = new
            .chars()
            .next()
            .is_some_and(|c| c.is_alphabetic() || c == '_')
            && new.chars().all(|c| c.is_alphanumeric() || c == '_')
            && !KEYWORDS.contains(&new);
        if !ok {
            return Err(format!("`{new}` is not a name"));
        }
        match self.at(offset) {
            Some((_, Some(d))) if self.decls[*d].file.is_some() => {
                Err("it is declared in an imported file: rename it there".to_owned())
            }
            Some((_, Some(d))) if self.decls[*d].kind != Kind::Rule => Ok(self.references(offset)),
            _ => Err(
                "only a declared name or a local can be renamed (not a keyword or a built-in)"
                    .to_owned(),
            ),
        }
    }
}

/// Byte offsets to and from the editor's (line, UTF-16 column) positions.
pub struct Lines {
    starts: Vec<usize>,
}

impl Lines {
    /// The line starts of `text`.
    pub fn new(text: &str) -> Lines {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Lines { starts }
    }

    /// (line, UTF-16 column) of byte `offset` in `text`.
    pub fn position(&self, text: &str, offset: usize) -> (u32, u32) {
        let offset = offset.min(text.len());
        let line = self.starts.partition_point(|&s| s <= offset) - 1;
        let col: usize = text[self.starts[line]..offset]
            .chars()
            .map(char::len_utf16)
            .sum();
        (line as u32, col as u32)
    }

    /// The byte offset of (line, UTF-16 column), clamped into the text.
    pub fn offset(&self, text: &str, line: u32, col: u32) -> usize {
        let Some(&start) = self.starts.get(line as usize) else {
            return text.len();
        };
        let mut units = 0u32;
        for (i, c) in text[start..].char_indices() {
            if units >= col || c == '\n' {
                return start + i;
            }
            units += c.len_utf16() as u32;
        }
        text.len()
    }
}

#[cfg(test)]
mod tests {
    use super::{Analysis, Kind};

    /// The byte offset of the `n`th (from 0) whole-word `word` in `text`.
    fn nth(text: &str, word: &str, n: usize) -> usize {
        let word_char = |c: char| c.is_alphanumeric() || c == '_';
        text.match_indices(word)
            .map(|(i, _)| i)
            .filter(|&i| {
                let before = text[..i].chars().next_back().is_none_or(|c| !word_char(c));
                let after = text[i + word.len()..]
                    .chars()
                    .next()
                    .is_none_or(|c| !word_char(c));
                before && after
            })
            .nth(n)
            .unwrap_or_else(|| panic!("no {word} #{n}"))
    }

    fn words(text: &str, ranges: &[std::ops::Range<usize>]) -> Vec<String> {
        ranges
            .iter()
            .map(|r| format!("{}@{}", &text[r.clone()], r.start))
            .collect()
    }

    const SHADOW: &str = "\
sensor speed: float;
extern fn drive(v: float);
fn clamp(speed: float) -> float {
    let out = speed;
    if out > 1.0 {
        let out = 1.0;
        return out;
    }
    return out;
}
$Cruise(limit: float) {
    let speed = clamp(limit);
    drive(speed);
} on quit {
    drive(limit * 0.0);
}
";

    #[test]
    fn a_local_is_the_compilers_local_shadowing_included() {
        let a = Analysis::new(SHADOW, None);
        let errors: Vec<_> = a
            .diagnostics()
            .into_iter()
            .filter(|(_, d)| Analysis::is_error(d))
            .collect();
        assert!(errors.is_empty(), "{errors:?}");
        // `speed` inside `clamp` is its parameter, not the sensor.
        let p = nth(SHADOW, "speed", 1);
        let d = a.definition(p).expect("a definition");
        assert_eq!(d.kind, Kind::Local);
        assert_eq!(d.at.start, p);
        assert_eq!(d.detail, "local `speed`: float");
        let uses = a.references(nth(SHADOW, "speed", 2));
        assert_eq!(
            words(SHADOW, &uses),
            [
                format!("speed@{p}"),
                format!("speed@{}", nth(SHADOW, "speed", 2))
            ]
        );
        // The sensor keeps only its own name.
        let sensor = a.references(nth(SHADOW, "speed", 0));
        let at = nth(SHADOW, "speed", 0);
        assert_eq!(sensor, vec![at..at + 5]);
        // The inner `out` shadows the outer one inside its block only.
        let outer = a.references(nth(SHADOW, "out", 0));
        let starts: Vec<usize> = outer.iter().map(|r| r.start).collect();
        assert_eq!(
            starts,
            [0, 1, 4].map(|n| nth(SHADOW, "out", n)),
            "outer out: {:?}",
            words(SHADOW, &outer)
        );
        let inner = a.references(nth(SHADOW, "out", 3));
        let starts: Vec<usize> = inner.iter().map(|r| r.start).collect();
        assert_eq!(starts, [2, 3].map(|n| nth(SHADOW, "out", n)));
    }

    #[test]
    fn a_behaviours_parameter_reaches_its_hooks_and_renames() {
        let a = Analysis::new(SHADOW, None);
        let decl = nth(SHADOW, "limit", 0);
        let edits = a.rename(nth(SHADOW, "limit", 2), "cap").expect("renamed");
        assert_eq!(
            edits.iter().map(|r| r.start).collect::<Vec<_>>(),
            [0, 1, 2].map(|n| nth(SHADOW, "limit", n))
        );
        assert_eq!(edits[0].start, decl);
        // The hover says what it is.
        let (_, text) = a.hover(nth(SHADOW, "limit", 1)).expect("hover");
        assert_eq!(text, "local `limit`: float");
        // Locals are not in the outline.
        assert!(a
            .declarations_in_order()
            .iter()
            .all(|d| d.kind != Kind::Local));
    }

    #[test]
    fn bindings_and_loop_variables_are_locals_and_complete_in_their_item() {
        let src = "\
@Tap (n: int);
extern fn beep(k: int);
#@Tap(count) {
    for i in 0..count {
        beep(i);
    }
    beep(co);
}
";
        let a = Analysis::new(src, None);
        let count = nth(src, "count", 0);
        assert_eq!(
            a.references(nth(src, "count", 1))
                .iter()
                .map(|r| r.start)
                .collect::<Vec<_>>(),
            [count, nth(src, "count", 1)]
        );
        let i = a.references(nth(src, "i", 1));
        assert_eq!(i.len(), 2);
        assert_eq!(
            a.definition(nth(src, "i", 1)).unwrap().detail,
            "local `i`: int"
        );
        // Completion inside the rule offers its binding.
        let at = src.find("co)").unwrap() + 2;
        let names: Vec<String> = a.completions(at).into_iter().map(|c| c.0).collect();
        assert!(names.contains(&"count".to_owned()), "{names:?}");
        // and not in another item.
        let elsewhere = a.completions(src.find("beep(k").unwrap() + 5);
        assert!(elsewhere.iter().all(|c| c.0 != "count"));
    }
}
