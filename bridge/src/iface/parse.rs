//! The rosidl grammar of `.msg` files, and of `.srv` and `.action` files as
//! sections of it split by `---` lines. A line is a field
//! (`type name [default]`), a constant (`type NAME=value`), a comment or
//! blank. Types are primitives, `string`/`wstring` with an optional `<=N`
//! bound, or message names (`Name`, `pkg/Name`, and `Header`, which means
//! `std_msgs/Header`), each with an optional `[N]`, `[<=N]` or `[]`.
//! Nothing here resolves names: that is [`super::store`].

use super::{Arity, Literal, Prim};
use std::fmt;

/// An element type as written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RawBase {
    /// A primitive.
    Prim(Prim),
    /// `string` / `wstring`, maybe bounded.
    String {
        /// `wstring`.
        wide: bool,
        /// `<=N`.
        bound: Option<u32>,
    },
    /// A message name: the package if given, and the type.
    Named {
        /// `pkg` in `pkg/Name`; `None` means the file's own package.
        pkg: Option<String>,
        /// `Name`.
        name: String,
    },
}

/// A field type as written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RawType {
    /// The element.
    pub base: RawBase,
    /// How many.
    pub arity: Arity,
}

/// A field as written.
#[derive(Clone, Debug, PartialEq)]
pub struct RawField {
    /// Its name.
    pub name: String,
    /// Its type.
    pub ty: RawType,
    /// Its default.
    pub default: Option<Literal>,
    /// Where it is (1-based line and column).
    pub line: u32,
    /// The column of its type.
    pub col: u32,
}

/// A constant as written.
#[derive(Clone, Debug, PartialEq)]
pub struct RawConst {
    /// Its name.
    pub name: String,
    /// Its type (a primitive or a string).
    pub base: RawBase,
    /// Its value.
    pub value: Literal,
}

/// One section of a definition: a message, a request, a goal, …
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawDef {
    /// The fields, in order.
    pub fields: Vec<RawField>,
    /// The constants, in order.
    pub constants: Vec<RawConst>,
}

/// What is wrong, and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SyntaxError {
    /// 1-based line.
    pub line: u32,
    /// 1-based column.
    pub col: u32,
    /// What.
    pub message: String,
}

impl fmt::Display for SyntaxError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.line, self.col, self.message)
    }
}

/// The longest definition file read, so that a hostile file cannot make
/// the parser work without bound.
pub const MAX_FILE: usize = 1 << 20;

/// Parses a definition of `sections` parts (1: `.msg`, 2: `.srv`, 3:
/// `.action`) split by lines that hold `---`.
///
/// # Errors
/// The first line that is not a field, a constant, a comment or blank, or
/// the wrong number of sections.
pub fn parse(text: &str, sections: usize) -> Result<Vec<RawDef>, SyntaxError> {
    if text.len() > MAX_FILE {
        return Err(SyntaxError {
            line: 1,
            col: 1,
            message: format!("longer than {MAX_FILE} bytes"),
        });
    }
    let mut out = vec![RawDef::default()];
    let mut last_line = 1;
    for (i, raw) in text.lines().enumerate() {
        let line = i as u32 + 1;
        last_line = line;
        let body = strip_comment(raw).trim_end();
        if body.trim().is_empty() {
            continue;
        }
        if body.trim() == "---" {
            if out.len() == sections {
                return Err(err(
                    line,
                    1,
                    format!(
                        "a {} has {sections} section(s); this `---` starts one more",
                        kind(sections)
                    ),
                ));
            }
            out.push(RawDef::default());
            continue;
        }
        let def = out.last_mut().expect("starts with one section");
        parse_line(body, line, def)?;
    }
    if out.len() != sections {
        return Err(err(
            last_line,
            1,
            format!(
                "a {} has {sections} sections split by `---`; this file has {}",
                kind(sections),
                out.len()
            ),
        ));
    }
    Ok(out)
}

fn kind(sections: usize) -> &'static str {
    match sections {
        1 => ".msg file",
        2 => ".srv file",
        _ => ".action file",
    }
}

