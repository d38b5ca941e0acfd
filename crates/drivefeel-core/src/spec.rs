//! The model file as an owned tree with a line number on every key and value, and typed
//! accessors that turn every mistake into an error naming file, line, element and key.

use crate::error::{Error, ErrorKind, Result};
use crate::table::Table1D;
use std::cell::RefCell;
use toml::de::{DeTable, DeValue};

#[derive(Debug, Clone)]
pub enum V {
    Num(f64),
    Int(i64),
    Str(String),
    Bool(bool),
    Arr(Vec<SVal>),
    Table(Vec<(String, usize, SVal)>),
    Other(&'static str),
}

/// The entries of a table: key, line of the key, value.
pub type Entries = [(String, usize, SVal)];

#[derive(Debug, Clone)]
pub struct SVal {
    pub line: usize,
    pub v: V,
}

impl SVal {
    pub fn type_name(&self) -> &'static str {
        match &self.v {
            V::Num(_) => "float",
            V::Int(_) => "integer",
            V::Str(_) => "string",
            V::Bool(_) => "boolean",
            V::Arr(_) => "array",
            V::Table(_) => "table",
            V::Other(s) => s,
        }
    }
    pub fn as_f64(&self) -> Option<f64> {
        match self.v {
            V::Num(x) => Some(x),
            V::Int(i) => Some(i as f64),
            _ => None,
        }
    }
}

/// Line starts of the source text, to turn byte offsets into 1-based line numbers.
struct Lines(Vec<usize>);

impl Lines {
    fn new(text: &str) -> Self {
        let mut v = vec![0];
        v.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Lines(v)
    }
    fn line(&self, byte: usize) -> usize {
        self.0.partition_point(|&s| s <= byte)
    }
}

fn parse_float(s: &str) -> Option<f64> {
    let s = s.replace('_', "");
    match s.as_str() {
        "inf" | "+inf" => Some(f64::INFINITY),
        "-inf" => Some(f64::NEG_INFINITY),
        "nan" | "+nan" | "-nan" => Some(f64::NAN),
        _ => s.parse().ok(),
    }
}

fn convert(v: &DeValue<'_>, line: usize, lines: &Lines) -> SVal {
    let v = match v {
        DeValue::String(s) => V::Str(s.to_string()),
        DeValue::Integer(i) => match i64::from_str_radix(&i.as_str().replace('_', ""), i.radix()) {
            Ok(x) => V::Int(x),
            Err(_) => V::Other("out-of-range integer"),
        },
        DeValue::Float(f) => match parse_float(f.as_str()) {
            Some(x) => V::Num(x),
            None => V::Other("unreadable float"),
        },
        DeValue::Boolean(b) => V::Bool(*b),
        DeValue::Datetime(_) => V::Other("datetime"),
        DeValue::Array(a) => V::Arr(
            a.iter()
                .map(|x| convert(x.get_ref(), lines.line(x.span().start), lines))
                .collect(),
        ),
        DeValue::Table(t) => V::Table(convert_table(t, lines)),
    };
    SVal { line, v }
}

fn convert_table(t: &DeTable<'_>, lines: &Lines) -> Vec<(String, usize, SVal)> {
    t.iter()
        .map(|(k, v)| {
            let kl = lines.line(k.span().start);
            let vl = lines.line(v.span().start);
            (k.get_ref().to_string(), kl, convert(v.get_ref(), vl, lines))
        })
        .collect()
}

/// The largest model file read (bytes): a model with thousands of elements is well under 1 MiB.
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Read a model file as text: a regular file (a link to one is fine) of at most
/// [`MAX_FILE_BYTES`], in UTF-8. The error says why in words, for the caller to place.
pub fn read_model_file(path: &std::path::Path) -> std::result::Result<String, String> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err("not a regular file".to_string());
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(format!(
            "larger than {} MiB: not a model file",
            MAX_FILE_BYTES >> 20
        ));
    }
    String::from_utf8(bytes).map_err(|_| "not UTF-8 text".to_string())
}

