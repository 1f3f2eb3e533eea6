//! `rpl lsp` as an editor drives it: a child process spoken to in
//! JSON-RPC over stdio (Content-Length framing), on the case study.

use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

struct Server {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    next: u64,
    /// Notifications that came while waiting for a response.
    notes: Vec<Value>,
}

impl Server {
    fn start() -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_rpl"))
            .arg("lsp")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start rpl lsp");
        let stdin = child.stdin.take().expect("stdin");
        let stdout = BufReader::new(child.stdout.take().expect("stdout"));
        Server {
            child,
            stdin,
            stdout,
            next: 1,
            notes: Vec::new(),
        }
    }

    fn send(&mut self, msg: Value) {
        let body = msg.to_string();
        write!(self.stdin, "Content-Length: {}\r\n\r\n{body}", body.len()).expect("write");
        self.stdin.flush().expect("flush");
    }

    fn read(&mut self) -> Value {
        let mut len = 0usize;
        loop {
            let mut line = String::new();
            self.stdout.read_line(&mut line).expect("header");
            assert!(!line.is_empty(), "the server closed its output");
            let line = line.trim_end();
            if line.is_empty() {
                break;
            }
            if let Some(n) = line.strip_prefix("Content-Length: ") {
                len = n.parse().expect("length");
            }
        }
        let mut body = vec![0; len];
        self.stdout.read_exact(&mut body).expect("body");
        serde_json::from_slice(&body).expect("JSON")
    }

    fn request(&mut self, method: &str, params: Value) -> Value {
        let id = self.next;
        self.next += 1;
        self.send(json!({"jsonrpc": "2.0", "id": id, "method": method, "params": params}));
        loop {
            let m = self.read();
            if m.get("id") == Some(&json!(id)) {
                return m;
            }
            self.notes.push(m);
        }
    }

    fn notify(&mut self, method: &str, params: Value) {
        self.send(json!({"jsonrpc": "2.0", "method": method, "params": params}));
    }

    /// The next diagnostics published.
    fn diagnostics(&mut self) -> Vec<Value> {
        loop {
            let m = if self.notes.is_empty() {
                self.read()
            } else {
                self.notes.remove(0)
            };
            if m["method"] == "textDocument/publishDiagnostics" {
                return m["params"]["diagnostics"]
                    .as_array()
                    .cloned()
                    .unwrap_or_default();
            }
        }
    }
}

/// (line, character) of the `nth` (from 0) occurrence of `needle` on the
/// 1-based `line` of `text`, plus `into` characters.
fn pos(text: &str, line: usize, needle: &str, into: usize) -> Value {
    let l = text.lines().nth(line - 1).expect("line");
    let c = l
        .find(needle)
        .unwrap_or_else(|| panic!("{needle} on line {line}: {l}"));
    json!({"line": line - 1, "character": c + into})
}

