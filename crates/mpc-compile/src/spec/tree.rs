//! A TOML document as a tree of values that all keep their byte spans, plus typed
//! readers that turn tree nodes into numbers, vectors and matrices while checking
//! types, finiteness and keys, and reporting errors at the right place and path.

use std::fmt;
use std::ops::Range;

use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use toml::Spanned;

use super::error::{Ctx, SpecError, SpecErrorKind};

/// Marker key the toml crate uses to pass datetimes through serde.
/// Largest magnitude of a number in a spec: the stage LPs multiply a few of them (ε'·Q·z,
/// A·z, the cost bound), and 1e12³ stays far from f64 overflow; at 1e308 one product
/// is already infinite and the build failed late, naming no field.
pub(crate) const MAX_MAGNITUDE: f64 = 1e12;

const DATETIME_KEY: &str = "$__toml_private_datetime";

/// One TOML value with the byte span it occupies in the source.
#[derive(Debug, Clone)]
pub(crate) struct Node {
    pub span: Range<usize>,
    pub value: Value,
}

/// One entry of a table: key text, key span, value.
#[derive(Debug, Clone)]
pub(crate) struct Entry {
    pub key: String,
    pub key_span: Range<usize>,
    pub node: Node,
}

#[derive(Debug, Clone)]
pub(crate) enum Value {
    /// Entries sorted by their position in the source.
    Table(Vec<Entry>),
    Array(Vec<Node>),
    Int(i64),
    Float(f64),
    Bool,
    Str(String),
}

impl Value {
    fn type_name(&self) -> &'static str {
        match self {
            Value::Table(_) => "a table",
            Value::Array(_) => "an array",
            Value::Int(_) => "an integer",
            Value::Float(_) => "a float",
            Value::Bool => "a boolean",
            Value::Str(_) => "a string",
        }
    }
}

struct ValueVisitor;