/// Parse TOML text into an owned tree; a syntax error names the file and line.
pub fn parse_document(text: &str, file: &str) -> Result<Vec<(String, usize, SVal)>> {
    let lines = Lines::new(text);
    match DeTable::parse(text) {
        Ok(doc) => Ok(convert_table(doc.get_ref(), &lines)),
        Err(e) => {
            let msg = format!("malformed TOML: {}", e.message().trim());
            let mut err = Error::new(ErrorKind::Parse, msg).with_file(file);
            if let Some(span) = e.span() {
                err = err.with_line(lines.line(span.start));
                // toml says "duplicate key" with its span on the second one: name that key
                if let (true, Some(k)) = (err.message.ends_with("duplicate key"), text.get(span)) {
                    err = err.with_key(k.trim().trim_matches(['"', '\'']));
                }
            }
            Err(err)
        }
    }
}

/// A value passed as either a number or the name of a signal.
#[derive(Debug, Clone)]
pub enum NumOrSignal {
    Num(f64),
    Signal(String, usize),
}

/// One table of the file (`[simulation]`, one `[[element]]` …) with checked, typed access.
/// Keys that are read are remembered; [`Item::finish`] rejects the rest as unknown.
pub struct Item<'a> {
    pub file: &'a str,
    pub line: usize,
    /// Element or signal name for error messages ("" for sections).
    pub name: String,
    pub section: &'a str,
    entries: &'a [(String, usize, SVal)],
    /// Every key an accessor asked for, present or not: an entry is read when its key is here,
    /// and the rest are the names that a misspelt key is matched against.
    asked: RefCell<Vec<String>>,
    /// `"tube."` for a sub-item ([`Item::sub`]): error messages name the key `tube.c`.
    prefix: String,
}

impl<'a> Item<'a> {
    pub fn new(
        file: &'a str,
        section: &'a str,
        line: usize,
        entries: &'a [(String, usize, SVal)],
    ) -> Self {
        Item {
            file,
            line,
            name: String::new(),
            section,
            entries,
            asked: RefCell::new(Vec::new()),
            prefix: String::new(),
        }
    }

    /// The key as error messages name it (with the prefix of a sub-item).
    fn key_name(&self, key: &str) -> String {
        format!("{}{key}", self.prefix)
    }

    /// A nested table `key = { ... }` (or `[element.key]`) as an item of its own: same file and
    /// element, lines kept, keys reported as `key.sub`, unknown keys rejected by its own
    /// [`Item::finish`]. `Ok(None)` when absent; an error when `key` is not a table.
    pub fn sub(&self, key: &'a str) -> Result<Option<Item<'a>>> {
        let Some((k, line, v)) = self.lookup(key) else {
            return Ok(None);
        };
        let V::Table(t) = &v.v else {
            return Err(self.wrong_type(key, "a table { ... }", v));
        };
        Ok(Some(Item {
            file: self.file,
            line: *line,
            name: self.name.clone(),
            section: k.as_str(),
            entries: t,
            asked: RefCell::new(Vec::new()),
            prefix: format!("{}{key}.", self.prefix),
        }))
    }

    /// The entries of this table (for a template that passes a slot's keys on to an element).
    pub fn entries(&self) -> &'a Entries {
        self.entries
    }