fn err(line: u32, col: u32, message: impl Into<String>) -> SyntaxError {
    SyntaxError {
        line,
        col,
        message: message.into(),
    }
}

/// Refuses a second `what` (`field`, `constant`) named `name`, at `at`.
fn defined_once(taken: bool, what: &str, name: &str, at: (u32, u32)) -> Result<(), SyntaxError> {
    if taken {
        return Err(err(at.0, at.1, format!("{what} `{name}` is defined twice")));
    }
    Ok(())
}

/// The characters of `text` that stand outside quoted strings (`"…"` or
/// `'…'`, with `\` escapes), with their byte offsets; and, once the
/// iterator is done, whether a string was left open.
struct Unquoted<'a> {
    chars: core::str::CharIndices<'a>,
    quote: Option<char>,
}

impl<'a> Unquoted<'a> {
    fn new(text: &'a str) -> Unquoted<'a> {
        Unquoted {
            chars: text.char_indices(),
            quote: None,
        }
    }
}

impl Iterator for Unquoted<'_> {
    type Item = (usize, char);
    fn next(&mut self) -> Option<(usize, char)> {
        let mut escaped = false;
        for (i, c) in self.chars.by_ref() {
            match (self.quote, c) {
                (Some(_), '\\') if !escaped => {
                    escaped = true;
                    continue;
                }
                (Some(q), c) if c == q && !escaped => self.quote = None,
                (Some(_), _) => {}
                (None, '"' | '\'') => self.quote = Some(c),
                (None, c) => return Some((i, c)),
            }
            escaped = false;
        }
        None
    }
}

/// The line up to a `#` that is not inside quotes.
fn strip_comment(line: &str) -> &str {
    match Unquoted::new(line).find(|&(_, c)| c == '#') {
        Some((i, _)) => &line[..i],
        None => line,
    }
}

fn parse_line(body: &str, line: u32, def: &mut RawDef) -> Result<(), SyntaxError> {
    let start = body.len() - body.trim_start().len();
    let rest = &body[start..];
    let ty_end = rest.find(char::is_whitespace).unwrap_or(rest.len());
    let (ty_text, after) = rest.split_at(ty_end);
    let col = start as u32 + 1;
    let ty = parse_type(ty_text).map_err(|m| err(line, col, m))?;
    let name_start = after.len() - after.trim_start().len();
    let after = after.trim_start();
    let name_col = col + ty_end as u32 + name_start as u32;
    let name_end = after
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(after.len());
    let (name, tail) = after.split_at(name_end);
    if name.is_empty() {
        return Err(err(
            line,
            name_col,
            "a field name or a constant must follow the type",
        ));
    }
    let tail_trim = tail.trim_start();
    let value_col = name_col + name_end as u32 + (tail.len() - tail_trim.len()) as u32;
    if let Some(value) = tail_trim.strip_prefix('=') {
        // A constant.
        if !is_constant_name(name) {
            return Err(err(line, name_col, format!("constant `{name}`: a constant's name is upper case (A-Z, 0-9, _), starting with a letter")));
        }
        if ty.arity != Arity::One || matches!(ty.base, RawBase::Named { .. }) {
            return Err(err(
                line,
                col,
                "a constant is a primitive or a string, not an array or a message",
            ));
        }
        let value = literal(value.trim(), &ty.base, Arity::One)
            .map_err(|m| err(line, value_col + 1, format!("constant `{name}`: {m}")))?;
        defined_once(
            def.constants.iter().any(|c| c.name == name),
            "constant",
            name,
            (line, name_col),
        )?;
        def.constants.push(RawConst {
            name: name.to_owned(),
            base: ty.base,
            value,
        });
        return Ok(());
    }
    if !tail.is_empty() && !tail.starts_with(char::is_whitespace) {
        return Err(err(
            line,
            name_col,
            format!(
                "`{}` is not a field name (a-z, 0-9, _)",
                after.split_whitespace().next().unwrap_or(after)
            ),
        ));
    }
    if !is_field_name(name) {
        return Err(err(line, name_col, format!("field `{name}`: a field's name is lower case (a-z, 0-9, _), starts with a letter, has no `__` and does not end in `_`")));
    }
    let default = if tail_trim.is_empty() {
        None
    } else {
        if matches!(ty.base, RawBase::Named { .. }) {
            return Err(err(
                line,
                value_col,
                format!("field `{name}`: a message field has no default value"),
            ));
        }
        Some(
            literal(tail_trim, &ty.base, ty.arity)
                .map_err(|m| err(line, value_col, format!("field `{name}`: {m}")))?,
        )
    };
    defined_once(
        def.fields.iter().any(|f| f.name == name),
        "field",
        name,
        (line, name_col),
    )?;
    def.fields.push(RawField {
        name: name.to_owned(),
        ty,
        default,
        line,
        col,
    });
    Ok(())
}

