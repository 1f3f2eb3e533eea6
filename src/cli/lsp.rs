//! `rpl lsp`: a language server over stdio (`docs/editors.md`).
//!
//! The loop is `lsp-server`'s (rust-analyzer's, synchronous: the compiler
//! checks a file in microseconds to milliseconds, so there is no runtime
//! to schedule); the protocol's types are `lsp-types`. What the answers
//! say is `rpl_ide`. Documents are synced whole: each change re-checks
//! the text (a 10,000-line file in about 15–40 ms here, BENCHMARKS.md).

use super::{EXIT_ERRORS, EXIT_OK};
use lsp_server::{Connection, ErrorCode, Message, Notification, Request, Response};
use lsp_types::{
    CompletionItem, CompletionItemKind, CompletionOptions, CompletionResponse, Diagnostic,
    DiagnosticSeverity, DocumentSymbol, DocumentSymbolResponse, GotoDefinitionResponse, Hover,
    HoverContents, HoverProviderCapability, Location, MarkupContent, MarkupKind, NumberOrString,
    OneOf, Position, PublishDiagnosticsParams, Range, ServerCapabilities, SymbolKind,
    TextDocumentSyncCapability, TextDocumentSyncKind, TextEdit, Uri, WorkspaceEdit,
};
use rpl_ide::{Analysis, Kind, Lines};
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::str::FromStr;

/// An open document and its analysis.
struct Doc {
    analysis: Analysis,
    lines: Lines,
}

impl Doc {
    /// The document at `uri`, its imports kept inside `root`.
    fn new(uri: &Uri, text: String, root: Option<&std::path::Path>) -> Doc {
        let path = path_of(uri.as_str());
        Doc {
            lines: Lines::new(&text),
            analysis: Analysis::new_in(&text, path.as_deref(), root),
        }
    }

    fn range(&self, r: &std::ops::Range<usize>) -> Range {
        let t = self.analysis.text();
        let (a, b) = (
            self.lines.position(t, r.start),
            self.lines.position(t, r.end),
        );
        Range::new(Position::new(a.0, a.1), Position::new(b.0, b.1))
    }

    fn offset(&self, p: Position) -> usize {
        self.lines.offset(self.analysis.text(), p.line, p.character)
    }
}

/// `file://` and the absolute path.
fn file_uri(path: &std::path::Path) -> Option<Uri> {
    Uri::from_str(&format!("file://{}", path.display())).ok()
}

/// Imported files read from disk (they are not open in the editor), each
/// once per request, for the positions of bytes in them.
#[derive(Default)]
struct ImportedFiles {
    read: BTreeMap<String, Option<(Uri, String, Lines)>>,
}

impl ImportedFiles {
    /// Where bytes `r` of `file` are, if it can be read.
    fn location(&mut self, file: &str, r: &std::ops::Range<usize>) -> Option<Location> {
        let (uri, text, lines) = self
            .read
            .entry(file.to_owned())
            .or_insert_with(|| {
                // Bounded and regular files only: a FIFO would block the
                // server, a device would fill its memory.
                let bytes = rpl_compiler::sources::read_bounded(
                    std::path::Path::new(file),
                    rpl_compiler::parser::MAX_SOURCE_BYTES as u64,
                )
                .ok()?;
                let text = String::from_utf8(bytes).ok()?;
                let abs = std::fs::canonicalize(file).unwrap_or_else(|_| PathBuf::from(file));
                let lines = Lines::new(&text);
                Some((file_uri(&abs)?, text, lines))
            })
            .as_ref()?;
        let (a, b) = (lines.position(text, r.start), lines.position(text, r.end));
        Some(Location::new(
            uri.clone(),
            Range::new(Position::new(a.0, a.1), Position::new(b.0, b.1)),
        ))
    }
}

/// The file a `file://` URI names (percent escapes decoded).
fn path_of(uri: &str) -> Option<PathBuf> {
    let rest = uri.strip_prefix("file://")?;
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).unwrap_or("");
            if let Ok(b) = u8::from_str_radix(hex, 16) {
                out.push(b);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8(out).ok().map(PathBuf::from)
}

fn capabilities() -> ServerCapabilities {
    ServerCapabilities {
        text_document_sync: Some(TextDocumentSyncCapability::Kind(TextDocumentSyncKind::FULL)),
        hover_provider: Some(HoverProviderCapability::Simple(true)),
        definition_provider: Some(OneOf::Left(true)),
        references_provider: Some(OneOf::Left(true)),
        document_symbol_provider: Some(OneOf::Left(true)),
        rename_provider: Some(OneOf::Left(true)),
        document_formatting_provider: Some(OneOf::Left(true)),
        completion_provider: Some(CompletionOptions {
            trigger_characters: Some(vec!["@".into(), "$".into()]),
            ..CompletionOptions::default()
        }),
        ..ServerCapabilities::default()
    }
}

