//! Where a field path sits in RON source text, and which field a position belongs to.
//!
//! Errors found after parsing (a porosity out of range, an unknown material name) only know the
//! path of the value they concern, such as `bodies[1].material` or
//! `materials["foam"].porosity`. [`SourceIndex`] recovers line and column from the text with a
//! small, tolerant scan of RON: it tracks nesting of `(`, `[` and `{`, treats an identifier
//! followed by `:` as a field name, numbers the elements of lists and tuples, keys maps by their
//! (string) keys, and skips strings, characters and comments. It never fails: on malformed text
//! it records the first bracket mismatch (used to explain syntax errors) and carries on.
//!
//! Path syntax, shared with the validator: fields are joined with `.`, list and tuple elements
//! are `[i]`, map entries are `[key]` with the key written as a Rust string literal
//! (`materials["foam"]`). Named wrappers (`Porous(...)`, `Box(...)`, `Some(...)`) are
//! transparent: the fields of `shape: Box(min: ...)` are `shape.min`, and the single value of
//! `Isotropic(1e-9)` or `Some(2.0)` has the path of the wrapper itself.

/// A 1-based line and column (columns count characters, as ron does).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Pos {
    /// Line, from 1.
    pub line: usize,
    /// Column in characters, from 1.
    pub col: usize,
}

impl Pos {
    /// The start of the text, the location of last resort.
    pub const START: Pos = Pos { line: 1, col: 1 };
}

/// Path of a field inside a struct at `parent`.
pub(crate) fn field(parent: &str, name: &str) -> String {
    if parent.is_empty() {
        name.to_owned()
    } else {
        format!("{parent}.{name}")
    }
}

/// Path of element `i` of a list or tuple at `parent`.
pub(crate) fn index(parent: &str, i: usize) -> String {
    format!("{parent}[{i}]")
}

/// Path of the entry `key` of a map at `parent`.
pub(crate) fn key(parent: &str, key: &str) -> String {
    format!("{parent}[{key:?}]")
}

/// The byte offsets at which the segments of `path` start (after the first), ignoring `.` and
/// `[` inside quoted map keys.
fn segment_starts(path: &str) -> Vec<usize> {
    let mut starts = Vec::new();
    let mut in_str = false;
    let mut escaped = false;
    for (i, c) in path.char_indices() {
        if in_str {
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == '"' {
                in_str = false;
            }
        } else if c == '"' {
            in_str = true;
        } else if (c == '.' || c == '[') && i > 0 {
            starts.push(i);
        }
    }
    starts
}

/// The enclosing path of `path` (`a.b[2]` → `a.b` → `a` → ``), or `None` for the root.
pub(crate) fn parent(path: &str) -> Option<&str> {
    if path.is_empty() {
        return None;
    }
    match segment_starts(path).last() {
        Some(&i) => Some(&path[..i]),
        None => Some(""),
    }
}

/// The last segment of `path` without its leading `.`: `materials["foam"].porosity` →
/// `porosity`, `motion.times[2]` → `times[2]` is not split (only at `.`).
pub(crate) fn last_field(path: &str) -> &str {
    let mut last = 0;
    for i in segment_starts(path) {
        if path[i..].starts_with('.') {
            last = i + 1;
        }
    }
    &path[last..]
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Open(char),
    Close(char),
    Colon,
    Comma,
    /// Identifier, number or keyword (`true`, `NaN`, `inf`, `r#raw`).
    Word(String),
    /// String literal with escapes resolved.
    Str(String),
    /// Anything else: a character literal or a stray character.
    Other,
}

#[derive(Debug, Clone)]
struct Token {
    tok: Tok,
    start: Pos,
    end: Pos,
}

/// One value found in the source.
#[derive(Debug, Clone)]
struct Entry {
    path: String,
    /// Position of the field name or map key that introduces the value, if any.
    key: Option<Pos>,
    /// First character of the value.
    start: Pos,
    /// Last character of the value.
    end: Pos,
}

