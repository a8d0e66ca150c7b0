//! A TOML document as a tree of values that remember where they came from:
//! a line of the file, or a `--set` override. Everything the validator
//! reports points back through these origins.

use std::fmt;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// Where a value came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// A line (1-based) of the scenario file.
    Line(usize),
    /// A `--set KEY=VALUE` argument, as given.
    Set(String),
    /// Filled in by swarmflow (a default or a created table).
    Default,
}

/// A value with its origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// The value.
    pub value: Value,
    /// Where it came from.
    pub origin: Origin,
}

/// A TOML value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A string.
    Str(String),
    /// An integer.
    Int(i64),
    /// A float (possibly non-finite, refused later with its key).
    Float(f64),
    /// A boolean.
    Bool(bool),
    /// A date or time (never valid in a scenario).
    Datetime(String),
    /// An array.
    Array(Vec<Node>),
    /// A table, in file order.
    Table(Vec<(String, Node)>),
}

impl Value {
    /// The TOML type name, for messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::Str(_) => "a string",
            Value::Int(_) => "an integer",
            Value::Float(_) => "a float",
            Value::Bool(_) => "a boolean",
            Value::Datetime(_) => "a date-time",
            Value::Array(_) => "an array",
            Value::Table(_) => "a table",
        }
    }
}

/// A parse failure: a message and the line it points at.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeError {
    /// 1-based line, if known.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for TreeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

/// Line numbers of byte offsets.
struct Lines {
    starts: Vec<usize>,
}

impl Lines {
    fn new(text: &str) -> Self {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Lines { starts }
    }
    fn line(&self, offset: usize) -> usize {
        match self.starts.binary_search(&offset) {
            Ok(i) => i + 1,
            Err(i) => i,
        }
    }
}

/// Parses a TOML document into a tree.
pub fn parse_document(text: &str) -> Result<Node, TreeError> {
    let lines = Lines::new(text);
    let doc = DeTable::parse(text).map_err(|e| {
        let mut message = first_line(e.message());
        // The parser's message names no key where its span does.
        if let Some(span) = e.span()
            && let Some(key) = text.get(span.clone()).map(str::trim)
            && !key.is_empty()
            && key.len() <= 80
            && !key.contains('\n')
            && !message.contains(key)
        {
            message = format!("{message}: `{key}`");
        }
        TreeError {
            line: e.span().map(|s| lines.line(s.start)),
            message,
        }
    })?;
    Ok(Node {
        value: convert_table(doc.get_ref(), &lines)?,
        origin: Origin::Line(1),
    })
}

/// Parses the value of a `--set KEY=VALUE`: a TOML value if it is one
/// (`7`, `0.5`, `true`, `"text"`, `[1, 2]`, `{ distance = 0.3 }`), else
/// the text itself as a string (so `--set swarm.view=all` works unquoted).
pub fn parse_override_value(text: &str, origin: &Origin) -> Node {
    let lines = Lines::new(text);
    let value = match DeValue::parse(text) {
        Ok(v) => convert(v.get_ref(), &lines).unwrap_or_else(|_| Value::Str(text.to_string())),
        Err(_) => Value::Str(text.to_string()),
    };
    let mut node = Node {
        value,
        origin: origin.clone(),
    };
    set_origin(&mut node, origin);
    node
}

fn set_origin(node: &mut Node, origin: &Origin) {
    node.origin = origin.clone();
    match &mut node.value {
        Value::Array(items) => items.iter_mut().for_each(|n| set_origin(n, origin)),
        Value::Table(entries) => entries.iter_mut().for_each(|(_, n)| set_origin(n, origin)),
        _ => {}
    }
}

fn first_line(s: &str) -> String {
    s.lines().next().unwrap_or("invalid TOML").trim().to_string()
}

fn convert_table(t: &DeTable<'_>, lines: &Lines) -> Result<Value, TreeError> {
    let mut entries: Vec<(String, Node)> = Vec::new();
    for (k, v) in t.iter() {
        let node = Node {
            value: convert(v.get_ref(), lines)?,
            origin: Origin::Line(lines.line(k.span().start)),
        };
        entries.push((k.get_ref().to_string(), node));
    }
    // Keep file order: sort by line (the map is ordered by key).
    entries.sort_by_key(|(_, n)| match n.origin {
        Origin::Line(l) => l,
        _ => 0,
    });
    Ok(Value::Table(entries))
}

fn convert(v: &DeValue<'_>, lines: &Lines) -> Result<Value, TreeError> {
    Ok(match v {
        DeValue::String(s) => Value::Str(s.to_string()),
        DeValue::Integer(i) => match i64::from_str_radix(i.as_str(), i.radix()) {
            Ok(n) => Value::Int(n),
            Err(_) => Value::Float(f64::INFINITY),
        },
        DeValue::Float(f) => Value::Float(f.as_str().replace('_', "").parse::<f64>().unwrap_or(f64::NAN)),
        DeValue::Boolean(b) => Value::Bool(*b),
        DeValue::Datetime(d) => Value::Datetime(d.to_string()),
        DeValue::Array(a) => Value::Array(
            a.iter()
                .map(|item: &Spanned<DeValue<'_>>| {
                    Ok(Node {
                        value: convert(item.get_ref(), lines)?,
                        origin: Origin::Line(lines.line(item.span().start)),
                    })
                })
                .collect::<Result<_, TreeError>>()?,
        ),
        DeValue::Table(t) => convert_table(t, lines)?,
    })
}

