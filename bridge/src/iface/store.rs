//! Where interfaces are found and how their names resolve. A name
//! `pkg/msg/Name` (or `pkg/Name`) is looked up as
//! `<folder>/pkg/msg/Name.msg` in each folder the binding names, then in
//! `<prefix>/share` for each entry of `AMENT_PREFIX_PATH`, as ROS 2 installs
//! them; a folder that is itself the package (`…/my_pkg` holding `msg/`)
//! works too. Types RPL's bridge knew before it read definitions (the
//! standard messages in [`super::builtin`]) are found without any folder.
//! Each type is read once; nested names resolve in the file's package.

use super::parse::{self, RawBase, RawDef, SyntaxError};
use super::{ActionType, Arity, Base, Constant, Field, FieldType, Literal, MsgType, Prim, SrvType};
use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

/// Why an interface could not be had.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum IfaceError {
    /// The name is not `pkg/kind/Name` or `pkg/Name`.
    BadName(String),
    /// No file defines it.
    NotFound {
        /// The full name.
        name: String,
        /// The folders searched, in order.
        searched: Vec<String>,
    },
    /// The file could not be read.
    Io {
        /// The file.
        file: String,
        /// Why.
        message: String,
    },
    /// The file is not in the rosidl grammar.
    Syntax {
        /// The file.
        file: String,
        /// Where and what.
        error: SyntaxError,
    },
    /// A type contains itself.
    Cycle(Vec<String>),
    /// A field's type could not be had.
    Field {
        /// The file and position of the field.
        file: String,
        /// 1-based line.
        line: u32,
        /// 1-based column.
        col: u32,
        /// The field.
        field: String,
        /// Why.
        cause: Box<IfaceError>,
    },
}

impl fmt::Display for IfaceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IfaceError::BadName(n) => write!(
                f,
                "`{n}` is not an interface name (package/msg/Name, package/srv/Name, package/action/Name or package/Name)"
            ),
            IfaceError::NotFound { name, searched } if searched.is_empty() => write!(
                f,
                "no definition of `{name}`: AMENT_PREFIX_PATH is not set and the binding names no `interfaces` folder"
            ),
            IfaceError::NotFound { name, searched } => write!(
                f,
                "no definition of `{name}` in {} (AMENT_PREFIX_PATH's share folders and the binding's `interfaces`)",
                searched.join(", ")
            ),
            IfaceError::Io { file, message } => write!(f, "{file}: {message}"),
            IfaceError::Syntax { file, error } => write!(f, "{file}:{error}"),
            IfaceError::Cycle(chain) => write!(f, "a type contains itself: {}", chain.join(" -> ")),
            IfaceError::Field {
                file,
                line,
                col,
                field,
                cause,
            } => write!(f, "{file}:{line}:{col}: field `{field}`: {cause}"),
        }
    }
}

impl std::error::Error for IfaceError {}

/// The interfaces a run can use, read on demand.
#[derive(Debug, Default)]
pub struct Store {
    folders: Vec<PathBuf>,
    msgs: BTreeMap<String, Arc<MsgType>>,
    srvs: BTreeMap<String, Arc<SrvType>>,
    actions: BTreeMap<String, Arc<ActionType>>,
}

/// The kinds of interface file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Msg,
    Srv,
    Action,
}

impl Kind {
    fn dir(self) -> &'static str {
        match self {
            Kind::Msg => "msg",
            Kind::Srv => "srv",
            Kind::Action => "action",
        }
    }

    fn sections(self) -> usize {
        match self {
            Kind::Msg => 1,
            Kind::Srv => 2,
            Kind::Action => 3,
        }
    }
}

impl Store {
    /// A store that searches `folders` in order, and nothing else (tests,
    /// and embedders that manage their own paths).
    pub fn new(folders: Vec<PathBuf>) -> Store {
        Store {
            folders,
            ..Store::default()
        }
    }