impl Entry {
    fn contains(&self, pos: Pos) -> bool {
        self.key.unwrap_or(self.start) <= pos && pos <= self.end
    }
}

/// The values of a RON text by path, with the first structural (bracket or string) problem.
#[derive(Debug, Clone)]
pub(crate) struct SourceIndex {
    entries: Vec<Entry>,
    syntax_error: Option<(Pos, String)>,
    /// Position of the first bracket opened at nesting depth d + 1, for each depth reached.
    first_open_at_depth: Vec<Pos>,
    /// The first string literal of more than [`LONG_STRING`] characters: start and length.
    long_string: Option<(Pos, usize)>,
}

/// Strings longer than this many characters are remembered by the index (for limits).
const LONG_STRING: usize = 256;

impl SourceIndex {
    /// Scans `source`. Never fails; malformed text gives a partial index.
    pub fn new(source: &str) -> Self {
        let (tokens, lex_error) = lex(source);
        let long_string = tokens.iter().find_map(|t| match &t.tok {
            Tok::Str(s) if s.len() > LONG_STRING => {
                let n = s.chars().count();
                (n > LONG_STRING).then_some((t.start, n))
            }
            _ => None,
        });
        let mut parser = Parser {
            tokens,
            at: 0,
            stack: Vec::new(),
            entries: Vec::new(),
            error: None,
            first_open_at_depth: Vec::new(),
        };
        parser.root();
        let syntax_error = lex_error.or(parser.error);
        Self {
            entries: parser.entries,
            syntax_error,
            first_open_at_depth: parser.first_open_at_depth,
            long_string,
        }
    }

    /// The first violation of the parser limits: brackets nested deeper than `max_depth`
    /// (at the first bracket too deep), or a string of more than `max_string` characters
    /// (`max_string` at least [`LONG_STRING`]), with a message.
    pub fn limit_error(&self, max_depth: usize, max_string: usize) -> Option<(Pos, String)> {
        let deep = self.first_open_at_depth.get(max_depth).map(|&pos| {
            let message = format!(
                "brackets nested deeper than {max_depth} levels (a scene needs fewer than 10)"
            );
            (pos, message)
        });
        let long = self
            .long_string
            .filter(|&(_, n)| n > max_string.max(LONG_STRING))
            .map(|(pos, n)| {
                let message = format!(
                    "a string of {n} characters; at most {max_string} are accepted (names and \
                     mesh paths)"
                );
                (pos, message)
            });
        match (deep, long) {
            (Some(a), Some(b)) => Some(if b.0 < a.0 { b } else { a }),
            (a, b) => a.or(b),
        }
    }

    /// Start of the value at exactly `path` (the first occurrence), if it is written in the text.
    pub fn find(&self, path: &str) -> Option<Pos> {
        self.entries
            .iter()
            .filter(|e| e.path == path)
            .map(|e| e.start)
            .min()
    }

    /// Start of the value at `path`, else of the nearest enclosing value written in the text,
    /// else 1:1.
    pub fn locate(&self, path: &str) -> Pos {
        let mut current = Some(path);
        while let Some(p) = current {
            if let Some(pos) = self.find(p) {
                return pos;
            }
            current = parent(p);
        }
        Pos::START
    }

    /// Path of the innermost value (with its field name or key) that contains `pos`; the root
    /// path `""` when none does.
    pub fn path_at(&self, pos: Pos) -> &str {
        self.entries
            .iter()
            .filter(|e| e.contains(pos))
            .max_by(|a, b| {
                (a.key.unwrap_or(a.start), a.path.len())
                    .cmp(&(b.key.unwrap_or(b.start), b.path.len()))
            })
            .map_or("", |e| e.path.as_str())
    }

    /// The first unbalanced bracket, unterminated string or comment, with a message.
    pub fn syntax_error(&self) -> Option<&(Pos, String)> {
        self.syntax_error.as_ref()
    }

