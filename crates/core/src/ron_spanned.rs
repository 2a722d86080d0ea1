//! A RON reader that keeps the line and column of every value.
//!
//! Graph validation must point at the exact place of a mistake ("graphs/x.ron:12:15: node `pk`:
//! parameter `distance` must be ≥ 1"), which a plain deserializer cannot do after the fact. This
//! reader covers the RON a graph uses: named and anonymous structs and tuples, lists, maps,
//! `Some`/`None`, unit, enum identifiers, strings (with escapes and raw strings), chars, numbers,
//! booleans, and `//` / `/* */` comments. Values convert to JSON for serde-typed node parameters.

use std::fmt;

/// A 1-based line and column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub struct Pos {
    pub line: usize,
    pub column: usize,
}

impl fmt::Display for Pos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// A value and where it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Spanned {
    pub pos: Pos,
    pub value: Value,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Unit,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Char(char),
    /// A bare identifier: an enum variant, or `None`.
    Ident(String),
    Some(Box<Spanned>),
    List(Vec<Spanned>),
    Map(Vec<(Spanned, Spanned)>),
    Struct {
        name: Option<String>,
        fields: Vec<(String, Pos, Spanned)>,
    },
    Tuple {
        name: Option<String>,
        items: Vec<Spanned>,
    },
}

impl Spanned {
    /// The field `name` of a struct value.
    pub fn field(&self, name: &str) -> Option<&Spanned> {
        match &self.value {
            Value::Struct { fields, .. } => fields.iter().find(|(n, _, _)| n == name).map(|(_, _, v)| v),
            _ => None,
        }
    }

    pub fn as_str(&self) -> Option<&str> {
        match &self.value {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }

    /// A short description of the value's kind, for error messages.
    pub fn kind(&self) -> &'static str {
        match &self.value {
            Value::Unit => "unit `()`",
            Value::Bool(_) => "a boolean",
            Value::Int(_) => "an integer",
            Value::Float(_) => "a number",
            Value::Str(_) => "a string",
            Value::Char(_) => "a char",
            Value::Ident(_) => "an identifier",
            Value::Some(_) => "`Some(..)`",
            Value::List(_) => "a list",
            Value::Map(_) => "a map",
            Value::Struct { .. } => "a struct",
            Value::Tuple { .. } => "a tuple",
        }
    }

    /// The JSON form used to deserialize typed parameters: structs and maps become objects,
    /// tuples and lists arrays, `Some(x)` is `x`, `None` and `()` are null, identifiers strings.
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::Value as J;
        match &self.value {
            Value::Unit => J::Null,
            Value::Bool(b) => J::Bool(*b),
            Value::Int(i) => J::from(*i),
            Value::Float(f) => serde_json::Number::from_f64(*f).map(J::Number).unwrap_or(J::Null),
            Value::Str(s) => J::String(s.clone()),
            Value::Char(c) => J::String(c.to_string()),
            Value::Ident(i) if i == "None" => J::Null,
            Value::Ident(i) => J::String(i.clone()),
            Value::Some(inner) => inner.to_json(),
            Value::List(items) | Value::Tuple { items, .. } => J::Array(items.iter().map(Spanned::to_json).collect()),
            Value::Map(entries) => J::Object(
                entries
                    .iter()
                    .map(|(k, v)| {
                        let key = match &k.value {
                            Value::Str(s) | Value::Ident(s) => s.clone(),
                            other => format!("{other:?}"),
                        };
                        (key, v.to_json())
                    })
                    .collect(),
            ),
            Value::Struct { fields, .. } => {
                J::Object(fields.iter().map(|(k, _, v)| (k.clone(), v.to_json())).collect())
            }
        }
    }
}

/// A syntax error with its position.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntaxError {
    pub pos: Pos,
    pub message: String,
}

impl fmt::Display for SyntaxError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.pos, self.message)
    }
}

impl std::error::Error for SyntaxError {}

/// Parses one RON value (the whole text, apart from whitespace and comments).
pub fn parse(text: &str) -> Result<Spanned, SyntaxError> {
    let mut p = Parser { chars: text.chars().collect(), at: 0, line: 1, column: 1, depth: 0 };
    p.skip_ws()?;
    // A leading `#![enable(...)]` attribute is valid RON; graphs have no use for it.
    while p.peek() == Some('#') {
        while let Some(c) = p.peek() {
            p.bump();
            if c == ']' {
                break;
            }
        }
        p.skip_ws()?;
    }
    let value = p.value()?;
    p.skip_ws()?;
    if p.peek().is_some() {
        return Err(p.error("unexpected text after the end of the value"));
    }
    Ok(value)
}

/// How deep values may nest in a RON file.
pub const MAX_DEPTH: usize = 64;