impl<'de> Visitor<'de> for ValueVisitor {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("any TOML value")
    }
    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Value, E> {
        let _ = v;
        Ok(Value::Bool)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Value, E> {
        Ok(Value::Int(v))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Value, E> {
        i64::try_from(v)
            .map(Value::Int)
            .map_err(|_| E::custom("integer out of range"))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Value, E> {
        Ok(Value::Float(v))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Value, E> {
        Ok(Value::Str(v.to_string()))
    }
    fn visit_string<E: de::Error>(self, v: String) -> Result<Value, E> {
        Ok(Value::Str(v))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut items = Vec::new();
        while let Some(item) = seq.next_element::<Spanned<Value>>()? {
            items.push(Node {
                span: item.span(),
                value: item.into_inner(),
            });
        }
        Ok(Value::Array(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut entries = Vec::new();
        while let Some(key) = map.next_key::<Spanned<String>>()? {
            let node = map.next_value::<Spanned<Value>>()?;
            entries.push(Entry {
                key_span: key.span(),
                key: key.into_inner(),
                node: Node {
                    span: node.span(),
                    value: node.into_inner(),
                },
            });
        }
        entries.sort_by_key(|e| (e.key_span.start, e.key_span.end));
        Ok(Value::Table(entries))
    }
}

impl<'de> Deserialize<'de> for Value {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Value, D::Error> {
        d.deserialize_any(ValueVisitor)
    }
}

/// Parses TOML text into a spanned tree; syntax errors carry the toml crate's span.
pub(crate) fn parse(ctx: Ctx<'_>) -> Result<Node, SpecError> {
    match toml::from_str::<Spanned<Value>>(ctx.src) {
        Ok(root) => Ok(Node {
            span: root.span(),
            value: root.into_inner(),
        }),
        Err(e) => {
            let span = e.span().unwrap_or(0..0);
            let path = enclosing_table(ctx.src, span.start);
            // Datetime keys cannot be spanned, so a datetime surfaces here as a serde
            // type error naming the toml crate's private marker.
            if e.message().contains(DATETIME_KEY) {
                return Err(ctx.err(
                    SpecErrorKind::Schema,
                    &span,
                    path,
                    "datetime values are not allowed in a problem spec",
                ));
            }
            Err(ctx.err(
                SpecErrorKind::Syntax,
                &span,
                path,
                format!("invalid TOML: {}", e.message().trim()),
            ))
        }
    }
}

/// Best-effort field path of a parse error (the parser gives none): the nearest
/// `[table]` header above `offset`, plus the key when the error's line starts with
/// `key =`. Headers are lines whose bracketed text starts with a letter, `_` or a
/// quote, which excludes array continuation lines.
fn enclosing_table(src: &str, offset: usize) -> String {
    let mut offset = offset.min(src.len());
    while !src.is_char_boundary(offset) {
        offset -= 1;
    }
    let line_start = src[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line_end = src[offset..].find('\n').map_or(src.len(), |i| offset + i);
    let key = src[line_start..line_end]
        .split_once('=')
        .map(|(k, _)| k.trim())
        .filter(|k| {
            !k.is_empty()
                && k.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        });
    // The error's own line counts: a duplicate `[table]` is reported at its header.
    let table = header_above(src, line_end);
    match (table.as_deref(), key) {
        (Some(t), Some(k)) => format!("{t}.{k}"),
        (Some(t), None) => t.to_string(),
        (None, Some(k)) => k.to_string(),
        (None, None) => "(top level)".to_string(),
    }
}

fn header_above(src: &str, offset: usize) -> Option<String> {
    for line in src[..offset].lines().rev() {
        let t = line.trim();
        let inner = t.trim_start_matches('[');
        let depth = t.len() - inner.len();
        if depth == 0 || depth > 2 {
            continue;
        }
        let Some(close) = inner.find(']') else {
            continue;
        };
        let name = inner[..close].trim();
        let starts_ok = name
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_' || c == '"' || c == '\'');
        let rest = inner[close..].trim_start_matches(']').trim();
        if starts_ok && (rest.is_empty() || rest.starts_with('#')) {
            return Some(name.to_string());
        }
    }
    None
}

/// A value read from the tree, with its own span, its path and the spans of its
/// parts (entries of a vector, rows of a matrix, matrices of a list) so that later
/// checks can point at the exact item.
#[derive(Debug, Clone)]
pub(crate) struct Located<T> {
    pub value: T,
    pub span: Range<usize>,
    pub path: String,
    pub parts: Vec<Range<usize>>,
}

impl<T> Located<T> {
    /// Span of part `i`, falling back to the whole value.
    pub(crate) fn part(&self, i: usize) -> &Range<usize> {
        self.parts.get(i).unwrap_or(&self.span)
    }

    /// Path of part `i`.
    pub(crate) fn part_path(&self, i: usize) -> String {
        format!("{}[{i}]", self.path)
    }
}

/// Dense row-major matrix.
pub(crate) type Mat = Vec<Vec<f64>>;

/// A table node checked against a list of allowed keys.
pub(crate) struct Table<'a> {
    pub node: &'a Node,
    pub path: String,
    entries: &'a [Entry],
}

/// Typed readers over a [`Ctx`].
impl<'a> Ctx<'a> {
    fn type_error(&self, node: &Node, path: &str, expected: &str) -> SpecError {
        self.err(
            SpecErrorKind::Schema,
            &node.span,
            path,
            format!("expected {expected}, found {}", node.value.type_name()),
        )
    }

    /// The source text of `node`, when it is short enough to quote in a message.
    fn quote(&self, node: &Node) -> Option<&str> {
        let text = self.src.get(node.span.clone())?.trim();
        (!text.is_empty() && text.chars().count() <= 60 && !text.contains('\n')).then_some(text)
    }

    /// `example` when the source text of `node` can be quoted, else `generic`.
    fn rewrite(&self, node: &Node, example: impl Fn(&str) -> String, generic: &str) -> String {
        self.quote(node)
            .map_or_else(|| generic.to_string(), example)
    }

    /// Views `node` as a table whose keys must all be in `allowed`.
    pub(crate) fn table<'n>(
        &self,
        node: &'n Node,
        path: &str,
        allowed: &[&str],
    ) -> Result<Table<'n>, SpecError> {
        let Value::Table(entries) = &node.value else {
            return Err(self.type_error(node, path, "a table"));
        };
        for e in entries {
            if !allowed.contains(&e.key.as_str()) {
                return Err(self.err(
                    SpecErrorKind::Schema,
                    &e.key_span,
                    join(path, &e.key),
                    format!(
                        "unknown key `{}` (allowed here: {})",
                        e.key,
                        allowed.join(", ")
                    ),
                ));
            }
        }
        Ok(Table {
            node,
            path: path.to_string(),
            entries,
        })
    }

    /// A required key of `t`; missing keys are reported at the table.
    pub(crate) fn required<'n>(&self, t: &Table<'n>, key: &str) -> Result<&'n Node, SpecError> {
        self.required_with(t, key, "")
    }

    /// [`Self::required`] whose error adds `hint` (what to give, when it is not obvious).
    pub(crate) fn required_with<'n>(
        &self,
        t: &Table<'n>,
        key: &str,
        hint: &str,
    ) -> Result<&'n Node, SpecError> {
        t.get(key).ok_or_else(|| {
            let mut what = if t.path.is_empty() {
                format!("missing required table `[{key}]`")
            } else {
                format!("missing required key `{key}`")
            };
            if !hint.is_empty() {
                what = format!("{what}: {hint}");
            }
            self.err(SpecErrorKind::Schema, &t.node.span, t.field(key), what)
        })
    }

    /// A finite number of magnitude at most [`MAX_MAGNITUDE`] (integers are accepted and
    /// converted).
    pub(crate) fn number(&self, node: &Node, path: &str) -> Result<f64, SpecError> {
        let v = match node.value {
            Value::Float(v) => v,
            Value::Int(i) => i as f64,
            _ => return Err(self.type_error(node, path, "a number")),
        };
        if !v.is_finite() {
            return Err(self.err(
                SpecErrorKind::Value,
                &node.span,
                path,
                format!("expected a finite number, found {v}"),
            ));
        }
        if v.abs() > MAX_MAGNITUDE {
            return Err(self.err(
                SpecErrorKind::Value,
                &node.span,
                path,
                format!(
                    "expected a number of magnitude at most {MAX_MAGNITUDE:e} (larger ones overflow \
                     the products of the stage LPs), found {v:e}"
                ),
            ));
        }
        // Canonical zero: -0.0 and 0.0 are the same datum.
        Ok(if v == 0.0 { 0.0 } else { v })
    }

    /// A non-negative integer.
    pub(crate) fn count(&self, node: &Node, path: &str) -> Result<usize, SpecError> {
        match node.value {
            Value::Int(i) => usize::try_from(i).map_err(|_| {
                self.err(
                    SpecErrorKind::Value,
                    &node.span,
                    path,
                    format!("expected a non-negative integer, found {i}"),
                )
            }),
            Value::Float(x) if x.is_finite() && x.fract() == 0.0 && x.abs() < 1e15 => Err(self
                .err(
                    SpecErrorKind::Schema,
                    &node.span,
                    path,
                    format!(
                    "expected an integer, found the float {}; write {} (without a decimal point)",
                    self.quote(node).unwrap_or("value"),
                    x as i64
                ),
                )),
            _ => Err(self.type_error(node, path, "an integer")),
        }
    }

    /// A string.
    pub(crate) fn string(&self, node: &Node, path: &str) -> Result<String, SpecError> {
        match &node.value {
            Value::Str(s) => Ok(s.clone()),
            _ => Err(self.type_error(node, path, "a string")),
        }
    }

    fn array<'n>(&self, node: &'n Node, path: &str, what: &str) -> Result<&'n [Node], SpecError> {
        match &node.value {
            Value::Array(items) => Ok(items),
            _ => Err(self.type_error(node, path, what)),
        }
    }

    /// A non-empty array of finite numbers.
    pub(crate) fn vector(&self, node: &Node, path: &str) -> Result<Located<Vec<f64>>, SpecError> {
        if is_number(&node.value) {
            let hint = self.rewrite(
                node,
                |t| format!("; a vector of one entry is written [{t}]"),
                "; a vector of one entry is written [x]",
            );
            return Err(self.err(
                SpecErrorKind::Schema,
                &node.span,
                path,
                format!(
                    "expected an array of numbers, found {}{hint}",
                    node.value.type_name()
                ),
            ));
        }
        let items = self.array(node, path, "an array of numbers")?;
        if items.is_empty() {
            return Err(self.err(
                SpecErrorKind::Dimension,
                &node.span,
                path,
                "expected at least one entry, found an empty array",
            ));
        }
        let value = items
            .iter()
            .enumerate()
            .map(|(i, n)| self.number(n, &format!("{path}[{i}]")))
            .collect::<Result<_, _>>()?;
        Ok(located(value, node, path, items))
    }

    /// A non-empty array of equally long non-empty rows of finite numbers.
    pub(crate) fn matrix(&self, node: &Node, path: &str) -> Result<Located<Mat>, SpecError> {
        if is_number(&node.value) {
            let hint = self.rewrite(
                node,
                |t| format!("; a 1×1 matrix is written [[{t}]]"),
                "; a 1×1 matrix is written [[x]]",
            );
            return Err(self.err(
                SpecErrorKind::Schema,
                &node.span,
                path,
                format!(
                    "expected a matrix (an array of rows), found {}{hint}",
                    node.value.type_name()
                ),
            ));
        }
        if let Value::Array(items) = &node.value {
            if items.first().is_some_and(|n| is_number(&n.value)) {
                let hint = self.rewrite(
                    node,
                    |t| format!("; a matrix of one row is written [{t}], a column [[a], [b], …]"),
                    "; a matrix of one row is written [[a, b, …]], a column [[a], [b], …]",
                );
                return Err(self.err(
                    SpecErrorKind::Schema,
                    &node.span,
                    path,
                    format!(
                        "expected a matrix (an array of rows), found an array of numbers{hint}"
                    ),
                ));
            }
        }
        let items = self.array(node, path, "a matrix (an array of rows)")?;
        if items.is_empty() {
            return Err(self.err(
                SpecErrorKind::Dimension,
                &node.span,
                path,
                "expected at least one row, found an empty array",
            ));
        }
        let mut rows: Mat = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let rpath = format!("{path}[{i}]");
            let row = self.vector(item, &rpath)?;
            if let Some(first) = rows.first() {
                if row.value.len() != first.len() {
                    return Err(self.err(
                        SpecErrorKind::Dimension,
                        &item.span,
                        rpath,
                        format!(
                            "expected {} columns (as in row 0), found {}",
                            first.len(),
                            row.value.len()
                        ),
                    ));
                }
            }
            rows.push(row.value);
        }
        Ok(located(rows, node, path, items))
    }

    /// A non-empty array of matrices (one per vertex system). `ntheta` is the number of
    /// vertex systems when known (from `system.A`), for the message of a single matrix.
    pub(crate) fn matrices(
        &self,
        node: &Node,
        path: &str,
        ntheta: Option<usize>,
    ) -> Result<Located<Vec<Located<Mat>>>, SpecError> {
        let per_vertex = match ntheta {
            Some(n) => format!("one matrix per vertex (nθ = {n}, the matrices of system.A)"),
            None => "one matrix per vertex system".to_string(),
        };
        let found = match &node.value {
            v if is_number(v) => Some(format!("found {}", v.type_name())),
            Value::Array(items) => match items.first().map(|n| &n.value) {
                Some(v) if is_number(v) => Some("found an array of numbers".to_string()),
                Some(Value::Array(row)) if row.first().is_some_and(|n| is_number(&n.value)) => {
                    Some("found a single matrix".to_string())
                }
                _ => None,
            },
            _ => None,
        };
        if let Some(found) = found {
            let key = path.rsplit('.').next().unwrap_or(path);
            let hint = match ntheta {
                Some(1) | None => self.rewrite(
                    node,
                    |t| {
                        let inner = if t.starts_with("[[") {
                            t.to_string()
                        } else if t.starts_with('[') {
                            format!("[{t}]")
                        } else {
                            format!("[[{t}]]")
                        };
                        format!(
                            "; each matrix in its own brackets, even for one vertex: \
                             {key} = [ {inner} ]"
                        )
                    },
                    "; each matrix in its own brackets, even for one vertex: [ [[…]] ]",
                ),
                Some(2) => format!("; write {key} = [ {key}_1, {key}_2 ], each a matrix [[…], …]"),
                Some(n) => {
                    format!("; write {key} = [ {key}_1, …, {key}_{n} ], each a matrix [[…], …]")
                }
            };
            return Err(self.err(
                SpecErrorKind::Schema,
                &node.span,
                path,
                format!("expected {per_vertex}, {found}{hint}"),
            ));
        }
        let items = self.array(node, path, "an array of matrices (one per vertex)")?;
        if items.is_empty() {
            return Err(self.err(
                SpecErrorKind::Dimension,
                &node.span,
                path,
                "expected at least one vertex matrix, found an empty array",
            ));
        }
        items
            .iter()
            .enumerate()
            .map(|(i, n)| self.matrix(n, &format!("{path}[{i}]")))
            .collect::<Result<_, _>>()
            .map(|v| located(v, node, path, items))
    }

    /// A non-empty array of vectors (one per vertex system or per point); `each` says what
    /// one vector is ("one vector per vertex (nθ = 2)", "one point per vertex of V"), for
    /// the message of a single vector.
    pub(crate) fn vectors(
        &self,
        node: &Node,
        path: &str,
        each: &str,
    ) -> Result<Located<Vec<Located<Vec<f64>>>>, SpecError> {
        let found = match &node.value {
            v if is_number(v) => Some(format!("found {}", v.type_name())),
            Value::Array(items) if items.first().is_some_and(|n| is_number(&n.value)) => {
                Some("found a single vector".to_string())
            }
            _ => None,
        };
        if let Some(found) = found {
            let key = path.rsplit('.').next().unwrap_or(path);
            let hint = self.rewrite(
                node,
                |t| {
                    let inner = bracketed(t);
                    format!("; each vector in its own brackets: {key} = [ {inner}, … ]")
                },
                "; each vector in its own brackets: [ [a, b], … ]",
            );
            return Err(self.err(
                SpecErrorKind::Schema,
                &node.span,
                path,
                format!("expected {each}, {found}{hint}"),
            ));
        }
        let items = self.array(node, path, "an array of vectors")?;
        if items.is_empty() {
            return Err(self.err(
                SpecErrorKind::Dimension,
                &node.span,
                path,
                "expected at least one vector, found an empty array",
            ));
        }
        items
            .iter()
            .enumerate()
            .map(|(i, n)| self.vector(n, &format!("{path}[{i}]")))
            .collect::<Result<_, _>>()
            .map(|v| located(v, node, path, items))
    }

    /// A non-empty array of non-empty arrays of non-negative integers (index lists).
    pub(crate) fn index_lists(
        &self,
        node: &Node,
        path: &str,
    ) -> Result<Located<Vec<Located<Vec<usize>>>>, SpecError> {
        let single = match &node.value {
            v @ Value::Int(_) => Some(format!("found {}", v.type_name())),
            Value::Array(items)
                if items
                    .first()
                    .is_some_and(|n| matches!(n.value, Value::Int(_))) =>
            {
                Some("found a single list of indices".to_string())
            }
            _ => None,
        };
        if let Some(found) = single {
            let hint = self.rewrite(
                node,
                |t| format!("; one face is written [{}]", bracketed(t)),
                "; one face is written [[i, j, …]]",
            );
            return Err(self.err(
                SpecErrorKind::Schema,
                &node.span,
                path,
                format!("expected a list of faces, each a list of vertex indices, {found}{hint}"),
            ));
        }
        let items = self.array(node, path, "an array of index lists")?;
        if items.is_empty() {
            return Err(self.err(
                SpecErrorKind::Dimension,
                &node.span,
                path,
                "expected at least one list, found an empty array",
            ));
        }
        let mut lists = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let lpath = format!("{path}[{i}]");
            let entries = self.array(item, &lpath, "an array of integers")?;
            if entries.is_empty() {
                return Err(self.err(
                    SpecErrorKind::Dimension,
                    &item.span,
                    lpath,
                    "expected at least one index, found an empty array",
                ));
            }
            let value = entries
                .iter()
                .enumerate()
                .map(|(k, n)| self.count(n, &format!("{lpath}[{k}]")))
                .collect::<Result<_, _>>()?;
            lists.push(located(value, item, &lpath, entries));
        }
        Ok(located(lists, node, path, items))
    }

    /// A scalar with its location.
    pub(crate) fn at<T>(&self, value: T, node: &Node, path: &str) -> Located<T> {
        located(value, node, path, &[])
    }
}