    /// A second occurrence of an entry of the map at `map_path`: its key and the position of
    /// its key.
    pub fn duplicate_key(&self, map_path: &str) -> Option<(&str, Pos)> {
        let mut seen = std::collections::HashSet::new();
        let mut entries: Vec<&Entry> = self
            .entries
            .iter()
            .filter(|e| e.key.is_some() && parent(&e.path) == Some(map_path))
            .collect();
        entries.sort_by_key(|e| e.start);
        for e in entries {
            if !seen.insert(e.path.as_str()) {
                return Some((&e.path, e.key.unwrap_or(e.start)));
            }
        }
        None
    }
}

/// The first position at or after `pos` that is not whitespace or inside a comment (ron
/// reports some errors at the whitespace before the offending token); `pos` itself if only
/// whitespace follows.
pub(crate) fn skip_blank(source: &str, pos: Pos) -> Pos {
    let mut cur = Cursor {
        chars: source.chars().collect(),
        i: 0,
        line: 1,
        col: 1,
    };
    while cur.peek(0).is_some() && cur.pos() < pos {
        cur.bump();
    }
    loop {
        match (cur.peek(0), cur.peek(1)) {
            (None, _) => return pos,
            (Some(c), _) if c.is_whitespace() => {
                cur.bump();
            }
            (Some('/'), Some('/')) => {
                while cur.peek(0).is_some_and(|c| c != '\n') {
                    cur.bump();
                }
            }
            (Some('/'), Some('*')) => {
                cur.bump();
                cur.bump();
                let mut depth = 1;
                while depth > 0 {
                    match (cur.peek(0), cur.peek(1)) {
                        (None, _) => return pos,
                        (Some('*'), Some('/')) => {
                            depth -= 1;
                            cur.bump();
                        }
                        (Some('/'), Some('*')) => {
                            depth += 1;
                            cur.bump();
                        }
                        _ => {}
                    }
                    cur.bump();
                }
            }
            _ => return cur.pos(),
        }
    }
}

/// Text of the token that starts at `pos` (a string with its quotes, or a run of characters up
/// to a delimiter), at most 40 characters; empty at the end of the text.
pub(crate) fn token_text_at(source: &str, pos: Pos) -> String {
    let Some(line) = source.split('\n').nth(pos.line.saturating_sub(1)) else {
        return String::new();
    };
    let rest: Vec<char> = line.chars().skip(pos.col.saturating_sub(1)).collect();
    let mut out = String::new();
    match rest.first() {
        None => {}
        Some('"') => {
            out.push('"');
            let mut escaped = false;
            for &c in &rest[1..] {
                out.push(c);
                if escaped {
                    escaped = false;
                } else if c == '\\' {
                    escaped = true;
                } else if c == '"' {
                    break;
                }
            }
        }
        Some(&c) if "()[]{},:".contains(c) => out.push(c),
        Some(_) => {
            for &c in &rest {
                if c.is_whitespace() || "()[]{},:".contains(c) {
                    break;
                }
                out.push(c);
            }
        }
    }
    if out.chars().count() > 40 {
        let mut short: String = out.chars().take(37).collect();
        short.push_str("...");
        short
    } else {
        out.trim_end_matches('\r').to_owned()
    }
}

struct Cursor {
    chars: Vec<char>,
    i: usize,
    line: usize,
    col: usize,
}

impl Cursor {
    fn peek(&self, ahead: usize) -> Option<char> {
        self.chars.get(self.i + ahead).copied()
    }

    fn pos(&self) -> Pos {
        Pos {
            line: self.line,
            col: self.col,
        }
    }

    /// Consumes one character and returns the position it had.
    fn bump(&mut self) -> Pos {
        let pos = self.pos();
        if let Some(c) = self.peek(0) {
            self.i += 1;
            if c == '\n' {
                self.line += 1;
                self.col = 1;
            } else {
                self.col += 1;
            }
        }
        pos
    }
}

