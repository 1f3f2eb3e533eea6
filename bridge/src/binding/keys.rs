//! Reading a binding's TOML: one table's keys taken at most once, with their
//! spans, and plain values.

use super::*;

pub(super) type Table<'i> = DeTable<'i>;

pub(super) struct Ctx<'a> {
    pub(super) src: TomlText<'a>,
    pub(super) store: &'a mut Store,
}

impl Ctx<'_> {
    pub(super) fn err(&self, at: usize, key: &str, message: impl Into<String>) -> BindError {
        self.src.err(at, key, message)
    }
}

/// One table's keys, each taken at most once; what is left is unknown.
pub(super) struct Keys<'t, 'i> {
    pub(super) path: String,
    pub(super) at: usize,
    /// Where `type` was, once taken: a field implied by the type is
    /// reported there.
    pub(super) type_at: Option<(String, usize)>,
    pub(super) entries: Vec<(
        &'t Spanned<std::borrow::Cow<'i, str>>,
        &'t Spanned<DeValue<'i>>,
    )>,
    /// The keys this table may have, as [`Keys::known`] checked them.
    pub(super) known: &'static [&'static str],
}

impl<'t, 'i> Keys<'t, 'i> {
    pub(super) fn new(path: &str, at: usize, t: &'t Table<'i>) -> Self {
        Keys {
            path: path.to_owned(),
            at,
            type_at: None,
            entries: t.iter().collect(),
            known: &[],
        }
    }

    pub(super) fn key(&self, k: &str) -> String {
        if self.path.is_empty() {
            k.to_owned()
        } else {
            format!("{}.{k}", self.path)
        }
    }

    pub(super) fn take(&mut self, k: &str) -> Option<(String, &'t Spanned<DeValue<'i>>)> {
        let i = self.entries.iter().position(|(n, _)| n.get_ref() == k)?;
        let (_, v) = self.entries.remove(i);
        Some((self.key(k), v))
    }

    pub(super) fn str(
        &mut self,
        c: &Ctx,
        k: &str,
    ) -> Result<Option<(String, usize, String)>, BindError> {
        match self.take(k) {
            None => Ok(None),
            Some((key, v)) => match v.get_ref() {
                DeValue::String(s) => {
                    if k == "type" {
                        self.type_at = Some((key.clone(), v.span().start));
                    }
                    Ok(Some((key, v.span().start, s.to_string())))
                }
                _ => Err(c.err(v.span().start, &key, "must be a string")),
            },
        }
    }

    pub(super) fn need_str(
        &mut self,
        c: &Ctx,
        k: &str,
    ) -> Result<(String, usize, String), BindError> {
        self.str(c, k)?
            .ok_or_else(|| c.err(self.at, &self.key(k), "is missing"))
    }

    pub(super) fn int(&mut self, c: &Ctx, k: &str) -> Result<Option<(usize, i64)>, BindError> {
        match self.take(k) {
            None => Ok(None),
            Some((key, v)) => match v.get_ref() {
                DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
                    .map(|n| Some((v.span().start, n)))
                    .map_err(|_| c.err(v.span().start, &key, "is out of range")),
                _ => Err(c.err(v.span().start, &key, "must be a whole number")),
            },
        }
    }

    pub(super) fn bool(&mut self, c: &Ctx, k: &str) -> Result<Option<bool>, BindError> {
        match self.take(k) {
            None => Ok(None),
            Some((key, v)) => match v.get_ref() {
                DeValue::Boolean(b) => Ok(Some(*b)),
                _ => Err(c.err(v.span().start, &key, "must be true or false")),
            },
        }
    }

    pub(super) fn strs(
        &mut self,
        c: &Ctx,
        k: &str,
    ) -> Result<Option<(String, usize, Vec<String>)>, BindError> {
        match self.take(k) {
            None => Ok(None),
            Some((key, v)) => {
                let DeValue::Array(a) = v.get_ref() else {
                    return Err(c.err(v.span().start, &key, "must be an array of strings"));
                };
                let mut out = Vec::new();
                for x in a {
                    match x.get_ref() {
                        DeValue::String(s) => out.push(s.to_string()),
                        _ => {
                            return Err(c.err(x.span().start, &key, "must be an array of strings"))
                        }
                    }
                }
                Ok(Some((key, v.span().start, out)))
            }
        }
    }

    /// Refuses a key that is not in `known` before any key is read, so a
    /// misspelt key is reported as itself, not as the key it stands for
    /// being missing.
    pub(super) fn known(
        &mut self,
        c: &Ctx,
        known: &'static [&'static str],
    ) -> Result<(), BindError> {
        self.known = known;
        match self
            .entries
            .iter()
            .find(|(k, _)| !known.contains(&k.get_ref().as_ref()))
        {
            None => Ok(()),
            Some((k, _)) => Err(c.err(
                k.span().start,
                &self.key(k.get_ref()),
                format!("unknown key (known here: {})", known.join(", ")),
            )),
        }
    }

    pub(super) fn done(self, c: &Ctx) -> Result<(), BindError> {
        let known = self.known;
        match self.entries.first() {
            None => Ok(()),
            Some((k, _)) => Err(c.err(
                k.span().start,
                &self.key(k.get_ref()),
                format!("unknown key (known here: {})", known.join(", ")),
            )),
        }
    }
}

pub(super) fn table<'t, 'i>(
    c: &Ctx,
    key: &str,
    v: &'t Spanned<DeValue<'i>>,
) -> Result<&'t Table<'i>, BindError> {
    match v.get_ref() {
        DeValue::Table(t) => Ok(t),
        _ => Err(c.err(v.span().start, key, "must be a table")),
    }
}

pub(super) fn value_of(
    c: &Ctx,
    key: &str,
    v: &Spanned<DeValue>,
    ty: Type,
) -> Result<Value, BindError> {
    let at = v.span().start;
    match (v.get_ref(), ty) {
        (DeValue::Boolean(b), Type::Bool) => Ok(Value::Int(i64::from(*b))),
        (DeValue::Integer(i), Type::Int) => i64::from_str_radix(i.as_str(), i.radix())
            .map(Value::Int)
            .map_err(|_| c.err(at, key, "is out of range")),
        (DeValue::Float(f), Type::Float) => f
            .as_str()
            .replace('_', "")
            .parse::<f64>()
            .map(Value::Float)
            .map_err(|_| c.err(at, key, "is not a float")),
        (DeValue::Integer(i), Type::Float) => i
            .as_str()
            .replace('_', "")
            .parse::<f64>()
            .map(Value::Float)
            .map_err(|_| c.err(at, key, "is not a float")),
        (DeValue::String(s), Type::String) => Ok(Value::from(s.as_ref())),
        _ => Err(c.err(at, key, format!("must be a {ty} value"))),
    }
}