#[test]
fn an_editor_session_on_the_case_study() {
    let path = std::fs::canonicalize("examples/elder_assistant.rpl").expect("path");
    let uri = format!("file://{}", path.display());
    let text = std::fs::read_to_string(&path).expect("read");
    let mut s = Server::start();
    let init = s.request(
        "initialize",
        json!({"processId": null, "rootUri": null, "capabilities": {}}),
    );
    let caps = &init["result"]["capabilities"];
    for c in [
        "hoverProvider",
        "definitionProvider",
        "referencesProvider",
        "renameProvider",
        "documentSymbolProvider",
        "completionProvider",
    ] {
        assert!(!caps[c].is_null(), "no {c}: {init}");
    }
    s.notify("initialized", json!({}));
    s.notify(
        "textDocument/didOpen",
        json!({"textDocument": {"uri": uri, "languageId": "rpl", "version": 1, "text": text}}),
    );
    // Diagnostics: the case study's one warning (T4 names its own event).
    let d = s.diagnostics();
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0]["code"], "W0501");
    assert_eq!(d[0]["severity"], 2);
    assert_eq!(d[0]["range"]["start"]["line"], 176);
    let doc = json!({"uri": uri});
    // Hover: a sensor's type where the detector reads it.
    let h = s.request(
        "textDocument/hover",
        json!({"textDocument": doc, "position": pos(&text, 60, "battery", 2)}),
    );
    assert_eq!(
        h["result"]["contents"]["value"], "sensor `battery`: float",
        "{h}"
    );
    // Hover on a rule's event: the rule's level and its handler's bound.
    let h = s.request(
        "textDocument/hover",
        json!({"textDocument": doc, "position": pos(&text, 177, "@HelpVoice", 3)}),
    );
    let v = h["result"]["contents"]["value"].as_str().unwrap_or("");
    assert!(
        v.contains("rule #4 on `@HelpVoice`: priority level 2"),
        "{v}"
    );
    assert!(v.contains("its handler runs at most"), "{v}");
    // Hover on a detector's event: its bound.
    let h = s.request(
        "textDocument/hover",
        json!({"textDocument": doc, "position": pos(&text, 172, "@BatteryLow", 2)}),
    );
    let v = h["result"]["contents"]["value"].as_str().unwrap_or("");
    assert!(v.contains("a detector on battery, at most"), "{v}");
    // Definition of `$CheckTrash` where a rule joins it: its declaration.
    let def = s.request(
        "textDocument/definition",
        json!({"textDocument": doc, "position": pos(&text, 156, "CheckTrash", 1)}),
    );
    assert_eq!(def["result"]["uri"], uri);
    assert_eq!(
        def["result"]["range"]["start"],
        json!({"line": 92, "character": 1}),
        "{def}"
    );
    // References of @EveryHour: its declaration, the relations and rules
    // that name it.
    let refs = s.request(
        "textDocument/references",
        json!({"textDocument": doc, "position": pos(&text, 75, "EveryHour", 0), "context": {"includeDeclaration": true}}),
    );
    let lines: Vec<u64> = refs["result"]
        .as_array()
        .expect("array")
        .iter()
        .map(|r| r["range"]["start"]["line"].as_u64().unwrap())
        .collect();
    for l in [74, 154, 171, 172, 176] {
        assert!(lines.contains(&l), "line {} not in {lines:?}", l + 1);
    }
    // Rename $CheckTrash: every use, the declaration included.
    let r = s.request(
        "textDocument/rename",
        json!({"textDocument": doc, "position": pos(&text, 93, "CheckTrash", 0), "newName": "Patrol"}),
    );
    let edits = r["result"]["changes"][&uri]
        .as_array()
        .expect("edits")
        .clone();
    assert_eq!(edits.len(), text.matches("$CheckTrash").count(), "{r}");
    assert!(edits.iter().all(|e| e["newText"] == "Patrol"));
    // A local: its definition is its `let`, and a rename reaches its uses.
    let d = s.request(
        "textDocument/definition",
        json!({"textDocument": doc, "position": pos(&text, 120, "cleared", 2)}),
    );
    assert_eq!(
        d["result"]["range"]["start"],
        pos(&text, 119, "cleared", 0),
        "{d}"
    );
    let h = s.request(
        "textDocument/hover",
        json!({"textDocument": doc, "position": pos(&text, 120, "cleared", 0)}),
    );
    assert!(
        h["result"]["contents"]["value"]
            .as_str()
            .unwrap_or("")
            .contains("local `cleared`: bool"),
        "{h}"
    );
    let r = s.request(
        "textDocument/rename",
        json!({"textDocument": doc, "position": pos(&text, 119, "cleared", 0), "newName": "free"}),
    );
    let mut at: Vec<Value> = r["result"]["changes"][&uri]
        .as_array()
        .expect("edits")
        .iter()
        .map(|e| e["range"]["start"].clone())
        .collect();
    at.sort_by_key(|p| p["line"].as_u64());
    assert_eq!(
        at,
        [pos(&text, 119, "cleared", 0), pos(&text, 120, "cleared", 0)],
        "{r}"
    );
    // A rename to a keyword is refused.
    let r = s.request(
        "textDocument/rename",
        json!({"textDocument": doc, "position": pos(&text, 93, "CheckTrash", 0), "newName": "wait"}),
    );
    assert!(
        r["error"]["message"]
            .as_str()
            .unwrap_or("")
            .contains("not a name"),
        "{r}"
    );
    // The outline.
    let sy = s.request("textDocument/documentSymbol", json!({"textDocument": doc}));
    let names: Vec<&str> = sy["result"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["name"].as_str().unwrap())
        .collect();
    for n in [
        "battery",
        "walk_to",
        "legs",
        "@EveryHour",
        "$CheckTrash",
        "#4 @HelpVoice",
    ] {
        assert!(names.contains(&n), "{n} not in {names:?}");
    }
    // Completion after `$`: the behaviours.
    let with = text.replacen("    join $CheckTrash;", "    join $Ch", 1);
    s.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": 2}, "contentChanges": [{"text": with}]}),
    );
    let d = s.diagnostics();
    assert!(
        d.iter().any(|x| x["severity"] == 1),
        "the edit is an error: {d:?}"
    );
    let c = s.request(
        "textDocument/completion",
        json!({"textDocument": doc, "position": pos(&with, 156, "$Ch", 3)}),
    );
    let labels: Vec<&str> = c["result"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["label"].as_str().unwrap())
        .collect();
    assert_eq!(labels, ["CheckTrash"], "{c}");
    // A typo: E0102 with its help, as you type.
    let typo = text.replacen("when battery < 0.2", "when batery < 0.2", 1);
    s.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": 3}, "contentChanges": [{"text": typo}]}),
    );
    let d = s.diagnostics();
    let e = d.iter().find(|x| x["code"] == "E0102").expect("E0102");
    assert!(
        e["message"]
            .as_str()
            .unwrap()
            .contains("help: did you mean `battery`?"),
        "{e}"
    );
    assert_eq!(e["range"]["start"], pos(&typo, 60, "batery", 0));
    // Formatting: the typo'd text is formatted already (no edit); a badly
    // indented one gets one whole-text edit.
    let f = s.request(
        "textDocument/formatting",
        json!({"textDocument": doc, "options": {"tabSize": 4, "insertSpaces": true}}),
    );
    assert_eq!(f["result"], json!([]), "{f}");
    let messy = typo.replacen("    when batery < 0.2", "  when   batery < 0.2", 1);
    s.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": 4}, "contentChanges": [{"text": messy}]}),
    );
    let _ = s.diagnostics();
    let f = s.request(
        "textDocument/formatting",
        json!({"textDocument": doc, "options": {"tabSize": 4, "insertSpaces": true}}),
    );
    let edits = f["result"].as_array().expect("edits");
    assert_eq!(edits.len(), 1, "{f}");
    assert_eq!(edits[0]["newText"], typo);
    // An unknown method is an error, not a crash.
    let u = s.request("textDocument/codeLens", json!({"textDocument": doc}));
    assert_eq!(u["error"]["code"], -32601);
    let sh = s.request("shutdown", Value::Null);
    assert!(sh["error"].is_null(), "{sh}");
    s.notify("exit", Value::Null);
    let status = s.child.wait().expect("wait");
    assert!(status.success(), "{status}");
}