fn is_word_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_' || c == '.'
}

/// Splits `source` into tokens; also returns the first unterminated string or comment.
fn lex(source: &str) -> (Vec<Token>, Option<(Pos, String)>) {
    let mut cur = Cursor {
        chars: source.chars().collect(),
        i: 0,
        line: 1,
        col: 1,
    };
    let mut tokens = Vec::new();
    while let Some(c) = cur.peek(0) {
        let start = cur.pos();
        let tok = match c {
            _ if c.is_whitespace() => {
                cur.bump();
                continue;
            }
            '/' if cur.peek(1) == Some('/') => {
                while cur.peek(0).is_some_and(|c| c != '\n') {
                    cur.bump();
                }
                continue;
            }
            '/' if cur.peek(1) == Some('*') => {
                cur.bump();
                cur.bump();
                let mut depth = 1;
                while depth > 0 {
                    match (cur.peek(0), cur.peek(1)) {
                        (None, _) => {
                            let msg = "unclosed block comment: `/*` without a matching `*/`";
                            return (tokens, Some((start, msg.to_owned())));
                        }
                        (Some('*'), Some('/')) => {
                            depth -= 1;
                            cur.bump();
                        }
                        (Some('/'), Some('*')) => {
                            depth += 1;
                            cur.bump();
                        }
                        _ => {}
                    }
                    cur.bump();
                }
                continue;
            }
            '(' | '[' | '{' => {
                cur.bump();
                Tok::Open(c)
            }
            ')' | ']' | '}' => {
                cur.bump();
                Tok::Close(c)
            }
            ':' => {
                cur.bump();
                Tok::Colon
            }
            ',' => {
                cur.bump();
                Tok::Comma
            }
            '"' => match lex_string(&mut cur) {
                Some(s) => Tok::Str(s),
                None => return (tokens, Some((start, unterminated_string()))),
            },
            'b' if cur.peek(1) == Some('"') => {
                cur.bump();
                match lex_string(&mut cur) {
                    Some(s) => Tok::Str(s),
                    None => return (tokens, Some((start, unterminated_string()))),
                }
            }
            'r' | 'b' if raw_string_hashes(&cur).is_some() => {
                let (skip, hashes) = raw_string_hashes(&cur).unwrap_or((0, 0));
                for _ in 0..skip {
                    cur.bump();
                }
                match lex_raw_string(&mut cur, hashes) {
                    Some(s) => Tok::Str(s),
                    None => return (tokens, Some((start, unterminated_string()))),
                }
            }
            '\'' => {
                lex_char(&mut cur);
                Tok::Other
            }
            'b' if cur.peek(1) == Some('\'') => {
                cur.bump();
                lex_char(&mut cur);
                Tok::Other
            }
            'r' if cur.peek(1) == Some('#') => {
                cur.bump();
                cur.bump();
                let mut word = String::new();
                while let Some(c) = cur.peek(0).filter(|&c| is_word_char(c)) {
                    word.push(c);
                    cur.bump();
                }
                Tok::Word(word)
            }
            _ if is_word_char(c)
                || ((c == '-' || c == '+') && cur.peek(1).is_some_and(is_word_char)) =>
            {
                let mut word = String::new();
                word.push(c);
                cur.bump();
                let numeric = c.is_ascii_digit() || c == '-' || c == '+' || c == '.';
                while let Some(c) = cur.peek(0) {
                    let exponent_sign = numeric
                        && (c == '-' || c == '+')
                        && word.ends_with(['e', 'E'])
                        && !word.starts_with("0x");
                    if is_word_char(c) || exponent_sign {
                        word.push(c);
                        cur.bump();
                    } else {
                        break;
                    }
                }
                Tok::Word(word)
            }
            _ => {
                cur.bump();
                Tok::Other
            }
        };
        let end = Pos {
            line: cur.line,
            col: cur.col.saturating_sub(1).max(1),
        };
        tokens.push(Token { tok, start, end });
    }
    (tokens, None)
}