    /// The raw entry `key = value` (marked as read), for a caller that passes it on unparsed.
    pub fn raw(&self, key: &str) -> Option<&'a (String, usize, SVal)> {
        self.lookup(key)
    }

    fn lookup(&self, key: &str) -> Option<&'a (String, usize, SVal)> {
        let mut asked = self.asked.borrow_mut();
        if !asked.iter().any(|k| k == key) {
            asked.push(key.to_string());
        }
        self.entries.iter().find(|(k, _, _)| k == key)
    }

    /// The error for a required key that is absent, at the table's header. A key of the table
    /// that no accessor has asked for yet and that is near `key` is named as a possible
    /// misspelling: possible only, since it may be a valid key read later (`d_rot` beside a
    /// missing `c_rot`), which [`Item::finish`] would accept.
    pub fn missing(&self, key: &str, what: &str) -> Error {
        let asked = self.asked.borrow();
        let unread = self
            .entries
            .iter()
            .filter(|(k, _, _)| !asked.iter().any(|a| a == k));
        let typo = nearest(key, unread.clone().map(|(k, _, _)| k.as_str()))
            .and_then(|n| unread.clone().find(|(k, _, _)| k == n));
        let mut msg = format!("missing required {what}");
        if let Some((k, line, _)) = typo {
            let p = &self.prefix;
            msg.push_str(&format!(
                " (line {line} has '{p}{k}': a misspelling of '{p}{key}'?)"
            ));
        }
        let mut e = Error::model(msg).with_file(self.file).with_line(self.line);
        if !self.name.is_empty() {
            e = e.with_element(&self.name);
        }
        e.with_key(&self.key_name(key))
    }

    /// An error at this item (its header line), or at `key` if given and present.
    pub fn err(&self, key: Option<&str>, msg: impl Into<String>) -> Error {
        let line = key
            .and_then(|k| self.entries.iter().find(|(kk, _, _)| kk == k))
            .map(|(_, l, _)| *l)
            .unwrap_or(self.line);
        let mut e = Error::model(msg).with_file(self.file).with_line(line);
        if !self.name.is_empty() {
            e = e.with_element(&self.name);
        }
        if let Some(k) = key {
            e = e.with_key(&self.key_name(k));
        }
        e
    }

    fn wrong_type(&self, key: &str, want: &str, got: &SVal) -> Error {
        self.err(
            Some(key),
            format!("expected {want}, found {}", got.type_name()),
        )
    }

    pub fn has(&self, key: &str) -> bool {
        self.entries.iter().any(|(k, _, _)| k == key)
    }

    pub fn opt_f64(&self, key: &str) -> Result<Option<f64>> {
        match self.lookup(key) {
            None => Ok(None),
            Some((_, _, v)) => match v.as_f64() {
                Some(x) if x.is_finite() => Ok(Some(x)),
                Some(x) => Err(self.err(Some(key), format!("expected a finite number, found {x}"))),
                None => Err(self.wrong_type(key, "a number", v)),
            },
        }
    }

    pub fn f64_or(&self, key: &str, default: f64) -> Result<f64> {
        Ok(self.opt_f64(key)?.unwrap_or(default))
    }

    pub fn req_f64(&self, key: &str) -> Result<f64> {
        self.opt_f64(key)?
            .ok_or_else(|| self.missing(key, &format!("parameter '{key}' (a number)")))
    }

    /// A required number that must be strictly positive (inertias, masses, durations …).
    pub fn positive(&self, key: &str) -> Result<f64> {
        let x = self.req_f64(key)?;
        if x <= 0.0 {
            return Err(self.err(Some(key), format!("must be > 0, found {x}")));
        }
        Ok(x)
    }

    pub fn non_negative_or(&self, key: &str, default: f64) -> Result<f64> {
        let x = self.f64_or(key, default)?;
        if x < 0.0 {
            return Err(self.err(Some(key), format!("must be >= 0, found {x}")));
        }
        Ok(x)
    }

    pub fn positive_or(&self, key: &str, default: f64) -> Result<f64> {
        let x = self.f64_or(key, default)?;
        if x <= 0.0 {
            return Err(self.err(Some(key), format!("must be > 0, found {x}")));
        }
        Ok(x)
    }

    pub fn opt_bool(&self, key: &str) -> Result<Option<bool>> {
        match self.lookup(key) {
            None => Ok(None),
            Some((_, _, SVal { v: V::Bool(b), .. })) => Ok(Some(*b)),
            Some((_, _, v)) => Err(self.wrong_type(key, "true or false", v)),
        }
    }

    pub fn opt_str(&self, key: &str) -> Result<Option<String>> {
        match self.lookup(key) {
            None => Ok(None),
            Some((_, _, SVal { v: V::Str(s), .. })) => Ok(Some(s.clone())),
            Some((_, _, v)) => Err(self.wrong_type(key, "a string", v)),
        }
    }

    pub fn req_str(&self, key: &str) -> Result<String> {
        self.opt_str(key)?
            .ok_or_else(|| self.missing(key, &format!("key '{key}' (a string)")))
    }

    pub fn opt_str_list(&self, key: &str) -> Result<Option<Vec<String>>> {
        match self.lookup(key) {
            None => Ok(None),
            Some((_, _, SVal { v: V::Arr(a), .. })) => a
                .iter()
                .map(|x| match &x.v {
                    V::Str(s) => Ok(s.clone()),
                    _ => Err(self.wrong_type(key, "an array of strings", x)),
                })
                .collect::<Result<Vec<_>>>()
                .map(Some),
            Some((_, _, v)) => Err(self.wrong_type(key, "an array of strings", v)),
        }
    }

    pub fn opt_f64_list(&self, key: &str) -> Result<Option<Vec<f64>>> {
        match self.lookup(key) {
            None => Ok(None),
            Some((_, _, SVal { v: V::Arr(a), .. })) => a
                .iter()
                .enumerate()
                .map(|(i, x)| match x.as_f64() {
                    Some(v) if v.is_finite() => Ok(v),
                    Some(v) => Err(self.err(
                        Some(key),
                        format!("entry {} must be a finite number, found {v}", i + 1),
                    )),
                    None => Err(self.wrong_type(key, "an array of numbers", x)),
                })
                .collect::<Result<Vec<_>>>()
                .map(Some),
            Some((_, _, v)) => Err(self.wrong_type(key, "an array of numbers", v)),
        }
    }

    /// A table given as rows of numbers, `[[x, y], …]`; `ncols` entries per row, first column
    /// strictly increasing.
    pub fn opt_rows(&self, key: &str, ncols: usize) -> Result<Option<Vec<Vec<f64>>>> {
        let Some(out) = self.opt_raw_rows(key, ncols)? else {
            return Ok(None);
        };
        crate::table::validate_rows(&out, ncols).map_err(|m| self.err(Some(key), m))?;
        Ok(Some(out))
    }

    /// Rows of `ncols` finite numbers, with no condition on the first column.
    pub fn opt_raw_rows(&self, key: &str, ncols: usize) -> Result<Option<Vec<Vec<f64>>>> {
        let Some((_, _, v)) = self.lookup(key) else {
            return Ok(None);
        };
        let V::Arr(rows) = &v.v else {
            return Err(self.wrong_type(key, "an array of rows [[x, y], ...]", v));
        };
        let mut out = Vec::with_capacity(rows.len());
        for r in rows {
            let V::Arr(cells) = &r.v else {
                return Err(self.wrong_type(key, "an array of rows [[x, y], ...]", r));
            };
            let row: Option<Vec<f64>> = cells.iter().map(|c| c.as_f64()).collect();
            out.push(row.ok_or_else(|| self.err(Some(key), "table rows must hold numbers only"))?);
        }
        if out.is_empty() {
            return Err(self.err(Some(key), "table has no rows"));
        }
        for (i, r) in out.iter().enumerate() {
            if r.len() != ncols || r.iter().any(|x| !x.is_finite()) {
                return Err(self.err(
                    Some(key),
                    format!("row {} must hold {ncols} finite numbers", i + 1),
                ));
            }
        }
        Ok(Some(out))
    }

    pub fn opt_num_or_signal(&self, key: &str) -> Result<Option<NumOrSignal>> {
        match self.lookup(key) {
            None => Ok(None),
            Some((_, l, v)) => match &v.v {
                V::Str(s) => Ok(Some(NumOrSignal::Signal(s.clone(), *l))),
                _ => match v.as_f64() {
                    Some(x) if x.is_finite() => Ok(Some(NumOrSignal::Num(x))),
                    _ => Err(self.wrong_type(key, "a number or the name of a signal", v)),
                },
            },
        }
    }

    pub fn req_num_or_signal(&self, key: &str) -> Result<NumOrSignal> {
        self.opt_num_or_signal(key)?
            .ok_or_else(|| self.missing(key, &format!("input '{key}' (a number or a signal name)")))
    }

    /// Reject keys that no accessor asked for: a misspelt parameter must not be ignored.
    pub fn finish(&self, also_allowed: &[&str]) -> Result<()> {
        let asked = self.asked.borrow();
        for (k, _, _) in self.entries {
            if !asked.iter().any(|a| a == k) && !also_allowed.contains(&k.as_str()) {
                let what = if self.name.is_empty() {
                    format!("[{}]", self.section)
                } else {
                    format!("this {}", self.section)
                };
                let known = asked
                    .iter()
                    .map(String::as_str)
                    .chain(also_allowed.iter().copied());
                let hint = match nearest(k, known) {
                    Some(n) => format!("; did you mean '{}{n}'?", self.prefix),
                    None => String::new(),
                };
                return Err(self.err(Some(k), format!("unknown key '{k}' for {what}{hint}")));
            }
        }
        Ok(())
    }
}