/// One step of an override path: a key or an array index.
#[derive(Debug, Clone, PartialEq)]
enum Step {
    Key(String),
    Index(usize),
}

/// Splits `obstacles[1].radius` or `obstacles.1.radius` into steps. A key
/// may be bare (letters, digits, `_`, `-`; all digits is an index) or
/// quoted as in TOML, `"sim".dt` or `'sim'.dt` (a quoted key is always a
/// key); whitespace around the dots is allowed, as in TOML.
fn split_path(path: &str) -> Option<Vec<Step>> {
    let mut steps = Vec::new();
    let mut rest = path.trim_start();
    loop {
        // One key, or none before an index (`[0].radius` is not a path).
        if let Some(body) = rest.strip_prefix('"') {
            let (key, after) = basic_string(body)?;
            steps.push(Step::Key(key));
            rest = after;
        } else if let Some(body) = rest.strip_prefix('\'') {
            let close = body.find('\'')?;
            steps.push(Step::Key(body[..close].to_string()));
            rest = &body[close + 1..];
        } else {
            let end = rest
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '-'))
                .unwrap_or(rest.len());
            let key = &rest[..end];
            if key.is_empty() {
                return None;
            }
            match key.parse::<usize>() {
                Ok(i) if key.bytes().all(|b| b.is_ascii_digit()) => steps.push(Step::Index(i)),
                _ => steps.push(Step::Key(key.to_string())),
            }
            rest = &rest[end..];
        }
        while let Some(body) = rest.trim_start().strip_prefix('[') {
            let close = body.find(']')?;
            let idx: usize = body[..close].trim().parse().ok()?;
            steps.push(Step::Index(idx));
            rest = &body[close + 1..];
        }
        rest = rest.trim_start();
        if rest.is_empty() {
            return Some(steps);
        }
        rest = rest.strip_prefix('.')?.trim_start();
    }
}

/// The rest of a TOML basic string after its opening quote: its value and
/// what follows the closing quote. The escapes of TOML; `None` for a bad
/// escape or no closing quote.
fn basic_string(body: &str) -> Option<(String, &str)> {
    let mut out = String::new();
    let mut chars = body.char_indices();
    while let Some((i, c)) = chars.next() {
        match c {
            '"' => return Some((out, &body[i + 1..])),
            '\\' => {
                let (_, e) = chars.next()?;
                match e {
                    '"' => out.push('"'),
                    '\\' => out.push('\\'),
                    'b' => out.push('\u{8}'),
                    't' => out.push('\t'),
                    'n' => out.push('\n'),
                    'f' => out.push('\u{c}'),
                    'r' => out.push('\r'),
                    'e' => out.push('\u{1b}'),
                    'u' | 'U' => {
                        let len = if e == 'u' { 4 } else { 8 };
                        let hex: String = (0..len).map(|_| chars.next().map(|(_, h)| h)).collect::<Option<_>>()?;
                        out.push(char::from_u32(u32::from_str_radix(&hex, 16).ok()?)?);
                    }
                    _ => return None,
                }
            }
            c => out.push(c),
        }
    }
    None
}

/// Splits `KEY=VALUE` at the first `=` outside a quoted key.
fn split_assignment(arg: &str) -> Option<(&str, &str)> {
    let mut quote = None;
    let mut escaped = false;
    for (i, c) in arg.char_indices() {
        match quote {
            Some('"') if escaped => escaped = false,
            Some('"') if c == '\\' => escaped = true,
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == '=' => return Some((&arg[..i], &arg[i + 1..])),
            None => {}
        }
    }
    None
}

/// The most parts a `--set` key path may have.
const MAX_KEY_PARTS: usize = 32;