fn is_field_name(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_lowercase())
        && s.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        && !s.contains("__")
        && !s.ends_with('_')
}

fn is_constant_name(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_uppercase())
        && s.chars()
            .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
}

fn is_package(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_lowercase())
        && s.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

/// A message type's name: `CamelCase`, letters and digits.
pub fn is_type_name(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_uppercase()) && s.chars().all(|c| c.is_ascii_alphanumeric())
}

fn bound(s: &str, what: &str) -> Result<u32, String> {
    match s.parse::<u32>() {
        Ok(n) if n > 0 => Ok(n),
        _ => Err(format!("`{s}` is not a {what} (a whole number from 1)")),
    }
}

/// A type as written: `float32`, `string<=8`, `geometry_msgs/Point[]`, …
pub fn parse_type(text: &str) -> Result<RawType, String> {
    let (elem, arity) = match text.find('[') {
        None => (text, Arity::One),
        Some(i) => {
            let Some(inner) = text[i + 1..].strip_suffix(']') else {
                return Err(format!("`{text}`: an array's `[` needs its `]` at the end"));
            };
            let arity = if inner.is_empty() {
                Arity::Seq
            } else if let Some(n) = inner.strip_prefix("<=") {
                Arity::Bounded(bound(n, "sequence bound")?)
            } else {
                Arity::Array(bound(inner, "array length")?)
            };
            (&text[..i], arity)
        }
    };
    let base = if let Some(p) = Prim::from_name(elem) {
        RawBase::Prim(p)
    } else if let Some(rest) = elem
        .strip_prefix("wstring")
        .or_else(|| elem.strip_prefix("string"))
    {
        let wide = elem.starts_with('w');
        let bound = match rest {
            "" => None,
            _ => match rest.strip_prefix("<=") {
                Some(n) => Some(bound(n, "string bound")?),
                None => {
                    return Err(format!(
                        "`{elem}` is not a type (a bounded string is `string<=N`)"
                    ))
                }
            },
        };
        RawBase::String { wide, bound }
    } else if elem == "Header" {
        RawBase::Named {
            pkg: Some("std_msgs".into()),
            name: "Header".into(),
        }
    } else {
        let parts: Vec<&str> = elem.split('/').collect();
        let (pkg, name) = match parts.as_slice() {
            [name] => (None, *name),
            [pkg, name] | [pkg, "msg", name] => (Some(*pkg), *name),
            _ => {
                return Err(format!(
                    "`{elem}` is not a type (a primitive, `Name` or `package/Name`)"
                ))
            }
        };
        if pkg.is_some_and(|p| !is_package(p)) || !is_type_name(name) {
            let hint = if elem == "float" || elem == "double" || elem == "int" {
                " (ROS 2 spells sizes out: float32, float64, int32, …)"
            } else {
                ""
            };
            return Err(format!("`{elem}` is not a type{hint}"));
        }
        RawBase::Named {
            pkg: pkg.map(str::to_owned),
            name: name.to_owned(),
        }
    };
    Ok(RawType { base, arity })
}