/// Serves the editor on stdin and stdout until it says `exit`.
pub fn run() -> i32 {
    let (connection, io) = super::lsp_transport::stdio();
    let caps = match serde_json::to_value(capabilities()) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_ERRORS;
        }
    };
    let params = match connection.initialize(caps) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: the editor did not initialize the server: {e}");
            // The writer may still hold the reader's last error frame.
            drop(connection);
            let _ = io.join();
            return EXIT_ERRORS;
        }
    };
    // The import root: the workspace's first folder, else its root.
    let root = params["workspaceFolders"][0]["uri"]
        .as_str()
        .or_else(|| params["rootUri"].as_str())
        .and_then(path_of);
    let code = match serve(&connection, root.as_deref()) {
        Ok(()) => EXIT_OK,
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_ERRORS
        }
    };
    drop(connection);
    if let Err(e) = io.join() {
        eprintln!("error: {e}");
        return EXIT_ERRORS;
    }
    code
}

fn serve(c: &Connection, root: Option<&std::path::Path>) -> Result<(), String> {
    let mut docs: BTreeMap<String, Doc> = BTreeMap::new();
    for msg in &c.receiver {
        match msg {
            Message::Request(req) => {
                if c.handle_shutdown(&req).map_err(|e| e.to_string())? {
                    return Ok(());
                }
                let resp = answer(&docs, req);
                c.sender
                    .send(Message::Response(resp))
                    .map_err(|e| e.to_string())?;
            }
            Message::Notification(n) => {
                if let Some(uri) = notified(&mut docs, n, root) {
                    publish(c, &docs, &uri)?;
                }
            }
            Message::Response(_) => {}
        }
    }
    Ok(())
}

/// Applies an open, change or close; the document to publish for.
fn notified(
    docs: &mut BTreeMap<String, Doc>,
    n: Notification,
    root: Option<&std::path::Path>,
) -> Option<String> {
    use lsp_types::{
        DidChangeTextDocumentParams, DidCloseTextDocumentParams, DidOpenTextDocumentParams,
    };
    match n.method.as_str() {
        "textDocument/didOpen" => {
            let p: DidOpenTextDocumentParams = serde_json::from_value(n.params).ok()?;
            let key = p.text_document.uri.as_str().to_owned();
            docs.insert(
                key.clone(),
                Doc::new(&p.text_document.uri, p.text_document.text, root),
            );
            Some(key)
        }
        "textDocument/didChange" => {
            let p: DidChangeTextDocumentParams = serde_json::from_value(n.params).ok()?;
            // Full sync: the last change is the whole text.
            let text = p.content_changes.into_iter().last()?.text;
            let key = p.text_document.uri.as_str().to_owned();
            let old = docs.insert(key.clone(), Doc::new(&p.text_document.uri, text, root));
            // Freeing the last analysis of a large file takes a few ms:
            // not on the keystroke's path.
            if let Some(old) = old {
                std::thread::spawn(move || drop(old));
            }
            Some(key)
        }
        "textDocument/didClose" => {
            let p: DidCloseTextDocumentParams = serde_json::from_value(n.params).ok()?;
            docs.remove(p.text_document.uri.as_str());
            None
        }
        _ => None,
    }
}

fn publish(c: &Connection, docs: &BTreeMap<String, Doc>, key: &str) -> Result<(), String> {
    let Some(doc) = docs.get(key) else {
        return Ok(());
    };
    let diagnostics = doc
        .analysis
        .diagnostics()
        .into_iter()
        .map(|(r, d)| {
            let mut message = d.message.clone();
            if let Some(h) = &d.help {
                message = format!("{message}\nhelp: {h}");
            }
            for n in &d.notes {
                message = format!("{message}\nnote: {n}");
            }
            Diagnostic {
                range: doc.range(&r),
                severity: Some(if Analysis::is_error(d) {
                    DiagnosticSeverity::ERROR
                } else {
                    DiagnosticSeverity::WARNING
                }),
                code: Some(NumberOrString::String(d.code.as_str().to_owned())),
                source: Some("rpl".into()),
                message,
                ..Diagnostic::default()
            }
        })
        .collect();
    let uri = Uri::from_str(key).map_err(|e| format!("{e:?}"))?;
    let params = PublishDiagnosticsParams {
        uri,
        diagnostics,
        version: None,
    };
    let n = Notification::new("textDocument/publishDiagnostics".into(), params);
    c.sender
        .send(Message::Notification(n))
        .map_err(|e| e.to_string())
}