fn unterminated_string() -> String {
    "unterminated string: `\"` without a closing `\"`".to_owned()
}

/// Reads a `"..."` string at the cursor; `None` if it is not closed.
fn lex_string(cur: &mut Cursor) -> Option<String> {
    cur.bump();
    let mut out = String::new();
    loop {
        let c = cur.peek(0)?;
        cur.bump();
        match c {
            '"' => return Some(out),
            '\\' => {
                let e = cur.peek(0)?;
                cur.bump();
                match e {
                    'n' => out.push('\n'),
                    't' => out.push('\t'),
                    'r' => out.push('\r'),
                    '0' => out.push('\0'),
                    'u' if cur.peek(0) == Some('{') => {
                        let mut hex = String::new();
                        cur.bump();
                        while let Some(h) = cur.peek(0).filter(|&h| h != '}' && h != '"') {
                            hex.push(h);
                            cur.bump();
                        }
                        if cur.peek(0) == Some('}') {
                            cur.bump();
                        }
                        if let Some(ch) =
                            u32::from_str_radix(&hex, 16).ok().and_then(char::from_u32)
                        {
                            out.push(ch);
                        }
                    }
                    other => out.push(other),
                }
            }
            other => out.push(other),
        }
    }
}

/// If a raw string (`r"`, `r#"`, `br"`, ...) starts at the cursor: how many characters precede
/// its opening quote, and how many `#` it uses.
fn raw_string_hashes(cur: &Cursor) -> Option<(usize, usize)> {
    let mut k = 0;
    if cur.peek(0) == Some('b') {
        k += 1;
    }
    if cur.peek(k) != Some('r') {
        return None;
    }
    k += 1;
    let mut hashes = 0;
    while cur.peek(k) == Some('#') {
        hashes += 1;
        k += 1;
    }
    (cur.peek(k) == Some('"')).then_some((k, hashes))
}

/// Reads a raw string body from its opening quote; `None` if it is not closed.
fn lex_raw_string(cur: &mut Cursor, hashes: usize) -> Option<String> {
    cur.bump();
    let mut out = String::new();
    loop {
        let c = cur.peek(0)?;
        if c == '"' && (1..=hashes).all(|k| cur.peek(k) == Some('#')) {
            for _ in 0..=hashes {
                cur.bump();
            }
            return Some(out);
        }
        out.push(c);
        cur.bump();
    }
}

/// Skips a character literal such as `'a'` or `'\''`; a lone `'` is skipped alone.
fn lex_char(cur: &mut Cursor) {
    let close = match (cur.peek(1), cur.peek(2), cur.peek(3)) {
        (Some('\\'), _, _) => (3..12).find(|&k| cur.peek(k) == Some('\'')),
        (Some(_), Some('\''), _) => Some(2),
        _ => None,
    };
    for _ in 0..=close.unwrap_or(0) {
        cur.bump();
    }
}

fn closer(open: char) -> char {
    match open {
        '(' => ')',
        '[' => ']',
        _ => '}',
    }
}

fn opener(close: char) -> char {
    match close {
        ')' => '(',
        ']' => '[',
        _ => '{',
    }
}

fn is_ident(word: &str) -> bool {
    word.chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
}

/// Deepest bracket nesting the scan follows: just beyond the scene limit
/// ([`MAX_NESTING`](super::MAX_NESTING), 16), which refuses deeper text anyway. Kept small
/// because every closing `Some(...)`-like wrapper renames the entries inside it: a chain of
/// d wrappers costs O(d³) characters (at 256 a mutant of 1800 chains took 3.5 s, at 40
/// 0.38 s).
const MAX_DEPTH: usize = 20;

struct Parser {
    tokens: Vec<Token>,
    at: usize,
    /// Opening brackets of the groups being parsed.
    stack: Vec<char>,
    entries: Vec<Entry>,
    error: Option<(Pos, String)>,
    first_open_at_depth: Vec<Pos>,
}