struct Parser {
    /// How many values enclose the one being parsed.
    depth: usize,
    chars: Vec<char>,
    at: usize,
    line: usize,
    column: usize,
}

impl Parser {
    fn pos(&self) -> Pos {
        Pos { line: self.line, column: self.column }
    }

    fn error(&self, message: impl Into<String>) -> SyntaxError {
        SyntaxError { pos: self.pos(), message: message.into() }
    }

    fn peek(&self) -> Option<char> {
        self.chars.get(self.at).copied()
    }

    fn peek_at(&self, offset: usize) -> Option<char> {
        self.chars.get(self.at + offset).copied()
    }

    fn bump(&mut self) -> Option<char> {
        let c = self.peek()?;
        self.at += 1;
        if c == '\n' {
            self.line += 1;
            self.column = 1;
        } else {
            self.column += 1;
        }
        Some(c)
    }

    fn skip_ws(&mut self) -> Result<(), SyntaxError> {
        loop {
            match (self.peek(), self.peek_at(1)) {
                (Some(c), _) if c.is_whitespace() => {
                    self.bump();
                }
                (Some('/'), Some('/')) => {
                    while let Some(c) = self.bump() {
                        if c == '\n' {
                            break;
                        }
                    }
                }
                (Some('/'), Some('*')) => {
                    let start = self.pos();
                    self.bump();
                    self.bump();
                    let mut depth = 1;
                    while depth > 0 {
                        match (self.bump(), self.peek()) {
                            (None, _) => {
                                return Err(SyntaxError { pos: start, message: "unterminated block comment".into() })
                            }
                            (Some('*'), Some('/')) => {
                                self.bump();
                                depth -= 1;
                            }
                            (Some('/'), Some('*')) => {
                                self.bump();
                                depth += 1;
                            }
                            _ => {}
                        }
                    }
                }
                _ => return Ok(()),
            }
        }
    }

    fn expect(&mut self, wanted: char) -> Result<(), SyntaxError> {
        self.skip_ws()?;
        match self.peek() {
            Some(c) if c == wanted => {
                self.bump();
                Ok(())
            }
            Some(c) => Err(self.error(format!("expected `{wanted}`, found `{c}`"))),
            None => Err(self.error(format!("expected `{wanted}`, found the end of the file"))),
        }
    }

    /// A value, nested at most [`MAX_DEPTH`] deep: the parser (and everything that walks the
    /// value afterwards) recurses, and a graph file needs a handful of levels.
    fn value(&mut self) -> Result<Spanned, SyntaxError> {
        if self.depth >= MAX_DEPTH {
            return Err(self.error(format!("values nested more than {MAX_DEPTH} deep (a graph needs a few levels)")));
        }
        self.depth += 1;
        let value = self.value_at_depth();
        self.depth -= 1;
        value
    }

    fn value_at_depth(&mut self) -> Result<Spanned, SyntaxError> {
        self.skip_ws()?;
        let pos = self.pos();
        let value = match self.peek() {
            None => return Err(self.error("expected a value, found the end of the file")),
            Some('"') => Value::Str(self.string()?),
            Some('r') if matches!(self.peek_at(1), Some('"') | Some('#')) => Value::Str(self.raw_string()?),
            Some('\'') => self.char_literal()?,
            Some('[') => Value::List(self.sequence('[', ']')?),
            Some('{') => Value::Map(self.map()?),
            Some('(') => self.parenthesised(None)?,
            Some(c) if c.is_ascii_digit() || c == '-' || c == '+' || c == '.' => self.number()?,
            Some(c) if c.is_alphabetic() || c == '_' => {
                let ident = self.ident();
                match ident.as_str() {
                    "true" => Value::Bool(true),
                    "false" => Value::Bool(false),
                    "inf" => Value::Float(f64::INFINITY),
                    "NaN" => Value::Float(f64::NAN),
                    _ => {
                        self.skip_ws()?;
                        if self.peek() == Some('(') {
                            if ident == "Some" {
                                self.bump();
                                let inner = self.value()?;
                                self.skip_ws()?;
                                if self.peek() == Some(',') {
                                    self.bump();
                                }
                                self.expect(')')?;
                                Value::Some(Box::new(inner))
                            } else {
                                self.parenthesised(Some(ident))?
                            }
                        } else {
                            Value::Ident(ident)
                        }
                    }
                }
            }
            Some(c) => return Err(self.error(format!("unexpected `{c}`: expected a value"))),
        };
        Ok(Spanned { pos, value })
    }

    fn ident(&mut self) -> String {
        let mut s = String::new();
        while let Some(c) = self.peek() {
            if c.is_alphanumeric() || c == '_' {
                s.push(c);
                self.bump();
            } else {
                break;
            }
        }
        s
    }