/// Edit distance between two keys, by characters: insertions, deletions, substitutions and
/// swaps of two neighbours each count one (the optimal string alignment distance, so that
/// `paek` is one edit from `peak`).
pub fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    // d[i][j]: distance between the first i chars of a and the first j of b
    let mut d = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    d[0] = (0..=b.len()).collect();
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut best = (d[i - 1][j] + 1)
                .min(d[i][j - 1] + 1)
                .min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                best = best.min(d[i - 2][j - 2] + 1);
            }
            d[i][j] = best;
        }
    }
    d[a.len()][b.len()]
}

/// The candidate closest to `word` if it is near enough to be a likely misspelling: at most a
/// third of the word's characters (and at least one) edited. Words under three characters get
/// no suggestion (`c` and `d` are one edit apart and unrelated).
pub fn nearest<'c>(word: &str, candidates: impl IntoIterator<Item = &'c str>) -> Option<&'c str> {
    let n = word.chars().count();
    if n < 3 {
        return None;
    }
    let limit = (n / 3).max(1);
    candidates
        .into_iter()
        .map(|c| (edit_distance(word, c), c))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

pub fn table_entries(v: &SVal) -> Option<&Entries> {
    match &v.v {
        V::Table(t) => Some(t),
        _ => None,
    }
}