    /// A store that searches `folders`, then `<prefix>/share` for each
    /// entry of `AMENT_PREFIX_PATH` (as a sourced ROS 2 workspace sets it).
    pub fn with_ament(mut folders: Vec<PathBuf>) -> Store {
        if let Some(p) = std::env::var_os("AMENT_PREFIX_PATH") {
            folders.extend(
                std::env::split_paths(&p)
                    .filter(|p| !p.as_os_str().is_empty())
                    .map(|p| p.join("share")),
            );
        }
        Store::new(folders)
    }

    /// Searches `folders` before the ones it has.
    pub fn prepend(&mut self, mut folders: Vec<PathBuf>) {
        folders.append(&mut self.folders);
        self.folders = folders;
    }

    /// The folders searched, in order.
    pub fn folders(&self) -> &[PathBuf] {
        &self.folders
    }

    /// The message type `name` (`sensor_msgs/msg/BatteryState` or
    /// `sensor_msgs/BatteryState`).
    ///
    /// # Errors
    /// It is not found, does not parse, or a type it names cannot be had.
    pub fn message(&mut self, name: &str) -> Result<Arc<MsgType>, IfaceError> {
        let (pkg, leaf) = split(name, Kind::Msg)?;
        self.load_msg(&pkg, &leaf, &mut Vec::new())
    }

    /// The service type `name` (`std_srvs/srv/Trigger`).
    ///
    /// # Errors
    /// As for [`Store::message`].
    pub fn service(&mut self, name: &str) -> Result<Arc<SrvType>, IfaceError> {
        let (pkg, leaf) = split(name, Kind::Srv)?;
        let full = format!("{pkg}/srv/{leaf}");
        if let Some(s) = self.srvs.get(&full) {
            return Ok(s.clone());
        }
        let (file, defs) = self.read(&pkg, Kind::Srv, &leaf)?;
        let mut defs = defs.into_iter();
        let mut stack = vec![full.clone()];
        let req = self.resolve(
            &pkg,
            format!("{full}_Request"),
            defs.next().unwrap_or_default(),
            &file,
            &mut stack,
        )?;
        let resp = self.resolve(
            &pkg,
            format!("{full}_Response"),
            defs.next().unwrap_or_default(),
            &file,
            &mut stack,
        )?;
        let s = self.srv_of(full.clone(), req, resp, &mut stack)?;
        self.srvs.insert(full, s.clone());
        Ok(s)
    }

    /// The action type `name` (`nav2_msgs/action/NavigateToPose`).
    ///
    /// # Errors
    /// As for [`Store::message`].
    pub fn action(&mut self, name: &str) -> Result<Arc<ActionType>, IfaceError> {
        let (pkg, leaf) = split(name, Kind::Action)?;
        let full = format!("{pkg}/action/{leaf}");
        if let Some(a) = self.actions.get(&full) {
            return Ok(a.clone());
        }
        let (file, defs) = self.read(&pkg, Kind::Action, &leaf)?;
        let mut defs = defs.into_iter();
        let mut stack = vec![full.clone()];
        let mut part = |s: &mut Self, suffix: &str, stack: &mut Vec<String>| {
            s.resolve(
                &pkg,
                format!("{full}_{suffix}"),
                defs.next().unwrap_or_default(),
                &file,
                stack,
            )
        };
        let goal = part(self, "Goal", &mut stack)?;
        let result = part(self, "Result", &mut stack)?;
        let feedback = part(self, "Feedback", &mut stack)?;
        let uuid = self.load_msg("unique_identifier_msgs", "UUID", &mut stack)?;
        let time = self.load_msg("builtin_interfaces", "Time", &mut stack)?;
        let one = |name: &str, base: Base| Field {
            name: name.into(),
            ty: FieldType {
                base,
                arity: Arity::One,
            },
            default: None,
        };
        let msg = |name: String, fields: Vec<Field>| {
            Arc::new(MsgType::new(name, fields, Vec::new(), file.clone()))
        };
        let send_goal = self.srv_of(
            format!("{full}_SendGoal"),
            msg(
                format!("{full}_SendGoal_Request"),
                vec![
                    one("goal_id", Base::Msg(uuid.clone())),
                    one("goal", Base::Msg(goal.clone())),
                ],
            ),
            msg(
                format!("{full}_SendGoal_Response"),
                vec![
                    one("accepted", Base::Prim(Prim::Bool)),
                    one("stamp", Base::Msg(time)),
                ],
            ),
            &mut stack,
        )?;
        let get_result = self.srv_of(
            format!("{full}_GetResult"),
            msg(
                format!("{full}_GetResult_Request"),
                vec![one("goal_id", Base::Msg(uuid.clone()))],
            ),
            msg(
                format!("{full}_GetResult_Response"),
                vec![
                    one("status", Base::Prim(Prim::Int8)),
                    one("result", Base::Msg(result.clone())),
                ],
            ),
            &mut stack,
        )?;
        let feedback_message = msg(
            format!("{full}_FeedbackMessage"),
            vec![
                one("goal_id", Base::Msg(uuid)),
                one("feedback", Base::Msg(feedback.clone())),
            ],
        );
        let a = Arc::new(ActionType {
            name: full.clone(),
            goal,
            result,
            feedback,
            send_goal,
            get_result,
            feedback_message,
            hash: OnceLock::new(),
        });
        self.actions.insert(full, a.clone());
        Ok(a)
    }