impl Parser {
    fn peek(&self, ahead: usize) -> Option<&Tok> {
        self.tokens.get(self.at + ahead).map(|t| &t.tok)
    }

    fn report(&mut self, pos: Pos, message: String) {
        if self.error.is_none() {
            self.error = Some((pos, message));
        }
    }

    fn root(&mut self) {
        // Inner attributes: `#![enable(implicit_some)]`.
        while matches!(self.peek(0), Some(Tok::Other))
            && matches!(self.peek(1), Some(Tok::Other))
            && matches!(self.peek(2), Some(Tok::Open('[')))
        {
            self.at += 2;
            let keep = self.entries.len();
            self.value("#!", None);
            self.entries.truncate(keep);
        }
        self.value("", None);
        while let Some(t) = self.tokens.get(self.at) {
            if let Tok::Close(c) = t.tok {
                let start = t.start;
                self.report(start, stray(c));
            }
            self.at += 1;
        }
    }

    /// Parses one value at `path`; returns whether anything was consumed.
    fn value(&mut self, path: &str, key: Option<Pos>) -> bool {
        let Some(t) = self.tokens.get(self.at) else {
            return false;
        };
        let start = t.start;
        match t.tok.clone() {
            Tok::Word(w) => {
                self.at += 1;
                if is_ident(&w) && self.peek(0) == Some(&Tok::Open('(')) {
                    self.group('(', path, true);
                }
            }
            Tok::Str(_) | Tok::Other => self.at += 1,
            Tok::Open(c) => self.group(c, path, false),
            Tok::Close(_) | Tok::Colon | Tok::Comma => return false,
        }
        let end = self.tokens[self.at - 1].end;
        self.entries.push(Entry {
            path: path.to_owned(),
            key,
            start,
            end,
        });
        true
    }

    /// Parses a bracketed group opened by `open` at the cursor.
    fn group(&mut self, open: char, path: &str, named: bool) {
        let open_pos = self.tokens[self.at].start;
        if self.stack.len() >= MAX_DEPTH {
            // Far deeper than any scene: stop rather than risk the stack.
            self.report(
                open_pos,
                format!("brackets nested deeper than {MAX_DEPTH} levels"),
            );
            self.at = self.tokens.len();
            return;
        }
        self.at += 1;
        self.stack.push(open);
        if self.first_open_at_depth.len() < self.stack.len() {
            self.first_open_at_depth.push(open_pos);
        }
        let close = closer(open);
        let first_entry = self.entries.len();
        let mut positional = 0;
        let mut fields = 0;
        loop {
            let Some(t) = self.tokens.get(self.at) else {
                self.report(
                    open_pos,
                    format!("unclosed `{open}`: the file ends before its closing `{close}`"),
                );
                break;
            };
            let t_start = t.start;
            match t.tok.clone() {
                Tok::Close(c) if c == close => {
                    self.at += 1;
                    break;
                }
                Tok::Close(c) => {
                    let depth = self.stack.len() - 1;
                    if self.stack[..depth].contains(&opener(c)) {
                        self.report(
                            open_pos,
                            format!(
                                "unclosed `{open}`: expected `{close}` before the `{c}` at {}:{}",
                                t_start.line, t_start.col
                            ),
                        );
                        break;
                    }
                    self.report(t_start, stray(c));
                    self.at += 1;
                }
                Tok::Comma | Tok::Colon => self.at += 1,
                Tok::Word(w)
                    if open == '(' && is_ident(&w) && self.peek(1) == Some(&Tok::Colon) =>
                {
                    self.at += 2;
                    fields += 1;
                    let name = w.strip_prefix("r#").unwrap_or(&w);
                    self.value(&field(path, name), Some(t_start));
                }
                Tok::Str(s) if open == '{' && self.peek(1) == Some(&Tok::Colon) => {
                    self.at += 2;
                    self.value(&key(path, &s), Some(t_start));
                }
                Tok::Word(w) if open == '{' && self.peek(1) == Some(&Tok::Colon) => {
                    self.at += 2;
                    self.value(&format!("{path}[{w}]"), Some(t_start));
                }
                _ => {
                    if !self.value(&index(path, positional), None) {
                        self.at += 1;
                    }
                    positional += 1;
                }
            }
        }
        self.stack.pop();
        if named && fields == 0 && positional == 1 {
            // `Some(x)`, `Isotropic(x)`: the single element takes the wrapper's path.
            let inner = index(path, 0);
            let mut tail = self.entries.split_off(first_entry.min(self.entries.len()));
            tail.retain(|e| e.path != inner);
            for e in &mut tail {
                if let Some(rest) = e.path.strip_prefix(&inner) {
                    if rest.starts_with(['.', '[']) {
                        e.path = format!("{path}{rest}");
                    }
                }
            }
            self.entries.append(&mut tail);
        }
    }
}

