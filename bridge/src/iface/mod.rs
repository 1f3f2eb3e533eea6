//! ROS 2 interfaces from their definitions: `.msg`, `.srv` and `.action`
//! files in the rosidl grammar ([`parse`]), found where a ROS user has them
//! and resolved into types ([`store`]), with their type hashes
//! ([`crate::rihs`]). Nothing about a message is restated by hand: its wire
//! layout ([`crate::cdr`]), its mapping onto RPL values ([`crate::plan`])
//! and its names on the wire all follow from the parsed description.

pub mod builtin;
pub mod parse;
pub mod store;

use std::sync::{Arc, OnceLock};

pub use store::{IfaceError, Store};

/// A primitive type, as rosidl names it in a `.msg` file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prim {
    /// `bool`
    Bool,
    /// `byte` (IDL `octet`)
    Byte,
    /// `char` (IDL `uint8`, which is how ROS 2 hashes it)
    Char,
    /// `int8`
    Int8,
    /// `uint8`
    UInt8,
    /// `int16`
    Int16,
    /// `uint16`
    UInt16,
    /// `int32`
    Int32,
    /// `uint32`
    UInt32,
    /// `int64`
    Int64,
    /// `uint64`
    UInt64,
    /// `float32`
    Float32,
    /// `float64`
    Float64,
}

/// Each primitive's `.msg` spelling, REP 2011 field type id and CDR size,
/// in one table.
const PRIMS: [(Prim, &str, u8, usize); 13] = [
    (Prim::Bool, "bool", 15, 1),
    (Prim::Byte, "byte", 16, 1),
    (Prim::Char, "char", 3, 1),
    (Prim::Int8, "int8", 2, 1),
    (Prim::UInt8, "uint8", 3, 1),
    (Prim::Int16, "int16", 4, 2),
    (Prim::UInt16, "uint16", 5, 2),
    (Prim::Int32, "int32", 6, 4),
    (Prim::UInt32, "uint32", 7, 4),
    (Prim::Int64, "int64", 8, 8),
    (Prim::UInt64, "uint64", 9, 8),
    (Prim::Float32, "float32", 10, 4),
    (Prim::Float64, "float64", 11, 8),
];

impl Prim {
    fn row(self) -> &'static (Prim, &'static str, u8, usize) {
        PRIMS
            .iter()
            .find(|r| r.0 == self)
            .expect("every primitive has a row")
    }

    /// The primitive spelt `name` in a `.msg` file.
    pub fn from_name(name: &str) -> Option<Prim> {
        PRIMS.iter().find(|r| r.1 == name).map(|r| r.0)
    }

    /// Its `.msg` spelling.
    pub fn name(self) -> &'static str {
        self.row().1
    }

    /// REP 2011's field type id (`type_description_interfaces/FieldType`).
    pub fn type_id(self) -> u8 {
        self.row().2
    }

    /// Its size and alignment in CDR.
    pub fn size(self) -> usize {
        self.row().3
    }

    /// Whether it carries an integer.
    pub fn is_int(self) -> bool {
        !matches!(self, Prim::Bool | Prim::Float32 | Prim::Float64)
    }

    /// Whether it carries a float.
    pub fn is_float(self) -> bool {
        matches!(self, Prim::Float32 | Prim::Float64)
    }

    /// The range of an integer primitive.
    pub fn range(self) -> (i128, i128) {
        match self {
            Prim::Bool => (0, 1),
            Prim::Byte | Prim::Char | Prim::UInt8 => (0, u8::MAX.into()),
            Prim::Int8 => (i8::MIN.into(), i8::MAX.into()),
            Prim::Int16 => (i16::MIN.into(), i16::MAX.into()),
            Prim::UInt16 => (0, u16::MAX.into()),
            Prim::Int32 => (i32::MIN.into(), i32::MAX.into()),
            Prim::UInt32 => (0, u32::MAX.into()),
            Prim::Int64 => (i64::MIN.into(), i64::MAX.into()),
            Prim::UInt64 => (0, u64::MAX.into()),
            Prim::Float32 | Prim::Float64 => (0, 0),
        }
    }
}

/// What one element of a field is.
#[derive(Clone, Debug)]
pub enum Base {
    /// A primitive.
    Prim(Prim),
    /// `string`, `string<=N`, `wstring`, `wstring<=N`.
    String {
        /// `wstring` (UTF-16 on the wire).
        wide: bool,
        /// `<=N`, if bounded.
        bound: Option<u32>,
    },
    /// A nested message.
    Msg(Arc<MsgType>),
}

/// How many elements a field holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arity {
    /// One.
    One,
    /// Exactly N: `T[N]`.
    Array(u32),
    /// At most N: `T[<=N]`.
    Bounded(u32),
    /// Any number: `T[]`.
    Seq,
}

/// A field's type.
#[derive(Clone, Debug)]
pub struct FieldType {
    /// The element.
    pub base: Base,
    /// How many.
    pub arity: Arity,
}

/// A literal in a definition: a constant's value or a field's default.
#[derive(Clone, Debug, PartialEq)]
pub enum Literal {
    /// `true`, `false`.
    Bool(bool),
    /// A whole number (in the field's range, checked when parsed).
    Int(i128),
    /// A float.
    Float(f64),
    /// A string.
    Str(String),
    /// An array's elements.
    List(Vec<Literal>),
}

/// A field of a message.
#[derive(Clone, Debug)]
pub struct Field {
    /// Its name.
    pub name: String,
    /// Its type.
    pub ty: FieldType,
    /// Its default value, if the definition gives one.
    pub default: Option<Literal>,
}

