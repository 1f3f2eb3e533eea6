//! `rpl debug`: a Debug Adapter Protocol server on stdio over a recorded
//! run (a record, or a program run on its scenario and recorded first),
//! which steps it forwards and backwards (`rpl-debug`). Any DAP client
//! drives it; VS Code's extension (`editors/vscode`) launches it.
//!
//! Threads are the green threads: id 1 is the bounded code (rules,
//! detectors, hooks), id 2 + k behaviour slot k. A move steps the thread
//! it names, from where that thread is. `docs/debugging.md` is the user's guide.

use super::framing::{read_body, Body};
use super::{Color, EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use rpl_bytecode::Module;
use rpl_debug::snapshot::Var;
use rpl_debug::{Breakpoint, Move, Session, Stopped, Why};
use rpl_harness::record::{record_run, Record};
use rpl_harness::runner::Runner;
use rpl_vm::probe::Runner as Who;
use serde_json::{json, Value as Json};
use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

/// What `rpl debug` is started with; a `launch` request may name others.
#[derive(Clone, Debug, Default)]
pub struct Args {
    /// A program (`.rpl`, `.rplc`) or a record (any other file).
    pub file: Option<PathBuf>,
    /// The scenario for a program (default: FILE.toml beside it).
    pub scenario: Option<PathBuf>,
    /// Start at this tick instead of tick 0.
    pub at: Option<u64>,
}

/// A loaded session and how its source files are named on disk.
struct Loaded {
    session: Session,
    /// Each source file of the program (the module's `files`, or the one
    /// file): its name in the module and its canonical path.
    files: Vec<(String, PathBuf)>,
}

fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Loads `file` (a record, or a program run on `scenario`) into a session.
fn load(file: &Path, scenario: Option<&Path>) -> Result<Loaded, String> {
    // A program is a source or a module; anything else is a record
    // (`.rplrec`, or the `.jsonl` a live run writes).
    let program = file.extension().is_some_and(|x| x == "rpl" || x == "rplc");
    let (program_path, rec) = if !program {
        let text = super::read_input(file)
            .map_err(|e| format!("cannot read `{}`: {e}", file.display()))?;
        let rec = Record::parse(&text).map_err(|e| format!("`{}` {e}", file.display()))?;
        (PathBuf::from(&rec.program), Some(rec))
    } else {
        (file.to_path_buf(), None)
    };
    let program =
        super::run::load_program_with(&program_path, Color::Never, false).map_err(|_| {
            format!(
                "`{}` does not compile (its diagnostics are on the adapter's stderr)",
                program_path.display()
            )
        })?;
    let rec = match rec {
        Some(r) => r,
        None => {
            let (sc, _) = super::run::load_scenario(&program_path, scenario, program.module())
                .map_err(|_| "the scenario does not read (see the adapter's stderr)".to_string())?;
            let mut runner = Runner::new(program.clone(), sc, rpl_vm::Config::default())
                .map_err(|e| e.to_string())?;
            let name = program_path.display().to_string();
            let text = record_run(&mut runner, &name)?;
            Record::parse(&text).map_err(|e| e.to_string())?
        }
    };
    let m = program.module();
    let files = if m.files.is_empty() {
        vec![(m.source_name.clone(), canonical(&program_path))]
    } else {
        m.files
            .iter()
            .map(|(name, _)| (name.clone(), canonical(Path::new(name))))
            .collect()
    };
    let session = Session::new(program, rec).map_err(|e| e.to_string())?;
    Ok(Loaded { session, files })
}

/// The DAP thread id of `who`.
fn thread_id(who: Who) -> i64 {
    match who {
        Who::Bounded => 1,
        Who::Behaviour(k) => 2 + i64::from(k),
    }
}

/// What a `variables` reference stands for, until the next stop.
#[derive(Clone)]
enum Scope {
    Vars(Vec<Var>),
    Lines(Vec<(String, String)>),
}

struct Server {
    out: std::io::Stdout,
    seq: i64,
    args: Args,
    loaded: Option<Loaded>,
    /// Variables references of the current stop.
    refs: Vec<Scope>,
    /// Line breakpoints by canonical file, then the named ones.
    lines: BTreeMap<PathBuf, Vec<Breakpoint>>,
    named: Vec<Breakpoint>,
    faults: bool,
    configured: bool,
    launched: bool,
}

impl Server {
    fn send(&mut self, mut msg: Json) {
        self.seq += 1;
        msg["seq"] = json!(self.seq);
        let text = msg.to_string();
        let mut w = self.out.lock();
        let _ = write!(w, "Content-Length: {}\r\n\r\n{text}", text.len());
        let _ = w.flush();
    }

    fn respond(&mut self, req: &Json, body: Json) {
        self.send(json!({
            "type": "response", "request_seq": req["seq"], "success": true,
            "command": req["command"], "body": body,
        }));
    }

    fn fail(&mut self, req: &Json, message: &str) {
        self.send(json!({
            "type": "response", "request_seq": req["seq"], "success": false,
            "command": req["command"], "message": message,
            "body": {"error": {"id": 1, "format": message}},
        }));
    }

    fn event(&mut self, event: &str, body: Json) {
        self.send(json!({"type": "event", "event": event, "body": body}));
    }

    fn module(&self) -> Option<&Module> {
        self.loaded.as_ref().map(|l| l.session.module())
    }

    /// The source a frame's file is, for the client.
    fn source(&self, file: &str) -> Json {
        let path = self
            .loaded
            .as_ref()
            .and_then(|l| l.files.iter().find(|f| f.0 == file))
            .map_or_else(|| PathBuf::from(file), |f| f.1.clone());
        let name = path
            .file_name()
            .map_or(file.to_owned(), |n| n.to_string_lossy().into_owned());
        json!({"name": name, "path": path.display().to_string()})
    }

    /// Gives the session every breakpoint set.
    fn apply_breakpoints(&mut self) {
        let Some(l) = self.loaded.as_mut() else {
            return;
        };
        let mut list: Vec<Breakpoint> = self.lines.values().flatten().cloned().collect();
        list.extend(self.named.iter().cloned());
        if self.faults {
            list.push(Breakpoint::Event(0));
        }
        l.session.breakpoints.list = list;
    }

    /// The joined line of line `line` of canonical file `path`.
    fn joined(&self, path: &Path, line: u32) -> Option<u32> {
        let l = self.loaded.as_ref()?;
        let m = l.session.module();
        let i = l.files.iter().position(|f| f.1 == path)?;
        // Lines count from 1: a line 0 is no line.
        let line = line.checked_sub(1)?;
        if m.files.is_empty() {
            return Some(line + 1);
        }
        m.files.get(i)?.1.checked_add(line)
    }

    /// Whether some instruction has joined line `joined`.
    fn has_code(&self, joined: u32) -> bool {
        self.module().is_some_and(|m| {
            m.funcs
                .iter()
                .any(|f| f.lines.iter().any(|l| l.1 == joined))
        })
    }

    fn stopped(&mut self, s: &Stopped) {
        self.refs.clear();
        let (reason, text) = match &s.why {
            Why::Step => ("step", String::new()),
            Why::Breakpoint(b) => ("breakpoint", b.clone()),
            Why::Start => ("step", "the start of the run".to_owned()),
            Why::End => ("step", "the end of the run".to_owned()),
        };
        let tick = s.pos.tick;
        let description = if text.is_empty() {
            format!("tick {tick}")
        } else {
            format!("{text} (tick {tick})")
        };
        let thread = s.who.map_or(1, thread_id);
        self.event(
            "stopped",
            json!({"reason": reason, "description": description, "text": text,
                   "threadId": thread, "allThreadsStopped": true,
                   "rplTick": tick, "rplStep": s.pos.step}),
        );
    }

    fn threads(&self) -> Json {
        let mut out = vec![json!({"id": 1, "name": "rules"})];
        if let Some(l) = &self.loaded {
            for t in &l.session.snapshot().threads {
                if t.who == Who::Bounded {
                    continue;
                }
                out.push(
                    json!({"id": thread_id(t.who), "name": format!("${} ({})", t.name, t.state)}),
                );
            }
        }
        json!({"threads": out})
    }

    fn stack(&self, thread: i64) -> Json {
        let Some(l) = &self.loaded else {
            return json!({"stackFrames": [], "totalFrames": 0});
        };
        let snap = l.session.snapshot();
        let frames: Vec<Json> = snap
            .threads
            .iter()
            .find(|t| thread_id(t.who) == thread)
            .map(|t| {
                t.frames
                    .iter()
                    .enumerate()
                    .map(|(i, f)| {
                        json!({"id": thread * 1000 + i as i64, "name": f.name,
                               "source": self.source(&f.file), "line": f.line, "column": 1})
                    })
                    .collect()
            })
            .unwrap_or_default();
        let n = frames.len();
        json!({"stackFrames": frames, "totalFrames": n})
    }

    fn frame_locals(&self, frame: i64) -> Vec<Var> {
        let Some(l) = &self.loaded else {
            return Vec::new();
        };
        let (thread, i) = (frame / 1000, (frame % 1000) as usize);
        l.session
            .snapshot()
            .threads
            .iter()
            .find(|t| thread_id(t.who) == thread)
            .and_then(|t| t.frames.get(i))
            .map(|f| f.locals.clone())
            .unwrap_or_default()
    }

    fn new_ref(&mut self, s: Scope) -> usize {
        self.refs.push(s);
        self.refs.len()
    }

    fn scopes(&mut self, frame: i64) -> Json {
        let Some(snap) = self.loaded.as_ref().map(|l| l.session.snapshot().clone()) else {
            return json!({"scopes": []});
        };
        let locals = self.frame_locals(frame);
        let mut scopes = Vec::new();
        let mut add = |me: &mut Server, name: &str, s: Scope, expensive: bool| {
            let r = me.new_ref(s);
            scopes.push(json!({"name": name, "variablesReference": r, "expensive": expensive}));
        };
        add(self, "Locals", Scope::Vars(locals), false);
        add(self, "Globals", Scope::Vars(snap.globals.clone()), false);
        add(self, "Sensors", Scope::Vars(snap.sensors.clone()), false);
        let rules = snap
            .rules
            .iter()
            .map(|r| {
                (
                    r.name.clone(),
                    format!(
                        "{}: {}",
                        if r.live { "live" } else { "idle" },
                        r.handlers.join(" ")
                    ),
                )
            })
            .collect();
        add(self, "Rules", Scope::Lines(rules), false);
        let res = snap
            .resources
            .iter()
            .map(|(r, h)| {
                (
                    r.clone(),
                    h.as_ref()
                        .map_or("free".to_owned(), |b| format!("held by ${b}")),
                )
            })
            .collect();
        add(self, "Resources", Scope::Lines(res), false);
        let events = snap
            .events
            .iter()
            .enumerate()
            .map(|(i, e)| (format!("[{i}]"), e.clone()))
            .collect();
        add(self, "Events of the tick", Scope::Lines(events), false);
        json!({"scopes": scopes})
    }

    fn variable(&mut self, v: &Var) -> Json {
        let Some(m) = self.module().cloned() else {
            return json!({});
        };
        let kids = v.children(&m);
        let r = if kids.is_empty() {
            0
        } else {
            self.new_ref(Scope::Vars(kids))
        };
        json!({"name": v.name, "value": v.show(&m),
               "type": rpl_bytecode::type_name(&m.types, v.ty), "variablesReference": r})
    }

    fn variables(&mut self, r: usize) -> Json {
        let Some(s) = r.checked_sub(1).and_then(|i| self.refs.get(i)).cloned() else {
            return json!({"variables": []});
        };
        let vars: Vec<Json> = match s {
            Scope::Vars(vs) => vs.iter().map(|v| self.variable(v)).collect(),
            Scope::Lines(ls) => ls
                .into_iter()
                .map(|(n, v)| json!({"name": n, "value": v, "variablesReference": 0}))
                .collect(),
        };
        json!({"variables": vars})
    }

    fn evaluate(&mut self, req: &Json) {
        let expr = req["arguments"]["expression"]
            .as_str()
            .unwrap_or("")
            .to_owned();
        let frame = req["arguments"]["frameId"].as_i64();
        let Some(l) = &self.loaded else {
            return self.fail(req, "no program is loaded");
        };
        let snap = l.session.snapshot();
        let locals = frame.map(|f| self.frame_locals(f)).unwrap_or_else(|| {
            snap.threads
                .first()
                .and_then(|t| t.frames.first())
                .map(|f| f.locals.clone())
                .unwrap_or_default()
        });
        let m = l.session.module().clone();
        let (g, s) = (snap.globals.clone(), snap.sensors.clone());
        match rpl_debug::eval::eval(&expr, &[&locals, &g, &s], &m) {
            Ok(v) => {
                let body = self.variable(&v);
                self.respond(
                    req,
                    json!({"result": body["value"], "type": body["type"],
                           "variablesReference": body["variablesReference"]}),
                );
            }
            Err(e) => self.fail(req, &e),
        }
    }

    fn launch(&mut self, req: &Json) {
        let a = &req["arguments"];
        let file = a["program"]
            .as_str()
            .or_else(|| a["record"].as_str())
            .map(PathBuf::from)
            .or_else(|| self.args.file.clone());
        let Some(file) = file else {
            return self.fail(
                req,
                "launch needs `program` (a .rpl) or `record` (a .rplrec)",
            );
        };
        let scenario = a["scenario"]
            .as_str()
            .map(PathBuf::from)
            .or_else(|| self.args.scenario.clone());
        if let Some(at) = a["at"].as_u64() {
            self.args.at = Some(at);
        }
        match load(&file, scenario.as_deref()) {
            Ok(l) => {
                self.loaded = Some(l);
                self.launched = true;
                self.apply_breakpoints();
                self.respond(req, json!({}));
                if self.configured {
                    self.entry();
                }
            }
            Err(e) => self.fail(req, &e),
        }
    }

    /// The first stop: the start of `--at`'s tick (tick 0 by default).
    fn entry(&mut self) {
        let at = self.args.at.unwrap_or(0);
        let Some(l) = self.loaded.as_mut() else {
            return;
        };
        let r = l.session.goto(rpl_debug::Pos::start(at));
        match r {
            Ok(()) => {
                let pos = l.session.pos();
                self.stopped(&Stopped {
                    why: Why::Step,
                    pos,
                    who: None,
                });
            }
            Err(e) => self.event(
                "output",
                json!({"category": "stderr", "output": format!("{e}\n")}),
            ),
        }
    }

    fn moved(&mut self, req: &Json, mv: Move, back: bool) {
        let Some(l) = self.loaded.as_mut() else {
            return self.fail(req, "no program is loaded");
        };
        // The thread asked for: 1 is the bounded code, 2 + k slot k.
        let who = req["arguments"]["threadId"].as_i64().and_then(|t| match t {
            1 => Some(Who::Bounded),
            t if t >= 2 => u32::try_from(t - 2).ok().map(Who::Behaviour),
            _ => None,
        });
        let r = if back {
            l.session.back_in(mv, who)
        } else {
            l.session.forward_in(mv, who)
        };
        match r {
            Ok(s) => {
                self.respond(req, json!({"allThreadsContinued": true}));
                self.stopped(&s);
            }
            Err(e) => self.fail(req, &e.to_string()),
        }
    }

    fn set_breakpoints(&mut self, req: &Json) {
        let a = &req["arguments"];
        let path = canonical(Path::new(a["source"]["path"].as_str().unwrap_or("")));
        let mut set = Vec::new();
        let mut answers = Vec::new();
        for b in a["breakpoints"].as_array().cloned().unwrap_or_default() {
            let line = b["line"].as_u64().unwrap_or(0) as u32;
            let condition = b["condition"]
                .as_str()
                .filter(|c| !c.trim().is_empty())
                .map(str::to_owned);
            match self.joined(&path, line) {
                Some(j) if self.has_code(j) => {
                    set.push(Breakpoint::Line {
                        joined: j,
                        condition,
                    });
                    answers.push(json!({"verified": true, "line": line}));
                }
                Some(_) => answers.push(json!({"verified": false, "line": line,
                    "message": "no code starts on this line"})),
                None => answers.push(json!({"verified": false, "line": line,
                    "message": "this file is not part of the program"})),
            }
        }
        self.lines.insert(path, set);
        self.apply_breakpoints();
        self.respond(req, json!({"breakpoints": answers}));
    }

    fn set_function_breakpoints(&mut self, req: &Json) {
        let Some(l) = &self.loaded else {
            return self.fail(req, "launch first: the names are the program's");
        };
        let (m, config) = (
            l.session.module().clone(),
            l.session.record().config.clone(),
        );
        let mut answers = Vec::new();
        self.named.clear();
        for b in req["arguments"]["breakpoints"]
            .as_array()
            .cloned()
            .unwrap_or_default()
        {
            let name = b["name"].as_str().unwrap_or("");
            match Breakpoint::parse(&m, &config, name) {
                Ok(bp) => {
                    self.named.push(bp);
                    answers.push(json!({"verified": true}));
                }
                Err(e) => answers.push(json!({"verified": false, "message": e.to_string()})),
            }
        }
        self.apply_breakpoints();
        self.respond(req, json!({"breakpoints": answers}));
    }

    /// Handles one request; `false` once the client has disconnected.
    fn handle(&mut self, req: &Json) -> bool {
        let cmd = req["command"].as_str().unwrap_or("");
        let thread = req["arguments"]["threadId"].as_i64().unwrap_or(1);
        match cmd {
            "initialize" => {
                self.respond(
                    req,
                    json!({
                        "supportsConfigurationDoneRequest": true,
                        "supportsStepBack": true,
                        "supportsConditionalBreakpoints": true,
                        "supportsFunctionBreakpoints": true,
                        "supportsEvaluateForHovers": true,
                        "supportsTerminateRequest": true,
                        "exceptionBreakpointFilters": [
                            {"filter": "faults", "label": "Faults (@Fault)", "default": false}
                        ],
                    }),
                );
                self.event("initialized", json!({}));
            }
            "launch" | "attach" => self.launch(req),
            "setBreakpoints" => self.set_breakpoints(req),
            "setFunctionBreakpoints" => self.set_function_breakpoints(req),
            "setExceptionBreakpoints" => {
                let filters = req["arguments"]["filters"]
                    .as_array()
                    .cloned()
                    .unwrap_or_default();
                self.faults = filters.iter().any(|f| f == "faults");
                self.apply_breakpoints();
                self.respond(req, json!({}));
            }
            "configurationDone" => {
                self.configured = true;
                self.respond(req, json!({}));
                if self.launched {
                    self.entry();
                }
            }
            "threads" => {
                let body = self.threads();
                self.respond(req, body);
            }
            "stackTrace" => {
                let body = self.stack(thread);
                self.respond(req, body);
            }
            "scopes" => {
                let body = self.scopes(req["arguments"]["frameId"].as_i64().unwrap_or(0));
                self.respond(req, body);
            }
            "variables" => {
                let r = req["arguments"]["variablesReference"].as_u64().unwrap_or(0) as usize;
                let body = self.variables(r);
                self.respond(req, body);
            }
            "evaluate" => self.evaluate(req),
            "continue" => self.moved(req, Move::Continue, false),
            "next" => self.moved(req, Move::StepOver, false),
            "stepIn" => self.moved(req, Move::StepIn, false),
            "stepOut" => self.moved(req, Move::StepOut, false),
            "stepBack" => self.moved(req, Move::StepIn, true),
            "reverseContinue" => self.moved(req, Move::Continue, true),
            // Not in the protocol's table: a tick forwards or back.
            "rplStepTick" => {
                let back = req["arguments"]["reverse"].as_bool().unwrap_or(false);
                self.moved(req, Move::Tick, back);
            }
            "pause" => {
                // Nothing runs between requests: the run is always paused.
                self.respond(req, json!({}));
            }
            "disconnect" | "terminate" => {
                self.respond(req, json!({}));
                self.event("terminated", json!({}));
                return false;
            }
            other => self.fail(req, &format!("`{other}` is not a request rpl debug serves")),
        }
        true
    }
}

/// Serves DAP on stdin and stdout until the client disconnects.
pub fn run(args: Args) -> i32 {
    if let Some(f) = &args.file {
        if !f.is_file() {
            eprintln!("error: `{}` is not a file", f.display());
            return EXIT_USAGE;
        }
    }
    let mut server = Server {
        out: std::io::stdout(),
        seq: 0,
        args,
        loaded: None,
        refs: Vec::new(),
        lines: BTreeMap::new(),
        named: Vec::new(),
        faults: false,
        configured: false,
        launched: false,
    };
    let stdin = std::io::stdin();
    let mut r = stdin.lock();
    serve(&mut server, &mut r)
}

fn serve(server: &mut Server, r: &mut impl BufRead) -> i32 {
    loop {
        match read_body(r) {
            Body::Bytes(b) => {
                let Ok(req) = serde_json::from_slice::<Json>(&b) else {
                    server.event(
                        "output",
                        json!({"category": "stderr", "output": "a frame that is not JSON was skipped\n"}),
                    );
                    continue;
                };
                if req["type"] != "request" {
                    continue;
                }
                if !server.handle(&req) {
                    return EXIT_OK;
                }
            }
            Body::Bad(m) => server.event(
                "output",
                json!({"category": "stderr", "output": format!("{m}\n")}),
            ),
            Body::End(None) => return EXIT_OK,
            Body::End(Some(m)) => {
                eprintln!("error: {m}");
                return EXIT_ERRORS;
            }
        }
    }
}