#[test]
fn definitions_reach_into_imported_files() {
    let path = std::fs::canonicalize("tests/programs/ok/imports.rpl").expect("path");
    let lib = std::fs::canonicalize("tests/programs/lib/geometry.rpl").expect("lib");
    let uri = format!("file://{}", path.display());
    let text = std::fs::read_to_string(&path).expect("read");
    let lib_text = std::fs::read_to_string(&lib).expect("read");
    let mut s = Server::start();
    // The workspace is the corpus, which holds `lib/` beside `ok/`.
    let root = std::fs::canonicalize("tests/programs").expect("root");
    s.request(
        "initialize",
        json!({"processId": null, "rootUri": format!("file://{}", root.display()), "capabilities": {}}),
    );
    s.notify("initialized", json!({}));
    s.notify(
        "textDocument/didOpen",
        json!({"textDocument": {"uri": uri, "languageId": "rpl", "version": 1, "text": text}}),
    );
    // The imports are read: no "import is followed only from its file".
    let d = s.diagnostics();
    assert!(d.iter().all(|x| x["severity"] != 1), "{d:?}");
    let doc = json!({"uri": uri});
    // `dist` is declared in the imported file.
    let line = text
        .lines()
        .position(|l| l.contains("dist(home"))
        .expect("a call")
        + 1;
    let def = s.request(
        "textDocument/definition",
        json!({"textDocument": doc, "position": pos(&text, line, "dist", 1)}),
    );
    assert_eq!(
        def["result"]["uri"],
        format!("file://{}", lib.display()),
        "{def}"
    );
    let decl_line = lib_text
        .lines()
        .position(|l| l.contains("fn dist"))
        .expect("decl");
    assert_eq!(
        def["result"]["range"]["start"]["line"], decl_line as u64,
        "{def}"
    );
    // The import's path: the file itself.
    let def = s.request(
        "textDocument/definition",
        json!({"textDocument": doc, "position": pos(&text, 3, "geometry", 0)}),
    );
    assert_eq!(
        def["result"]["uri"],
        format!("file://{}", lib.display()),
        "{def}"
    );
    // References: the declaration there, and the use here; `Point` is
    // used in both files.
    let refs = s.request(
        "textDocument/references",
        json!({"textDocument": doc, "position": pos(&text, line, "dist", 1), "context": {"includeDeclaration": true}}),
    );
    let at: Vec<(String, u64)> = refs["result"]
        .as_array()
        .expect("refs")
        .iter()
        .map(|r| {
            (
                r["uri"].as_str().unwrap().to_owned(),
                r["range"]["start"]["line"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        at,
        [
            (format!("file://{}", lib.display()), decl_line as u64),
            (uri.clone(), line as u64 - 1)
        ],
        "{refs}"
    );
    let refs = s.request(
        "textDocument/references",
        json!({"textDocument": doc, "position": pos(&text, line, "Point", 0), "context": {"includeDeclaration": true}}),
    );
    let in_lib = refs["result"]
        .as_array()
        .expect("refs")
        .iter()
        .filter(|r| r["uri"] == format!("file://{}", lib.display()))
        .count();
    assert_eq!(in_lib, lib_text.matches("Point").count(), "{refs}");
    // A rename of a name declared there is refused (its file is not open).
    let r = s.request(
        "textDocument/rename",
        json!({"textDocument": doc, "position": pos(&text, line, "dist", 1), "newName": "distance"}),
    );
    assert!(
        r["error"]["message"]
            .as_str()
            .unwrap_or("")
            .contains("imported file"),
        "{r}"
    );
    s.request("shutdown", Value::Null);
    s.notify("exit", Value::Null);
    assert!(s.child.wait().expect("wait").success());
}

/// Issue 32, item 4: a malformed frame (bad JSON, no length) is answered
/// with a JSON-RPC error and the server keeps serving; a frame that
/// declares 10 GB is refused before anything is allocated for it, and the
/// server ends cleanly instead of aborting.
#[test]
fn bad_frames_get_errors_and_huge_ones_do_not_abort() {
    let mut s = Server::start();
    write!(s.stdin, "Content-Length: 5\r\n\r\n{{bad}}").unwrap();
    write!(s.stdin, "X-Other: 1\r\n\r\n").unwrap();
    s.stdin.flush().unwrap();
    let e1 = s.read();
    assert_eq!(e1["error"]["code"], -32700, "{e1}");
    assert!(e1["id"].is_null());
    let e2 = s.read();
    assert_eq!(e2["error"]["code"], -32600, "{e2}");
    // Still serving.
    let init = s.request(
        "initialize",
        json!({"processId": null, "rootUri": null, "capabilities": {}}),
    );
    assert!(!init["result"]["capabilities"].is_null(), "{init}");
    write!(s.stdin, "Content-Length: 10000000000\r\n\r\n").unwrap();
    s.stdin.flush().unwrap();
    let e3 = s.read();
    assert!(
        e3["error"]["message"]
            .as_str()
            .unwrap()
            .contains("over the limit"),
        "{e3}"
    );
    let status = s.child.wait().unwrap();
    assert!(
        status.code().is_some(),
        "ended with a code, not a signal: {status}"
    );
}

/// Issue 32, item 3: the server reads no import outside the workspace
/// folder (or, for a file not in it, the file's own folder).
#[test]
fn the_server_reads_no_import_outside_its_root() {
    let d = std::env::temp_dir().join(format!("rpl-lsp-root-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("ws")).unwrap();
    std::fs::write(d.join("secret.rpl"), "fn secret() -> int { return 7; }\n").unwrap();
    let path = d.join("ws/main.rpl");
    let text = "import \"../secret.rpl\";\nvar x: int = 0;\n";
    std::fs::write(&path, text).unwrap();
    let mut s = Server::start();
    s.request(
        "initialize",
        json!({"processId": null, "rootUri": format!("file://{}", d.join("ws").display()), "capabilities": {}}),
    );
    s.notify("initialized", json!({}));
    s.notify(
        "textDocument/didOpen",
        json!({"textDocument": {"uri": format!("file://{}", path.display()), "languageId": "rpl", "version": 1, "text": text}}),
    );
    let diags = s.diagnostics();
    assert!(
        diags.iter().any(|x| x["message"]
            .as_str()
            .unwrap_or("")
            .contains("outside the import root")),
        "{diags:?}"
    );
    let _ = std::fs::remove_dir_all(&d);
}