/// A constant's value or a default, of element type `base`: one value for
/// `Arity::One`, else `[a, b, …]` with as many elements as the arity
/// allows.
fn literal(text: &str, base: &RawBase, arity: Arity) -> Result<Literal, String> {
    if arity == Arity::One {
        return scalar(text, base);
    }
    let Some(inner) = text.strip_prefix('[').and_then(|t| t.strip_suffix(']')) else {
        return Err(format!("an array's default is `[a, b, …]`, not `{text}`"));
    };
    let items = split_items(inner)?
        .into_iter()
        .map(|t| scalar(t, base))
        .collect::<Result<Vec<_>, _>>()?;
    let n = items.len() as u64;
    match arity {
        Arity::Array(len) if n != u64::from(len) => {
            Err(format!("the default has {n} elements, the array {len}"))
        }
        Arity::Bounded(max) if n > u64::from(max) => Err(format!(
            "the default has {n} elements, the sequence at most {max}"
        )),
        _ => Ok(Literal::List(items)),
    }
}

fn split_items(inner: &str) -> Result<Vec<&str>, String> {
    let mut out = Vec::new();
    if inner.trim().is_empty() {
        return Ok(out);
    }
    let mut from = 0;
    let mut chars = Unquoted::new(inner);
    for (i, c) in chars.by_ref() {
        if c == ',' {
            out.push(inner[from..i].trim());
            from = i + 1;
        }
    }
    if chars.quote.is_some() {
        return Err("a string in the array is not closed".into());
    }
    out.push(inner[from..].trim());
    Ok(out)
}

fn scalar(text: &str, base: &RawBase) -> Result<Literal, String> {
    match base {
        RawBase::Prim(Prim::Bool) => match text.to_ascii_lowercase().as_str() {
            "true" | "1" => Ok(Literal::Bool(true)),
            "false" | "0" => Ok(Literal::Bool(false)),
            _ => Err(format!("`{text}` is not a bool (true or false)")),
        },
        RawBase::Prim(p) if p.is_float() => text
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() || text.contains(['i', 'n', 'N', 'I']))
            .map(Literal::Float)
            .ok_or_else(|| format!("`{text}` is not a {}", p.name())),
        RawBase::Prim(p) => {
            let (neg, digits) = match text.strip_prefix('-') {
                Some(d) => (true, d),
                None => (false, text.strip_prefix('+').unwrap_or(text)),
            };
            let magnitude = if let Some(h) = digits
                .strip_prefix("0x")
                .or_else(|| digits.strip_prefix("0X"))
            {
                i128::from_str_radix(h, 16)
            } else {
                digits.parse::<i128>()
            }
            .map_err(|_| format!("`{text}` is not a whole number"))?;
            let v = if neg { -magnitude } else { magnitude };
            let (lo, hi) = p.range();
            if v < lo || v > hi {
                return Err(format!(
                    "{v} is out of range for {} ({lo} to {hi})",
                    p.name()
                ));
            }
            Ok(Literal::Int(v))
        }
        RawBase::String { bound, .. } => {
            let s = unquote(text)?;
            if let Some(n) = bound {
                if s.chars().count() > *n as usize {
                    return Err(format!(
                        "the string has {} characters, the bound is {n}",
                        s.chars().count()
                    ));
                }
            }
            Ok(Literal::Str(s))
        }
        RawBase::Named { .. } => Err("a message has no literal value".into()),
    }
}