/// A `[key]` table of the document as an item (`None` when absent; an error when not a table).
pub fn section<'a>(doc: &'a Entries, key: &'a str, file: &'a str) -> Result<Option<Item<'a>>> {
    let Some((_, line, v)) = doc.iter().find(|(k, _, _)| k == key) else {
        return Ok(None);
    };
    let t = table_entries(v).ok_or_else(|| {
        Error::model(format!("'{key}' must be a table: write [{key}]"))
            .with_file(file)
            .with_line(*line)
    })?;
    Ok(Some(Item::new(file, key, *line, t)))
}

/// A table of rows `[slip speed, value]` under `key` (speeds from >= 0, values >= 0), or the
/// constant `default`.
pub fn speed_table(item: &Item, key: &str, what: &str, default: f64) -> Result<Table1D> {
    let Some(rows) = item.opt_rows(key, 2)? else {
        return Ok(Table1D::constant(default));
    };
    if rows[0][0] < 0.0 {
        return Err(item.err(Some(key), format!("speeds in {key} must be >= 0")));
    }
    if rows.iter().any(|r| r[1] < 0.0) {
        return Err(item.err(Some(key), format!("{what} must be >= 0")));
    }
    Table1D::new(&rows).map_err(|m| item.err(Some(key), m))
}

#[cfg(test)]
mod tests {
    use super::{edit_distance, nearest};

    #[test]
    fn edit_distance_counts_swaps_as_one() {
        assert_eq!(edit_distance("peak", "peak"), 0);
        assert_eq!(edit_distance("paek", "peak"), 1);
        assert_eq!(edit_distance("stop_tme", "stop_time"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }

    #[test]
    fn nearest_suggests_only_close_names() {
        let known = ["peak", "fn_max", "mu_pos", "stop_time"];
        assert_eq!(nearest("paek", known), Some("peak"));
        assert_eq!(nearest("stop_tme", known), Some("stop_time"));
        assert_eq!(nearest("zzzzzz", known), None);
        // two letters: nothing is suggested (c and d are one edit apart)
        assert_eq!(nearest("c", ["d"]), None);
    }
}