/// Applies `KEY=VALUE` to the document. Missing tables on the way are
/// created; array elements must exist.
pub fn apply_override(doc: &mut Node, arg: &str) -> Result<(), String> {
    let Some((key, value)) = split_assignment(arg) else {
        return Err(format!("--set {arg}: expected KEY=VALUE, e.g. --set sim.seed=7"));
    };
    let key = key.trim();
    let Some(steps) = split_path(key) else {
        return Err(format!(
            "--set {arg}: `{key}` is not a key path (use dots, e.g. swarm.connectivity or obstacles[0].radius)"
        ));
    };
    // No scenario key is nested deeper; a path of thousands of parts would
    // make tables as deep (their drop recursing past the stack).
    if steps.len() > MAX_KEY_PARTS {
        let shown: String = key.chars().take(40).collect();
        return Err(format!(
            "--set {shown}...: a key path of {} parts; no scenario key has more than {MAX_KEY_PARTS}",
            steps.len()
        ));
    }
    let origin = Origin::Set(arg.to_string());
    let new = parse_override_value(value.trim(), &origin);
    let mut cur = doc;
    for (i, step) in steps.iter().enumerate() {
        let last = i + 1 == steps.len();
        match step {
            Step::Key(k) => {
                let Value::Table(entries) = &mut cur.value else {
                    return Err(format!("--set {arg}: `{}` is not a table", render(&steps[..i])));
                };
                let pos = match entries.iter().position(|(name, _)| name == k) {
                    Some(p) => p,
                    None if matches!(steps.get(i + 1), Some(Step::Index(_))) => {
                        return Err(format!(
                            "--set {arg}: `{}` does not exist; --set changes array elements but cannot add them",
                            render(&steps[..=i])
                        ));
                    }
                    None => {
                        entries.push((
                            k.clone(),
                            Node {
                                value: Value::Table(Vec::new()),
                                origin: origin.clone(),
                            },
                        ));
                        entries.len() - 1
                    }
                };
                if last {
                    entries[pos].1 = new;
                    return Ok(());
                }
                cur = &mut entries[pos].1;
            }
            Step::Index(idx) => {
                let Value::Array(items) = &mut cur.value else {
                    return Err(format!("--set {arg}: `{}` is not an array", render(&steps[..i])));
                };
                let len = items.len();
                let Some(item) = items.get_mut(*idx) else {
                    return Err(format!("--set {arg}: `{}` has {len} elements, no index {idx}", render(&steps[..i])));
                };
                if last {
                    *item = new;
                    return Ok(());
                }
                cur = item;
            }
        }
    }
    Ok(())
}

fn render(steps: &[Step]) -> String {
    let mut s = String::new();
    for st in steps {
        match st {
            Step::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Step::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    if s.is_empty() { "the document".into() } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A key path deeper than any scenario's is refused before any table
    /// is made (80,000 parts overflowed the stack when dropped).
    #[test]
    fn deep_key_paths_are_refused() {
        let mut doc = Node {
            value: Value::Table(Vec::new()),
            origin: Origin::Line(1),
        };
        let deep = format!("{}=1", vec!["a"; 80_000].join("."));
        let e = apply_override(&mut doc, &deep).unwrap_err();
        assert!(e.contains("80000 parts"), "{e}");
        assert!(e.len() < 200, "the message repeats the whole key: {} bytes", e.len());
        assert!(apply_override(&mut doc, &format!("{}=1", vec!["a"; MAX_KEY_PARTS].join("."))).is_ok());
    }

    #[test]
    fn paths_split_both_ways() {
        assert_eq!(split_path("obstacles[1].radius"), split_path("obstacles.1.radius"));
        assert!(split_path("a..b").is_none());
        assert!(split_path("a[x]").is_none());
        assert!(split_path("").is_none());
        assert!(split_path("a.").is_none());
        assert!(split_path(".a").is_none());
        assert!(split_path("a b").is_none());
        assert!(split_path("\"a").is_none());
        assert!(split_path("[0].a").is_none());
        // Quoted keys, as TOML writes them, and spaces around the dots.
        let plain = split_path("sim.dt");
        assert_eq!(split_path("\"sim\".dt"), plain);
        assert_eq!(split_path("'sim'.\"dt\""), plain);
        assert_eq!(split_path(" sim . dt "), plain);
        assert_eq!(split_path("\"s\\u0069m\".dt"), plain);
        assert_eq!(split_path("\"a.b\".c"), Some(vec![Step::Key("a.b".into()), Step::Key("c".into())]));
        assert_eq!(split_path("\"1\""), Some(vec![Step::Key("1".into())]));
        assert_eq!(
            split_path("obstacles[0][2]"),
            Some(vec![Step::Key("obstacles".into()), Step::Index(0), Step::Index(2)])
        );
        assert_eq!(split_path("obstacles [0] .radius"), split_path("obstacles[0].radius"));
        // `=` inside a quoted key is part of it.
        assert_eq!(split_assignment("\"a=b\".c=1"), Some(("\"a=b\".c", "1")));
        assert_eq!(split_assignment("'a=b'.c = 'x=y'"), Some(("'a=b'.c ", " 'x=y'")));
        assert_eq!(split_assignment("\"a\\\"=\".c=1"), Some(("\"a\\\"=\".c", "1")));
        assert_eq!(split_assignment("sim.dt=0.1=2"), Some(("sim.dt", "0.1=2")));
        assert_eq!(split_assignment("\"unclosed=1"), None);
    }

    #[test]
    fn lines_are_one_based() {
        let doc = parse_document("name = \"x\"\n\n[sim]\ndt = 0.1\n").unwrap();
        let Value::Table(t) = doc.value else { panic!() };
        assert_eq!(t[0].1.origin, Origin::Line(1));
        let Value::Table(sim) = &t[1].1.value else { panic!() };
        assert_eq!(sim[0].1.origin, Origin::Line(4));
    }

    #[test]
    fn bare_override_values_are_strings() {
        let n = parse_override_value("line-of-sight", &Origin::Default);
        assert_eq!(n.value, Value::Str("line-of-sight".into()));
        let n = parse_override_value("7", &Origin::Default);
        assert_eq!(n.value, Value::Int(7));
    }
}