    /// A service from its request and response, with the `_Event` message
    /// ROS 2 derives: `info`, then at most one request and one response.
    fn srv_of(
        &mut self,
        name: String,
        request: Arc<MsgType>,
        response: Arc<MsgType>,
        stack: &mut Vec<String>,
    ) -> Result<Arc<SrvType>, IfaceError> {
        let info = self.load_msg("service_msgs", "ServiceEventInfo", stack)?;
        let field = |n: &str, base: Base, arity| Field {
            name: n.into(),
            ty: FieldType { base, arity },
            default: None,
        };
        let event = Arc::new(MsgType::new(
            format!("{name}_Event"),
            vec![
                field("info", Base::Msg(info), Arity::One),
                field("request", Base::Msg(request.clone()), Arity::Bounded(1)),
                field("response", Base::Msg(response.clone()), Arity::Bounded(1)),
            ],
            Vec::new(),
            request.file.clone(),
        ));
        Ok(Arc::new(SrvType {
            name,
            request,
            response,
            event,
            hash: OnceLock::new(),
        }))
    }

    fn load_msg(
        &mut self,
        pkg: &str,
        leaf: &str,
        stack: &mut Vec<String>,
    ) -> Result<Arc<MsgType>, IfaceError> {
        let full = format!("{pkg}/msg/{leaf}");
        if let Some(m) = self.msgs.get(&full) {
            return Ok(m.clone());
        }
        if stack.contains(&full) {
            let mut chain = stack.clone();
            chain.push(full);
            return Err(IfaceError::Cycle(chain));
        }
        let (file, mut defs) = self.read(pkg, Kind::Msg, leaf)?;
        stack.push(full.clone());
        let m = self.resolve(pkg, full.clone(), defs.remove(0), &file, stack);
        stack.pop();
        let m = m?;
        self.msgs.insert(full, m.clone());
        Ok(m)
    }