fn stray(c: char) -> String {
    format!("unexpected `{c}` with no matching `{}`", opener(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SOURCE: &str = r#"// a comment with ( and "
(
    version: 1,
    name: "paren ) in a string",
    materials: {
        "foam": Porous(
            porosity: 0.7, /* block ( comment */
            permeability: Isotropic(1e-9),
        ),
        "tight": Porous(porosity: 0.5, permeability: Tensor(
            principal: (1e-9, 2e-9, 3e-9),
            axes: ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
        )),
    },
    bodies: [
        (name: "a", shape: Box(min: (0, 0, 0), max: (1, 1, 1)), material: "foam"),
        (
            name: "b",
            shape: Sphere(center: (0, 0, -1.5e-2), radius: 0.1),
            material: "tight",
            motion: Some(Keyframes(times: [0, 1, 0.5], positions: [(0, 0, 0), (1, 1, 1)])),
        ),
    ],
)
"#;

    fn at(line: usize, col: usize) -> Pos {
        Pos { line, col }
    }

    #[test]
    fn finds_nested_paths_in_a_multi_line_file() {
        let index = SourceIndex::new(SOURCE);
        assert_eq!(index.syntax_error(), None);
        assert_eq!(index.find("version"), Some(at(3, 14)));
        assert_eq!(index.find("materials[\"foam\"]"), Some(at(6, 17)));
        assert_eq!(index.find("materials[\"foam\"].porosity"), Some(at(7, 23)));
        assert_eq!(
            index.find("materials[\"foam\"].permeability"),
            Some(at(8, 27))
        );
        assert_eq!(
            index.find("materials[\"tight\"].permeability.principal[1]"),
            Some(at(11, 31))
        );
        assert_eq!(
            index.find("materials[\"tight\"].permeability.axes[2][2]"),
            Some(at(12, 49))
        );
        assert_eq!(index.find("bodies[0]"), Some(at(16, 9)));
        assert_eq!(index.find("bodies[0].shape.max"), Some(at(16, 53)));
        assert_eq!(index.find("bodies[1].material"), Some(at(20, 23)));
        assert_eq!(index.find("bodies[1].shape.center[2]"), Some(at(19, 42)));
        assert_eq!(index.find("bodies[1].motion.times[2]"), Some(at(21, 50)));
        assert_eq!(
            index.find("bodies[1].motion.positions[1]"),
            Some(at(21, 79))
        );
        assert_eq!(index.find("bodies[2]"), None);
    }

    #[test]
    fn falls_back_to_the_enclosing_value_then_the_start() {
        let index = SourceIndex::new(SOURCE);
        assert_eq!(index.locate("bodies[1].saturation"), at(17, 9));
        assert_eq!(index.locate("materials[\"foam\"].beta"), at(6, 17));
        assert_eq!(index.locate("solver.cfl"), at(2, 1));
        assert_eq!(SourceIndex::new("").locate("solver.cfl"), Pos::START);
        assert_eq!(index.locate(""), at(2, 1));
    }

    #[test]
    fn maps_positions_back_to_paths() {
        let index = SourceIndex::new(SOURCE);
        assert_eq!(index.path_at(at(7, 13)), "materials[\"foam\"].porosity");
        assert_eq!(index.path_at(at(7, 25)), "materials[\"foam\"].porosity");
        assert_eq!(index.path_at(at(9, 9)), "materials[\"foam\"]");
        assert_eq!(index.path_at(at(16, 44)), "bodies[0].shape.min[2]");
        assert_eq!(index.path_at(at(1, 5)), "");
    }

    #[test]
    fn path_helpers_split_on_segments() {
        let p = field(&key("materials", "a.b[c]"), "porosity");
        assert_eq!(p, "materials[\"a.b[c]\"].porosity");
        assert_eq!(parent(&p), Some("materials[\"a.b[c]\"]"));
        assert_eq!(parent("materials[\"a.b[c]\"]"), Some("materials"));
        assert_eq!(parent("materials"), Some(""));
        assert_eq!(parent(""), None);
        assert_eq!(last_field(&p), "porosity");
        assert_eq!(last_field("motion.times[2]"), "times[2]");
        assert_eq!(last_field("spacing"), "spacing");
    }

    #[test]
    fn reports_the_unclosed_bracket() {
        let index = SourceIndex::new("(\n  a: [(x: 1, y: (1, 2)],\n  b: 2,\n)\n");
        let (pos, msg) = index
            .syntax_error()
            .cloned()
            .unwrap_or((Pos::START, String::new()));
        assert_eq!(pos, at(2, 7));
        assert_eq!(msg, "unclosed `(`: expected `)` before the `]` at 2:23");
        let index = SourceIndex::new("(\n  a: 1,\n");
        let (pos, msg) = index
            .syntax_error()
            .cloned()
            .unwrap_or((Pos::START, String::new()));
        assert_eq!(pos, at(1, 1));
        assert!(msg.contains("the file ends"), "{msg}");
        let index = SourceIndex::new("(a: 1))");
        let (pos, msg) = index
            .syntax_error()
            .cloned()
            .unwrap_or((Pos::START, String::new()));
        assert_eq!(pos, at(1, 7));
        assert!(msg.contains("unexpected `)`"), "{msg}");
        let index = SourceIndex::new("(a: \"open)");
        assert!(index
            .syntax_error()
            .is_some_and(|(_, m)| m.contains("unterminated string")));
    }

    #[test]
    fn deep_nesting_is_cut_off_without_overflowing() {
        let deep = "[".repeat(200_000);
        let index = SourceIndex::new(&deep);
        assert!(index
            .syntax_error()
            .is_some_and(|(_, m)| m.contains("nested deeper")));
    }

    #[test]
    fn finds_duplicate_map_keys() {
        let index = SourceIndex::new("(m: {\"a\": 1, \"b\": 2,\n \"a\": 3})");
        assert_eq!(index.duplicate_key("m"), Some(("m[\"a\"]", at(2, 2))));
        assert_eq!(SourceIndex::new(SOURCE).duplicate_key("materials"), None);
    }

    #[test]
    fn skips_blanks_and_comments() {
        let src = "(a: /* c */\n  // d\n   7)";
        assert_eq!(skip_blank(src, at(1, 4)), at(3, 4));
        assert_eq!(skip_blank(src, at(3, 4)), at(3, 4));
        assert_eq!(skip_blank("(a:   ", at(1, 4)), at(1, 4));
    }

    #[test]
    fn token_text_stops_at_delimiters() {
        let src = "(a: \"abc\", b: 1.5e-3)\n";
        assert_eq!(token_text_at(src, at(1, 5)), "\"abc\"");
        assert_eq!(token_text_at(src, at(1, 15)), "1.5e-3");
        assert_eq!(token_text_at(src, at(1, 21)), ")");
        assert_eq!(token_text_at(src, at(9, 1)), "");
    }
}