/// `v` as JSON (the protocol's types always serialise).
macro_rules! json {
    ($v:expr) => {
        serde_json::to_value($v).unwrap_or(serde_json::Value::Null)
    };
}

fn error(id: lsp_server::RequestId, message: String) -> Response {
    Response::new_err(id, ErrorCode::InvalidParams as i32, message)
}

/// The document and position a request is about.
fn at<'d>(
    docs: &'d BTreeMap<String, Doc>,
    p: &lsp_types::TextDocumentPositionParams,
) -> Option<(&'d Doc, usize)> {
    let doc = docs.get(p.text_document.uri.as_str())?;
    Some((doc, doc.offset(p.position)))
}

fn answer(docs: &BTreeMap<String, Doc>, req: Request) -> Response {
    use lsp_types::{
        CompletionParams, DocumentSymbolParams, GotoDefinitionParams, HoverParams, ReferenceParams,
        RenameParams,
    };
    let id = req.id.clone();
    let ok = |v: serde_json::Value| Response::new_ok(id.clone(), v);
    match req.method.as_str() {
        "textDocument/hover" => {
            let Ok(p) = serde_json::from_value::<HoverParams>(req.params) else {
                return error(id, "bad hover params".into());
            };
            let Some((doc, off)) = at(docs, &p.text_document_position_params) else {
                return ok(serde_json::Value::Null);
            };
            match doc.analysis.hover(off) {
                Some((r, text)) => ok(json!(Hover {
                    contents: HoverContents::Markup(MarkupContent {
                        kind: MarkupKind::Markdown,
                        value: text,
                    }),
                    range: Some(doc.range(&r)),
                })),
                None => ok(serde_json::Value::Null),
            }
        }
        "textDocument/definition" => {
            let Ok(p) = serde_json::from_value::<GotoDefinitionParams>(req.params) else {
                return error(id, "bad definition params".into());
            };
            let uri = p.text_document_position_params.text_document.uri.clone();
            let Some((doc, off)) = at(docs, &p.text_document_position_params) else {
                return ok(serde_json::Value::Null);
            };
            // `import "nav.rpl";`: the file, relative to this one.
            if let Some(rel) = doc.analysis.import_at(off) {
                let here = path_of(uri.as_str());
                let file = here
                    .as_deref()
                    .and_then(|h| h.parent())
                    .map(|d| d.join(rel));
                let target = file
                    .and_then(|f| std::fs::canonicalize(f).ok())
                    .and_then(|f| file_uri(&f));
                return match target {
                    Some(u) => ok(json!(GotoDefinitionResponse::Scalar(Location::new(
                        u,
                        Range::new(Position::new(0, 0), Position::new(0, 0))
                    )))),
                    None => ok(serde_json::Value::Null),
                };
            }
            let Some(d) = doc.analysis.definition(off) else {
                return ok(serde_json::Value::Null);
            };
            let location = match &d.file {
                None => Location::new(uri, doc.range(&d.at)),
                Some(file) => match ImportedFiles::default().location(file, &d.at) {
                    Some(l) => l,
                    None => return ok(serde_json::Value::Null),
                },
            };
            ok(json!(GotoDefinitionResponse::Scalar(location)))
        }
        "textDocument/references" => {
            let Ok(p) = serde_json::from_value::<ReferenceParams>(req.params) else {
                return error(id, "bad references params".into());
            };
            let uri = p.text_document_position.text_document.uri.clone();
            let Some((doc, off)) = at(docs, &p.text_document_position) else {
                return ok(json!(Vec::<Location>::new()));
            };
            // This file's uses, and those in the files it imports.
            let mut files = ImportedFiles::default();
            let refs: Vec<Location> = doc
                .analysis
                .references_in_files(off)
                .into_iter()
                .filter_map(|(file, r)| match file {
                    None => Some(Location::new(uri.clone(), doc.range(&r))),
                    Some(f) => files.location(&f, &r),
                })
                .collect();
            ok(json!(refs))
        }
        "textDocument/rename" => {
            let Ok(p) = serde_json::from_value::<RenameParams>(req.params) else {
                return error(id, "bad rename params".into());
            };
            let uri = p.text_document_position.text_document.uri.clone();
            let Some((doc, off)) = at(docs, &p.text_document_position) else {
                return error(id, "the document is not open".into());
            };
            match doc.analysis.rename(off, &p.new_name) {
                Ok(ranges) => {
                    let edits: Vec<TextEdit> = ranges
                        .iter()
                        .map(|r| TextEdit::new(doc.range(r), p.new_name.clone()))
                        .collect();
                    // lsp-types keys the edits by `Uri`, which clippy calls a
                    // mutable key type (interior mutability inside
                    // fluent-uri); this map is built once and not mutated
                    // through its keys.
                    #[allow(clippy::mutable_key_type)]
                    let mut changes = HashMap::new();
                    changes.insert(uri, edits);
                    ok(json!(WorkspaceEdit::new(changes)))
                }
                Err(why) => error(id, why),
            }
        }
        "textDocument/formatting" => {
            let Ok(p) = serde_json::from_value::<lsp_types::DocumentFormattingParams>(req.params)
            else {
                return error(id, "bad formatting params".into());
            };
            let Some(doc) = docs.get(p.text_document.uri.as_str()) else {
                return ok(json!(Vec::<TextEdit>::new()));
            };
            let text = doc.analysis.text();
            match rpl_compiler::formatter::format(text) {
                // One edit: the whole text, when it changes.
                Ok(f) if f != text => {
                    ok(json!(vec![TextEdit::new(doc.range(&(0..text.len())), f)]))
                }
                Ok(_) => ok(json!(Vec::<TextEdit>::new())),
                Err(why) => error(id, format!("not formatted: {why}; `rpl check` says where")),
            }
        }
        "textDocument/documentSymbol" => {
            let Ok(p) = serde_json::from_value::<DocumentSymbolParams>(req.params) else {
                return error(id, "bad documentSymbol params".into());
            };
            let Some(doc) = docs.get(p.text_document.uri.as_str()) else {
                return ok(json!(Vec::<DocumentSymbol>::new()));
            };
            #[allow(deprecated)] // `deprecated` is a required field.
            let symbols: Vec<DocumentSymbol> = doc
                .analysis
                .declarations_in_order()
                .into_iter()
                .map(|d| DocumentSymbol {
                    name: match d.kind {
                        Kind::Event => format!("@{}", d.name),
                        Kind::Behaviour => format!("${}", d.name),
                        _ => d.name.clone(),
                    },
                    detail: Some(d.detail.clone()),
                    kind: symbol_kind(d.kind),
                    tags: None,
                    deprecated: None,
                    range: doc.range(&d.span),
                    selection_range: doc.range(&d.at),
                    children: None,
                })
                .collect();
            ok(json!(DocumentSymbolResponse::Nested(symbols)))
        }
        "textDocument/completion" => {
            let Ok(p) = serde_json::from_value::<CompletionParams>(req.params) else {
                return error(id, "bad completion params".into());
            };
            let Some((doc, off)) = at(docs, &p.text_document_position) else {
                return ok(serde_json::Value::Null);
            };
            let items: Vec<CompletionItem> = doc
                .analysis
                .completions(off)
                .into_iter()
                .map(|(label, kind)| CompletionItem {
                    label,
                    kind: Some(match kind {
                        None => CompletionItemKind::KEYWORD,
                        Some(Kind::Function | Kind::Extern) => CompletionItemKind::FUNCTION,
                        Some(Kind::Event) => CompletionItemKind::EVENT,
                        Some(Kind::Behaviour) => CompletionItemKind::CLASS,
                        Some(Kind::Constant) => CompletionItemKind::CONSTANT,
                        Some(_) => CompletionItemKind::VARIABLE,
                    }),
                    ..CompletionItem::default()
                })
                .collect();
            ok(json!(CompletionResponse::Array(items)))
        }
        other => Response::new_err(
            id,
            ErrorCode::MethodNotFound as i32,
            format!("`{other}` is not supported (docs/editors.md lists what is)"),
        ),
    }
}

fn symbol_kind(k: Kind) -> SymbolKind {
    match k {
        Kind::Sensor => SymbolKind::FIELD,
        Kind::Extern | Kind::Function => SymbolKind::FUNCTION,
        Kind::Resource => SymbolKind::OBJECT,
        Kind::Global | Kind::Local => SymbolKind::VARIABLE,
        Kind::Constant => SymbolKind::CONSTANT,
        Kind::Event => SymbolKind::EVENT,
        Kind::Behaviour => SymbolKind::CLASS,
        Kind::Type => SymbolKind::STRUCT,
        Kind::Rule => SymbolKind::METHOD,
    }
}