    /// The parsed sections of `pkg/kind/leaf`, and the file they came from.
    fn read(&self, pkg: &str, kind: Kind, leaf: &str) -> Result<(String, Vec<RawDef>), IfaceError> {
        let rel = format!("{}/{leaf}.{}", kind.dir(), kind.dir());
        let mut found = None;
        for f in &self.folders {
            let candidates = [f.join(pkg).join(&rel), f.join(&rel)];
            let own = f.file_name().is_some_and(|n| n == pkg);
            for (i, c) in candidates.iter().enumerate() {
                if (i == 0 || own) && c.is_file() {
                    found = Some(c.clone());
                    break;
                }
            }
            if found.is_some() {
                break;
            }
        }
        let (file, text) = match found {
            Some(path) => {
                let file = path.display().to_string();
                let text = std::fs::read(&path).map_err(|e| IfaceError::Io {
                    file: file.clone(),
                    message: e.to_string(),
                })?;
                if text.len() > parse::MAX_FILE {
                    return Err(IfaceError::Io {
                        file,
                        message: format!("longer than {} bytes", parse::MAX_FILE),
                    });
                }
                let text = String::from_utf8(text).map_err(|_| IfaceError::Io {
                    file: file.clone(),
                    message: "not UTF-8".into(),
                })?;
                (file, text)
            }
            None => {
                let name = format!("{pkg}/{}/{leaf}", kind.dir());
                match super::builtin::find(&name) {
                    Some(text) => (format!("<builtin>/{pkg}/{rel}"), text.to_owned()),
                    None => {
                        return Err(IfaceError::NotFound {
                            name,
                            searched: self
                                .folders
                                .iter()
                                .map(|f| f.display().to_string())
                                .collect(),
                        })
                    }
                }
            }
        };
        let defs = parse::parse(&text, kind.sections()).map_err(|error| IfaceError::Syntax {
            file: file.clone(),
            error,
        })?;
        Ok((file, defs))
    }

    fn resolve(
        &mut self,
        pkg: &str,
        name: String,
        raw: RawDef,
        file: &str,
        stack: &mut Vec<String>,
    ) -> Result<Arc<MsgType>, IfaceError> {
        let mut fields = Vec::with_capacity(raw.fields.len());
        for f in raw.fields {
            let base = match f.ty.base {
                RawBase::Prim(p) => Base::Prim(p),
                RawBase::String { wide, bound } => Base::String { wide, bound },
                RawBase::Named { pkg: p, name: n } => {
                    let p = p.unwrap_or_else(|| pkg.to_owned());
                    Base::Msg(
                        self.load_msg(&p, &n, stack)
                            .map_err(|cause| IfaceError::Field {
                                file: file.to_owned(),
                                line: f.line,
                                col: f.col,
                                field: f.name.clone(),
                                cause: Box::new(cause),
                            })?,
                    )
                }
            };
            fields.push(Field {
                name: f.name,
                ty: FieldType {
                    base,
                    arity: f.ty.arity,
                },
                default: f.default,
            });
        }
        let constants = raw
            .constants
            .into_iter()
            .map(|c| Constant {
                name: c.name,
                ty: match c.base {
                    RawBase::Prim(p) => Base::Prim(p),
                    RawBase::String { wide, bound } => Base::String { wide, bound },
                    RawBase::Named { .. } => Base::Prim(Prim::UInt8),
                },
                value: c.value,
            })
            .collect();
        Ok(Arc::new(MsgType::new(
            name,
            fields,
            constants,
            file.to_owned(),
        )))
    }
}

/// `pkg/kind/Name` or `pkg/Name` → (pkg, Name), for a name of `kind`.
fn split(name: &str, kind: Kind) -> Result<(String, String), IfaceError> {
    let parts: Vec<&str> = name.split('/').collect();
    let (pkg, leaf) = match parts.as_slice() {
        [pkg, k, leaf] if *k == kind.dir() => (*pkg, *leaf),
        [pkg, leaf] => (*pkg, *leaf),
        _ => return Err(IfaceError::BadName(name.to_owned())),
    };
    let pkg_ok = pkg.starts_with(|c: char| c.is_ascii_lowercase())
        && pkg
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if !pkg_ok || !parse::is_type_name(leaf) {
        return Err(IfaceError::BadName(name.to_owned()));
    }
    Ok((pkg.to_owned(), leaf.to_owned()))
}