    /// `(` … `)` after an optional name: a struct if it starts with `ident:`, else a tuple.
    fn parenthesised(&mut self, name: Option<String>) -> Result<Value, SyntaxError> {
        self.expect('(')?;
        self.skip_ws()?;
        if self.peek() == Some(')') {
            self.bump();
            return Ok(match name {
                Some(name) => Value::Struct { name: Some(name), fields: Vec::new() },
                None => Value::Unit,
            });
        }
        if self.looks_like_field() {
            let mut fields = Vec::new();
            // A set, not a scan of `fields`: a struct of n fields parses in O(n).
            let mut seen = std::collections::HashSet::new();
            loop {
                self.skip_ws()?;
                if self.peek() == Some(')') {
                    self.bump();
                    break;
                }
                let pos = self.pos();
                let key = self.ident();
                if key.is_empty() {
                    return Err(self.error("expected a field name"));
                }
                if !seen.insert(key.clone()) {
                    return Err(SyntaxError { pos, message: format!("field `{key}` is given twice") });
                }
                self.expect(':')?;
                let value = self.value()?;
                fields.push((key, pos, value));
                if self.separator_or_close(')', "after a field")? {
                    break;
                }
            }
            Ok(Value::Struct { name, fields })
        } else {
            let mut items = Vec::new();
            loop {
                self.skip_ws()?;
                if self.peek() == Some(')') {
                    self.bump();
                    break;
                }
                items.push(self.value()?);
                if self.separator_or_close(')', "in a tuple")? {
                    break;
                }
            }
            Ok(Value::Tuple { name, items })
        }
    }

    /// After an item of a struct, tuple, list or map (`place` says which): consumes a `,`
    /// (false) or the `close` (true, the end of the container).
    fn separator_or_close(&mut self, close: char, place: &str) -> Result<bool, SyntaxError> {
        self.skip_ws()?;
        match self.peek() {
            Some(',') => {
                self.bump();
                Ok(false)
            }
            Some(c) if c == close => {
                self.bump();
                Ok(true)
            }
            Some(c) => Err(self.error(format!("expected `,` or `{close}` {place}, found `{c}`"))),
            None => Err(self.error(format!("expected `{close}` {place}, found the end of the file"))),
        }
    }

    fn looks_like_field(&self) -> bool {
        let mut i = self.at;
        match self.chars.get(i) {
            Some(c) if c.is_alphabetic() || *c == '_' => {}
            _ => return false,
        }
        while matches!(self.chars.get(i), Some(c) if c.is_alphanumeric() || *c == '_') {
            i += 1;
        }
        while matches!(self.chars.get(i), Some(c) if c.is_whitespace()) {
            i += 1;
        }
        self.chars.get(i) == Some(&':')
    }

    fn sequence(&mut self, open: char, close: char) -> Result<Vec<Spanned>, SyntaxError> {
        self.expect(open)?;
        let mut items = Vec::new();
        loop {
            self.skip_ws()?;
            if self.peek() == Some(close) {
                self.bump();
                return Ok(items);
            }
            items.push(self.value()?);
            if self.separator_or_close(close, "in a list")? {
                return Ok(items);
            }
        }
    }

    fn map(&mut self) -> Result<Vec<(Spanned, Spanned)>, SyntaxError> {
        self.expect('{')?;
        let mut entries = Vec::new();
        loop {
            self.skip_ws()?;
            if self.peek() == Some('}') {
                self.bump();
                return Ok(entries);
            }
            let key = self.value()?;
            self.expect(':')?;
            let value = self.value()?;
            entries.push((key, value));
            if self.separator_or_close('}', "in a map")? {
                return Ok(entries);
            }
        }
    }

    fn string(&mut self) -> Result<String, SyntaxError> {
        let start = self.pos();
        self.bump();
        let mut s = String::new();
        loop {
            match self.bump() {
                None => return Err(SyntaxError { pos: start, message: "unterminated string".into() }),
                Some('"') => return Ok(s),
                Some('\\') => {
                    let escaped = match self.bump() {
                        Some('n') => '\n',
                        Some('t') => '\t',
                        Some('r') => '\r',
                        Some('0') => '\0',
                        Some('\\') => '\\',
                        Some('"') => '"',
                        Some('\'') => '\'',
                        Some('u') => {
                            self.expect('{')?;
                            let mut hex = String::new();
                            while let Some(c) = self.peek() {
                                if c == '}' {
                                    break;
                                }
                                hex.push(c);
                                self.bump();
                            }
                            self.expect('}')?;
                            u32::from_str_radix(&hex, 16)
                                .ok()
                                .and_then(char::from_u32)
                                .ok_or_else(|| self.error(format!("bad unicode escape `\\u{{{hex}}}`")))?
                        }
                        Some(c) => return Err(self.error(format!("unknown escape `\\{c}`"))),
                        None => return Err(SyntaxError { pos: start, message: "unterminated string".into() }),
                    };
                    s.push(escaped);
                }
                Some(c) => s.push(c),
            }
        }
    }

