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
    /// The value as an error message shows it: a string quoted, a number as written, else its
    /// type ("a table").
    pub fn shown(&self) -> String {
        match &self.v {
            V::Str(s) => format!("'{s}'"),
            V::Int(n) => n.to_string(),
            V::Num(x) => x.to_string(),
            _ => format!("a {}", self.type_name()),
        }
    }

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
    use super::{edit_distance, nearest, parse_document, read_model_file, Entries, Item, SVal};
    use super::{ErrorKind, MAX_FILE_BYTES};
    use std::collections::{HashMap, VecDeque};
    use std::path::PathBuf;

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

    /// Every string over `alphabet` of at most `len` characters.
    fn strings(alphabet: &[char], len: usize) -> Vec<String> {
        let mut all = vec![String::new()];
        let mut last = vec![String::new()];
        for _ in 0..len {
            last = last
                .iter()
                .flat_map(|s| alphabet.iter().map(move |c| format!("{s}{c}")))
                .collect();
            all.extend(last.iter().cloned());
        }
        all
    }

    /// The strings one edit from `s`: a deletion, an insertion (up to `cap` characters), a
    /// substitution, and with `swaps` an exchange of two unequal neighbours.
    fn one_edit(s: &str, alphabet: &[char], cap: usize, swaps: bool) -> Vec<String> {
        let c: Vec<char> = s.chars().collect();
        let text = |v: Vec<char>| v.into_iter().collect::<String>();
        let mut out = Vec::new();
        for i in 0..c.len() {
            let mut v = c.clone();
            v.remove(i);
            out.push(text(v));
            for &x in alphabet.iter().filter(|&&x| x != c[i]) {
                let mut v = c.clone();
                v[i] = x;
                out.push(text(v));
            }
            if swaps && i + 1 < c.len() && c[i] != c[i + 1] {
                let mut v = c.clone();
                v.swap(i, i + 1);
                out.push(text(v));
            }
        }
        for i in (0..=c.len()).filter(|_| c.len() < cap) {
            for &x in alphabet {
                let mut v = c.clone();
                v.insert(i, x);
                out.push(text(v));
            }
        }
        out
    }

    /// The fewest edits from `from` to every string reachable within `cap` characters, by
    /// breadth-first search: the Levenshtein distance, or with `swaps` the (unrestricted)
    /// Damerau-Levenshtein distance.
    fn distances_by_search(
        from: &str,
        alphabet: &[char],
        cap: usize,
        swaps: bool,
    ) -> HashMap<String, usize> {
        let mut dist = HashMap::from([(from.to_string(), 0)]);
        let mut queue = VecDeque::from([from.to_string()]);
        while let Some(s) = queue.pop_front() {
            let d = dist[&s];
            for t in one_edit(&s, alphabet, cap, swaps) {
                if !dist.contains_key(&t) {
                    dist.insert(t.clone(), d + 1);
                    queue.push_back(t);
                }
            }
        }
        dist
    }

    /// The optimal string alignment distance lies between the Damerau-Levenshtein distance
    /// (swaps anywhere, also of edited characters) and the Levenshtein distance (no swaps);
    /// both by search over all short strings of three letters.
    #[test]
    fn edit_distance_lies_between_the_searched_distances() {
        let abc = ['a', 'b', 'c'];
        let words = strings(&abc, 3);
        for a in &words {
            let lev = distances_by_search(a, &abc, 5, false);
            let dl = distances_by_search(a, &abc, 5, true);
            for b in &words {
                let osa = edit_distance(a, b);
                assert!(dl[b] <= osa && osa <= lev[b], "{a:?} {b:?}: {osa}");
                assert_eq!(osa, edit_distance(b, a), "{a:?} {b:?}");
            }
        }
    }

    /// A swapped pair may not be edited again: "ca" -> "abc" takes three edits (two with
    /// a swap then an insertion), so the distance breaks the triangle inequality.
    #[test]
    fn edit_distance_is_the_restricted_alignment() {
        assert_eq!(edit_distance("ca", "ac"), 1);
        assert_eq!(edit_distance("ac", "abc"), 1);
        assert_eq!(edit_distance("ca", "abc"), 3);
        assert_eq!(edit_distance("abcd", "badc"), 2);
        // characters, not bytes: 'ä' and 'μ' are two bytes each
        assert_eq!(edit_distance("ä", "a"), 1);
        assert_eq!(edit_distance("μ_pos", "mu_pos"), 2);
    }

    #[test]
    fn nearest_allows_a_third_of_the_word_and_prefers_the_closest() {
        // five characters: one edit allowed; six: two
        assert_eq!(nearest("abcde", ["abcxy"]), None);
        assert_eq!(nearest("abcde", ["abcdx"]), Some("abcdx"));
        assert_eq!(nearest("abcdef", ["abcdxy"]), Some("abcdxy"));
        assert_eq!(nearest("abcdef", ["abcxyz"]), None);
        assert_eq!(nearest("abc", ["abd"]), Some("abd"));
        // both within the limit (2 and 1 edits): the closer one, wherever it stands
        assert_eq!(
            nearest("stop_tme", ["stop_t", "stop_time"]),
            Some("stop_time")
        );
        // a tie goes to the first candidate
        assert_eq!(nearest("abcd", ["abce", "abcf"]), Some("abce"));
    }

    fn doc(text: &str) -> Vec<(String, usize, SVal)> {
        parse_document(text, "m.toml").expect("valid TOML")
    }

    /// The item of an element `name` whose header is on line 1.
    fn element<'a>(entries: &'a Entries, name: &str) -> Item<'a> {
        let mut item = Item::new("m.toml", "element", 1, entries);
        item.name = name.to_string();
        item
    }

    #[test]
    fn an_unknown_key_is_named_with_the_nearest_asked_key() {
        let d = doc("\nfn_max = 20.0\npaek = 1.1\n");
        let clutch = element(&d, "clutch");
        assert_eq!(clutch.req_f64("fn_max").unwrap(), 20.0);
        // asked but absent: still a known key
        assert_eq!(clutch.opt_f64("peak").unwrap(), None);
        let e = clutch.finish(&[]).unwrap_err();
        assert_eq!(
            e.message,
            "unknown key 'paek' for this element; did you mean 'peak'?"
        );
        assert_eq!(e.kind, ErrorKind::Model);
        assert_eq!(e.file.as_deref(), Some("m.toml"));
        assert_eq!(e.line, Some(3));
        assert_eq!(e.element.as_deref(), Some("clutch"));
        assert_eq!(e.key.as_deref(), Some("paek"));
    }

    #[test]
    fn only_asked_and_allowed_keys_are_known() {
        let d = doc("fn_max = 20.0\npaek = 1.1\n");
        let clutch = element(&d, "clutch");
        clutch.req_f64("fn_max").unwrap();
        // 'peak' never asked for: no suggestion
        let e = clutch.finish(&[]).unwrap_err();
        assert_eq!(e.message, "unknown key 'paek' for this element");
        let e = clutch.finish(&["peak"]).unwrap_err();
        assert!(e.message.ends_with("did you mean 'peak'?"), "{e}");
        assert!(clutch.finish(&["paek"]).is_ok());
        // a section has no element name: the table is named instead
        let d = doc("stop_tme = 1.0\n");
        let sim = Item::new("m.toml", "simulation", 1, &d);
        assert_eq!(sim.opt_f64("stop_time").unwrap(), None);
        let e = sim.finish(&[]).unwrap_err();
        assert_eq!(
            e.message,
            "unknown key 'stop_tme' for [simulation]; did you mean 'stop_time'?"
        );
        assert_eq!(e.element, None);
    }

    #[test]
    fn a_sub_item_names_its_keys_with_the_prefix() {
        let d = doc("tube = { stiffness = 1.0, dampnig = 2.0 }\n");
        let shaft = element(&d, "shaft");
        let tube = shaft.sub("tube").unwrap().expect("present");
        assert_eq!(tube.req_f64("stiffness").unwrap(), 1.0);
        assert_eq!(tube.opt_f64("damping").unwrap(), None);
        let e = tube.finish(&[]).unwrap_err();
        assert_eq!(
            e.message,
            "unknown key 'dampnig' for this tube; did you mean 'tube.damping'?"
        );
        assert_eq!(e.key.as_deref(), Some("tube.dampnig"));
        assert_eq!(e.element.as_deref(), Some("shaft"));
        // the parent asked for the table itself
        assert!(shaft.finish(&[]).is_ok());
        let d = doc("tube = 1.0\n");
        let e = element(&d, "shaft").sub("tube").err().expect("not a table");
        assert_eq!(e.message, "expected a table { ... }, found float");
    }

    #[test]
    fn a_missing_key_names_a_near_unread_key_at_the_header() {
        let d = doc("\n\nd_rot = 1.0\n");
        let mount = element(&d, "mount");
        let e = mount.req_f64("c_rot").unwrap_err();
        assert_eq!(
            e.message,
            "missing required parameter 'c_rot' (a number) (line 3 has 'd_rot': a \
             misspelling of 'c_rot'?)"
        );
        assert_eq!(e.line, Some(1));
        assert_eq!(e.key.as_deref(), Some("c_rot"));
        // once read, d_rot is a key of its own and no misspelling
        let mount = element(&d, "mount");
        assert_eq!(mount.opt_f64("d_rot").unwrap(), Some(1.0));
        let e = mount.req_f64("c_rot").unwrap_err();
        assert_eq!(e.message, "missing required parameter 'c_rot' (a number)");
    }

    #[test]
    fn a_duplicate_key_is_named_at_its_second_line() {
        for (text, key, line) in [
            ("a = 1\nb = 2\na = 3\n", "a", 3),
            ("\"x y\" = 1\n\"x y\" = 2\n", "x y", 2),
            ("[t]\nkey = 1\n\nkey = 2\n", "key", 4),
        ] {
            let e = parse_document(text, "m.toml").unwrap_err();
            assert_eq!(e.kind, ErrorKind::Parse, "{e}");
            assert!(e.message.contains("duplicate key"), "{e}");
            assert_eq!(e.file.as_deref(), Some("m.toml"), "{e}");
            assert_eq!(e.line, Some(line), "{text:?}: {e}");
            assert_eq!(e.key.as_deref(), Some(key), "{text:?}: {e}");
        }
    }

    #[test]
    fn numbers_must_be_finite() {
        let d = doc(
            "ratios = [4.17,\n  inf, 1.0]\nneg = [-inf]\nnan_entry = [1.0, nan]\n\
             ints = [1, 2.5]\nwords = [1.0, \"x\"]\nscalar = nan\n",
        );
        let gear = element(&d, "gear");
        assert_eq!(gear.opt_f64_list("ints").unwrap(), Some(vec![1.0, 2.5]));
        assert_eq!(gear.opt_f64_list("absent").unwrap(), None);
        for (key, line, message) in [
            ("ratios", 1, "entry 2 must be a finite number, found inf"),
            ("neg", 3, "entry 1 must be a finite number, found -inf"),
            ("nan_entry", 4, "entry 2 must be a finite number, found NaN"),
            ("words", 6, "expected an array of numbers, found string"),
        ] {
            let e = gear.opt_f64_list(key).unwrap_err();
            assert_eq!(e.message, message);
            assert_eq!(e.key.as_deref(), Some(key));
            assert_eq!(e.line, Some(line), "{key}: {e}");
        }
        let e = gear.opt_f64("scalar").unwrap_err();
        assert_eq!(e.message, "expected a finite number, found NaN");
    }

    /// A fresh folder of this test run for files of the test `tag`.
    fn scratch(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("drivefeel-spec-{}-{tag}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn read_model_file_takes_regular_utf8_files_up_to_the_limit() {
        let dir = scratch("read");
        let at_limit = dir.join("at_limit.toml");
        std::fs::write(&at_limit, vec![b'#'; MAX_FILE_BYTES as usize]).unwrap();
        assert_eq!(
            read_model_file(&at_limit).unwrap().len() as u64,
            MAX_FILE_BYTES
        );
        let above = dir.join("above.toml");
        std::fs::write(&above, vec![b'#'; MAX_FILE_BYTES as usize + 1]).unwrap();
        assert_eq!(
            read_model_file(&above).unwrap_err(),
            "larger than 16 MiB: not a model file"
        );
        let latin1 = dir.join("latin1.toml");
        std::fs::write(&latin1, b"name = \"M\xfcller\"\n").unwrap();
        assert_eq!(read_model_file(&latin1).unwrap_err(), "not UTF-8 text");
        assert_eq!(read_model_file(&dir).unwrap_err(), "not a regular file");
        assert!(read_model_file(&dir.join("absent.toml")).is_err());
        #[cfg(unix)]
        {
            let link = dir.join("link.toml");
            std::os::unix::fs::symlink(&at_limit, &link).unwrap();
            assert_eq!(read_model_file(&link).unwrap().len() as u64, MAX_FILE_BYTES);
            assert_eq!(
                read_model_file(std::path::Path::new("/dev/zero")).unwrap_err(),
                "not a regular file"
            );
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