/// A string literal: quoted with `"` or `'` (with `\` escapes), or the
/// text as it stands.
fn unquote(text: &str) -> Result<String, String> {
    let Some(q) = text.chars().next().filter(|c| *c == '"' || *c == '\'') else {
        return Ok(text.to_owned());
    };
    let inner = &text[1..];
    let mut out = String::new();
    let mut chars = inner.chars();
    while let Some(c) = chars.next() {
        match c {
            '\\' => match chars.next() {
                Some('n') => out.push('\n'),
                Some('t') => out.push('\t'),
                Some(e) => out.push(e),
                None => return Err("a string ends in `\\`".into()),
            },
            c if c == q => {
                return if chars.as_str().trim().is_empty() {
                    Ok(out)
                } else {
                    Err(format!("text after the string's closing {q}"))
                }
            }
            c => out.push(c),
        }
    }
    Err(format!("the string's {q} is not closed"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(text: &str) -> RawDef {
        parse(text, 1).unwrap().remove(0)
    }

    #[test]
    fn fields_constants_and_defaults() {
        let d = one(
            "# a comment\nuint8 FULL = 4\nstring NAME=\"a # not a comment\"\n\
             std_msgs/Header header\nfloat32 voltage 12.5  # volts\nfloat32[] cells\n\
             int8[3] xyz [1, -2, 3]\nstring<=8 tag 'hi'\nPoint[<=4] pts\nbool ok true\n",
        );
        assert_eq!(d.constants.len(), 2);
        assert_eq!(d.constants[0].value, Literal::Int(4));
        assert_eq!(
            d.constants[1].value,
            Literal::Str("a # not a comment".into())
        );
        let names: Vec<&str> = d.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(
            names,
            ["header", "voltage", "cells", "xyz", "tag", "pts", "ok"]
        );
        assert_eq!(d.fields[1].default, Some(Literal::Float(12.5)));
        assert_eq!(d.fields[2].ty.arity, Arity::Seq);
        assert_eq!(
            d.fields[3].default,
            Some(Literal::List(vec![
                Literal::Int(1),
                Literal::Int(-2),
                Literal::Int(3)
            ]))
        );
        assert_eq!(
            d.fields[4].ty.base,
            RawBase::String {
                wide: false,
                bound: Some(8)
            }
        );
        assert_eq!(d.fields[5].ty.arity, Arity::Bounded(4));
        assert_eq!(
            d.fields[5].ty.base,
            RawBase::Named {
                pkg: None,
                name: "Point".into()
            }
        );
        assert_eq!(
            d.fields[0].ty.base,
            RawBase::Named {
                pkg: Some("std_msgs".into()),
                name: "Header".into()
            }
        );
    }

    #[test]
    fn sections_split_on_dashes() {
        let s = parse("bool data\n---\nbool success\nstring message\n", 2).unwrap();
        assert_eq!(s[0].fields.len(), 1);
        assert_eq!(s[1].fields.len(), 2);
        let a = parse(
            "int32 order\n---\nint32[] sequence\n---\nint32[] partial\n",
            3,
        )
        .unwrap();
        assert_eq!(a.len(), 3);
        assert!(parse("bool a\n", 2)
            .unwrap_err()
            .message
            .contains("2 sections"));
        assert!(parse("---\n---\n", 2)
            .unwrap_err()
            .message
            .contains("one more"));
    }

    #[test]
    fn errors_say_where() {
        let e = parse("bool ok\nfloat x\n", 1).unwrap_err();
        assert_eq!((e.line, e.col), (2, 1));
        assert!(e.message.contains("float32"), "{e}");
        let e = parse("  uint8 x 300\n", 1).unwrap_err();
        assert_eq!((e.line, e.col), (1, 11));
        assert!(e.message.contains("out of range"), "{e}");
        for (text, says) in [
            ("int32 Bad\n", "lower case"),
            ("int32 lower=3\n", "upper case"),
            ("int32[0] x\n", "array length"),
            ("int32[3] x [1, 2]\n", "3"),
            ("string<=2 s \"abc\"\n", "bound is 2"),
            ("int32 x\nint32 x\n", "twice"),
            ("Point p 3\n", "no default"),
            ("a/b/c/D x\n", "not a type"),
            ("int32\n", "name"),
        ] {
            let e = parse(text, 1).unwrap_err();
            assert!(e.message.contains(says), "{text:?}: {e}");
        }
    }

    #[test]
    fn no_text_makes_the_parser_panic() {
        for text in [
            "[",
            "int32[",
            "int32[<=] x",
            "string<= x",
            "x=\"",
            "bool b [",
            "uint8 A=\"\\",
            "int8[2] a [\"x,]",
        ] {
            let _ = parse(text, 1);
        }
    }
}