impl<'a> Table<'a> {
    /// The value of `key`, if present.
    pub(crate) fn get(&self, key: &str) -> Option<&'a Node> {
        self.entries.iter().find(|e| e.key == key).map(|e| &e.node)
    }

    /// The dotted path of `key` inside this table.
    pub(crate) fn field(&self, key: &str) -> String {
        join(&self.path, key)
    }
}

fn is_number(v: &Value) -> bool {
    matches!(v, Value::Int(_) | Value::Float(_))
}

fn located<T>(value: T, node: &Node, path: &str, items: &[Node]) -> Located<T> {
    Located {
        value,
        span: node.span.clone(),
        path: path.to_string(),
        parts: items.iter().map(|n| n.span.clone()).collect(),
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// The source text `t` of a value in brackets (as it is when it already starts with one).
fn bracketed(t: &str) -> String {
    if t.starts_with('[') {
        t.to_string()
    } else {
        format!("[{t}]")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx(src: &str) -> Ctx<'_> {
        Ctx {
            file: "t.toml",
            src,
        }
    }

    #[test]
    fn spans_of_nested_values() {
        let src = "[s]\nm = [[1, 2.5],\n     [3, 4]]\n";
        let c = ctx(src);
        let root = parse(c).unwrap();
        let t = c.table(&root, "", &["s"]).unwrap();
        let s = c.table(c.required(&t, "s").unwrap(), "s", &["m"]).unwrap();
        let m = c.matrix(s.get("m").unwrap(), "s.m").unwrap();
        assert_eq!(m.value, vec![vec![1.0, 2.5], vec![3.0, 4.0]]);
        assert_eq!(super::super::error::line_col(src, m.part(1).start), (3, 6));
        assert_eq!(m.part_path(1), "s.m[1]");
    }

    #[test]
    fn unknown_and_missing_keys() {
        let src = "[s]\nx = 1\nzz = 2\n";
        let c = ctx(src);
        let root = parse(c).unwrap();
        let t = c.table(&root, "", &["s"]).unwrap();
        let e = c.table(t.get("s").unwrap(), "s", &["x"]).err().unwrap();
        assert_eq!(e.kind, SpecErrorKind::Schema);
        assert!(
            e.to_string().starts_with("t.toml:3:1: s.zz: unknown key"),
            "{e}"
        );
        let s = c
            .table(t.get("s").unwrap(), "s", &["x", "zz", "y"])
            .unwrap();
        let e = c.required(&s, "y").err().unwrap();
        assert_eq!(e.path, "s.y");
        assert_eq!(e.line(), Some(1));
    }

    #[test]
    fn non_finite_and_types() {
        let src = "a = [1.0, nan]\nb = \"x\"\nc = -1\n";
        let c = ctx(src);
        let root = parse(c).unwrap();
        let t = c.table(&root, "", &["a", "b", "c"]).unwrap();
        let e = c.vector(t.get("a").unwrap(), "a").err().unwrap();
        assert_eq!((e.path.as_str(), e.position), ("a[1]", Some((1, 11))));
        let e = c.number(t.get("b").unwrap(), "b").err().unwrap();
        assert!(e.message.contains("found a string"));
        assert!(c.count(t.get("c").unwrap(), "c").is_err());
        let e = parse(ctx("[x]\nd = 1979-05-27\n")).err().unwrap();
        assert_eq!((e.kind, e.position), (SpecErrorKind::Schema, Some((2, 5))));
        assert_eq!(e.path, "x.d");
        assert!(e.message.contains("datetime"), "{e}");
    }

    #[test]
    fn syntax_error_names_table() {
        let src = "[problem]\nname = \"x\"\n[system]\nA = [[[1.0]]]]\nB = 2\n";
        let e = parse(ctx(src)).err().unwrap();
        assert_eq!(e.kind, SpecErrorKind::Syntax);
        assert_eq!(e.path, "system.A");
        assert_eq!(e.line(), Some(4), "{e}");
    }
}