/// A constant of a message (`uint8 POWER_SUPPLY_STATUS_FULL = 4`).
#[derive(Clone, Debug)]
pub struct Constant {
    /// Its name.
    pub name: String,
    /// Its type: a primitive or a string.
    pub ty: Base,
    /// Its value.
    pub value: Literal,
}

/// A message type, resolved: nested types are the types themselves.
#[derive(Debug)]
pub struct MsgType {
    /// `package/msg/Name` (or `package/srv/Name_Request`, …).
    pub name: String,
    /// Its fields in declaration (and wire) order. An empty definition has
    /// the one `uint8` member ROS 2 generates for it.
    pub fields: Vec<Field>,
    /// Its constants.
    pub constants: Vec<Constant>,
    /// The file it came from, for messages.
    pub file: String,
    pub(crate) hash: OnceLock<String>,
}

/// The member rosidl gives a message with no fields.
pub const EMPTY_MEMBER: &str = "structure_needs_at_least_one_member";

impl MsgType {
    /// A message type from its parts.
    pub fn new(name: String, fields: Vec<Field>, constants: Vec<Constant>, file: String) -> Self {
        let fields = if fields.is_empty() {
            vec![Field {
                name: EMPTY_MEMBER.into(),
                ty: FieldType {
                    base: Base::Prim(Prim::UInt8),
                    arity: Arity::One,
                },
                default: None,
            }]
        } else {
            fields
        };
        MsgType {
            name,
            fields,
            constants,
            file,
            hash: OnceLock::new(),
        }
    }

    /// The field called `name`.
    pub fn field(&self, name: &str) -> Option<(usize, &Field)> {
        self.fields.iter().enumerate().find(|(_, f)| f.name == name)
    }

    /// The constant called `name`.
    pub fn constant(&self, name: &str) -> Option<&Constant> {
        self.constants.iter().find(|c| c.name == name)
    }

    /// Whether this is the generated placeholder of an empty definition.
    pub fn is_empty_placeholder(&self) -> bool {
        self.fields.len() == 1 && self.fields[0].name == EMPTY_MEMBER
    }

    /// Its field names, for messages that list them.
    pub fn field_names(&self) -> String {
        self.fields
            .iter()
            .map(|f| f.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A service type: request, response and the event message ROS 2 derives
/// for service introspection.
#[derive(Debug)]
pub struct SrvType {
    /// `package/srv/Name` (or `package/action/Name_SendGoal`, …).
    pub name: String,
    /// `…_Request`.
    pub request: Arc<MsgType>,
    /// `…_Response`.
    pub response: Arc<MsgType>,
    /// `…_Event`.
    pub event: Arc<MsgType>,
    pub(crate) hash: OnceLock<String>,
}

/// An action type: its three messages and the services and topic that
/// carry them.
#[derive(Debug)]
pub struct ActionType {
    /// `package/action/Name`.
    pub name: String,
    /// `…_Goal`.
    pub goal: Arc<MsgType>,
    /// `…_Result`.
    pub result: Arc<MsgType>,
    /// `…_Feedback`.
    pub feedback: Arc<MsgType>,
    /// `…_SendGoal`: request `goal_id`, `goal`; response `accepted`, `stamp`.
    pub send_goal: Arc<SrvType>,
    /// `…_GetResult`: request `goal_id`; response `status`, `result`.
    pub get_result: Arc<SrvType>,
    /// `…_FeedbackMessage`: `goal_id`, `feedback`.
    pub feedback_message: Arc<MsgType>,
    pub(crate) hash: OnceLock<String>,
}

/// The DDS name rmw_zenoh and the DDS rmws use for a type:
/// `std_msgs/msg/Bool` → `std_msgs::msg::dds_::Bool_`.
pub fn dds_name(ros_name: &str) -> String {
    match ros_name.rsplit_once('/') {
        Some((pkg, leaf)) => format!("{}::dds_::{leaf}_", pkg.replace('/', "::")),
        None => ros_name.to_owned(),
    }
}

impl std::fmt::Display for FieldType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.base {
            Base::Prim(p) => write!(f, "{}", p.name())?,
            Base::String { wide, bound } => {
                write!(f, "{}", if *wide { "wstring" } else { "string" })?;
                if let Some(n) = bound {
                    write!(f, "<={n}")?;
                }
            }
            Base::Msg(m) => write!(f, "{}", m.name)?,
        }
        match self.arity {
            Arity::One => Ok(()),
            Arity::Array(n) => write!(f, "[{n}]"),
            Arity::Bounded(n) => write!(f, "[<={n}]"),
            Arity::Seq => write!(f, "[]"),
        }
    }
}

/// A fresh folder holding `files` (path, text), for tests.
#[cfg(test)]
pub(crate) fn test_tree(files: &[(&str, &str)]) -> std::path::PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "rpl-iface-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&d);
    for (path, text) in files {
        let p = d.join(path);
        std::fs::create_dir_all(p.parent().expect("a file has a folder")).expect("temp dir");
        std::fs::write(p, text).expect("temp file");
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_names_follow_rmw_zenoh() {
        assert_eq!(dds_name("std_msgs/msg/Bool"), "std_msgs::msg::dds_::Bool_");
        assert_eq!(
            dds_name("std_srvs/srv/Trigger"),
            "std_srvs::srv::dds_::Trigger_"
        );
    }

    #[test]
    fn the_primitive_table_is_consistent() {
        for (p, name, id, size) in PRIMS {
            assert_eq!(Prim::from_name(name), Some(p));
            assert_eq!(p.type_id(), id);
            assert_eq!(p.size(), size);
        }
        assert_eq!(Prim::from_name("float"), None);
    }
}