impl Literal {
    /// A constant's value as an integer, if it is one.
    pub fn as_int(&self) -> Option<i128> {
        match self {
            Literal::Int(i) => Some(*i),
            Literal::Bool(b) => Some(i128::from(*b)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::iface::test_tree as tree;

    #[test]
    fn nested_names_resolve_in_their_package_and_types_load_once() {
        let d = tree(&[
            ("demo/msg/Cell.msg", "float32 v\n"),
            (
                "demo/msg/Pack.msg",
                "Cell[] cells\nbuiltin_interfaces/Time stamp\nuint8 FULL=4\n",
            ),
            (
                "builtin_interfaces/msg/Time.msg",
                "int32 sec\nuint32 nanosec\n",
            ),
        ]);
        let mut s = Store::new(vec![d.clone()]);
        let p = s.message("demo/Pack").unwrap();
        assert_eq!(p.name, "demo/msg/Pack");
        let Base::Msg(cell) = &p.fields[0].ty.base else {
            panic!()
        };
        assert_eq!(cell.name, "demo/msg/Cell");
        assert_eq!(p.constant("FULL").unwrap().value, Literal::Int(4));
        let again = s.message("demo/msg/Cell").unwrap();
        assert!(Arc::ptr_eq(cell, &again));
        // A package folder itself works as a folder too.
        let mut s = Store::new(vec![d.join("demo"), d.clone()]);
        assert!(s.message("demo/msg/Pack").is_ok());
    }

    #[test]
    fn errors_name_the_file_the_line_and_the_field() {
        let d = tree(&[
            ("bad/msg/A.msg", "int32 ok\nMissing gone\n"),
            ("bad/msg/B.msg", "float x\n"),
            ("bad/msg/C.msg", "D d\n"),
            ("bad/msg/D.msg", "C c\n"),
        ]);
        let mut s = Store::new(vec![d.clone()]);
        let e = s.message("bad/A").unwrap_err().to_string();
        assert!(
            e.contains("A.msg:2:1: field `gone`: no definition of `bad/msg/Missing`"),
            "{e}"
        );
        let e = s.message("bad/B").unwrap_err().to_string();
        assert!(e.contains("B.msg:1:1:"), "{e}");
        let e = s.message("bad/C").unwrap_err().to_string();
        assert!(e.contains("contains itself"), "{e}");
        assert!(matches!(s.message("Nope"), Err(IfaceError::BadName(_))));
        assert!(matches!(
            s.message("bad/msg/lower"),
            Err(IfaceError::BadName(_))
        ));
        let e = Store::new(vec![])
            .message("x/msg/Y")
            .unwrap_err()
            .to_string();
        assert!(e.contains("AMENT_PREFIX_PATH is not set"), "{e}");
    }

    #[test]
    fn services_and_actions_derive_their_parts() {
        let d = tree(&[
            ("demo/srv/Go.srv", "float64 x\n---\nbool ok\n"),
            (
                "demo/action/Walk.action",
                "float64 dist\n---\nbool done\n---\nfloat64 left\n",
            ),
        ]);
        let mut s = Store::new(vec![d]);
        let go = s.service("demo/srv/Go").unwrap();
        assert_eq!(go.request.name, "demo/srv/Go_Request");
        assert_eq!(go.event.name, "demo/srv/Go_Event");
        assert_eq!(go.event.fields[1].ty.arity, Arity::Bounded(1));
        let w = s.action("demo/action/Walk").unwrap();
        assert_eq!(
            w.send_goal.request.name,
            "demo/action/Walk_SendGoal_Request"
        );
        assert_eq!(w.send_goal.request.field_names(), "goal_id, goal");
        assert_eq!(w.get_result.response.field_names(), "status, result");
        assert_eq!(w.feedback_message.field_names(), "goal_id, feedback");
        // Trigger's empty request has rosidl's placeholder member.
        let t = s.service("std_srvs/srv/Trigger").unwrap();
        assert!(t.request.is_empty_placeholder());
    }
}