    fn raw_string(&mut self) -> Result<String, SyntaxError> {
        let start = self.pos();
        self.bump();
        let mut hashes = 0;
        while self.peek() == Some('#') {
            hashes += 1;
            self.bump();
        }
        self.expect('"')?;
        let mut s = String::new();
        loop {
            match self.bump() {
                None => return Err(SyntaxError { pos: start, message: "unterminated raw string".into() }),
                Some('"') if (0..hashes).all(|k| self.peek_at(k) == Some('#')) => {
                    for _ in 0..hashes {
                        self.bump();
                    }
                    return Ok(s);
                }
                Some(c) => s.push(c),
            }
        }
    }

    fn char_literal(&mut self) -> Result<Value, SyntaxError> {
        self.bump();
        let c = match self.bump() {
            Some('\\') => match self.bump() {
                Some('n') => '\n',
                Some('t') => '\t',
                Some(c) => c,
                None => return Err(self.error("unterminated char")),
            },
            Some(c) => c,
            None => return Err(self.error("unterminated char")),
        };
        self.expect('\'')?;
        Ok(Value::Char(c))
    }

    fn number(&mut self) -> Result<Value, SyntaxError> {
        let pos = self.pos();
        let mut s = String::new();
        while let Some(c) = self.peek() {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '+' | '.' | '_') {
                // A sign is part of the number only at its start or after an exponent.
                if (c == '-' || c == '+') && !(s.is_empty() || s.ends_with('e') || s.ends_with('E')) {
                    break;
                }
                s.push(c);
                self.bump();
            } else {
                break;
            }
        }
        let clean: String = s.chars().filter(|c| *c != '_').collect();
        if clean == "-inf" {
            return Ok(Value::Float(f64::NEG_INFINITY));
        }
        let is_float = clean.contains(['.', 'e', 'E']) && !clean.starts_with("0x");
        if !is_float {
            let parsed = if let Some(hex) = clean.strip_prefix("0x") {
                i64::from_str_radix(hex, 16).ok()
            } else {
                clean.parse::<i64>().ok()
            };
            if let Some(i) = parsed {
                return Ok(Value::Int(i));
            }
        }
        clean
            .parse::<f64>()
            .map(Value::Float)
            .map_err(|_| SyntaxError { pos, message: format!("`{s}` is not a number") })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_structs_lists_maps_with_positions() {
        let text = "// graph\nGraph(\n  args: {\"input\": \"a.wav\"},\n  nodes: [Node(id: \"x\", kind: \"rms\", params: (n: 3, w: 2.5e-1, on: true, o: Some(1)))],\n  edges: [\"a.b -> c.d\"], /* done */\n)";
        let v = parse(text).unwrap();
        let nodes = v.field("nodes").unwrap();
        let Value::List(nodes) = &nodes.value else { panic!() };
        assert_eq!(nodes[0].pos, Pos { line: 4, column: 11 });
        let params = nodes[0].field("params").unwrap();
        assert_eq!(params.to_json(), serde_json::json!({"n": 3, "w": 0.25, "on": true, "o": 1}));
        assert_eq!(v.field("args").unwrap().to_json(), serde_json::json!({"input": "a.wav"}));
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_stack_overflow() {
        let ok = format!("{}1{}", "[".repeat(MAX_DEPTH - 1), "]".repeat(MAX_DEPTH - 1));
        assert!(parse(&ok).is_ok());
        for opener in ["[", "(", "Some("] {
            let deep = format!("{}1", opener.repeat(20_000));
            let e = parse(&deep).unwrap_err();
            assert!(e.message.contains("nested more than 64 deep"), "{e}");
            assert_eq!(e.pos.line, 1);
        }
    }

    #[test]
    fn reports_syntax_errors_with_position() {
        let err = parse("Graph(\n  nodes: [1, 2,, ],\n)").unwrap_err();
        assert_eq!(err.pos.line, 2);
        let err = parse("\"abc").unwrap_err();
        assert!(err.message.contains("unterminated"));
        assert!(parse("(a: 1, a: 2)").unwrap_err().message.contains("twice"));
    }

    #[test]
    fn numbers() {
        assert_eq!(parse("-12").unwrap().value, Value::Int(-12));
        assert_eq!(parse("1_000").unwrap().value, Value::Int(1000));
        assert_eq!(parse("1e3").unwrap().value, Value::Float(1000.0));
        assert_eq!(parse("[1,-2]").unwrap().to_json(), serde_json::json!([1, -2]));
        assert!(parse("1.2.3").is_err());
    }
}
