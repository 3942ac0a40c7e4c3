//! Reading a SWE-SPHysics case file value by value, the way the generator's Fortran
//! list-directed `read(*,*)` does: one value per line (the first field; the rest of the
//! line is the comment), blank lines skipped.

use super::ImportError;
use std::path::{Path, PathBuf};

/// One value read from the file: its line number and its text.
#[derive(Clone, Debug)]
pub struct Value {
    /// Line number (1-based).
    pub line: usize,
    /// The value as written.
    pub text: String,
}

/// A cursor over the values of a case (or side) file.
pub struct LineReader {
    file: PathBuf,
    /// `(line number, first field)` of every non-blank line.
    values: Vec<Value>,
    next: usize,
    /// Line number of the last line of the file (for "ends after line N").
    last_line: usize,
}

/// The first field of a line as Fortran's list-directed read sees it: up to the first blank
/// or comma (a `/` would end the read; it is kept in the value so it fails to parse).
fn first_field(line: &str) -> Option<&str> {
    let t = line.trim_start();
    let end = t
        .find(|c: char| c.is_whitespace() || c == ',')
        .unwrap_or(t.len());
    let f = &t[..end];
    (!f.is_empty()).then_some(f)
}

impl LineReader {
    /// A reader over `text`; `file` only names the file in messages.
    pub fn new(file: &Path, text: &str) -> LineReader {
        let mut values = Vec::new();
        let mut last_line = 0;
        for (k, line) in text.lines().enumerate() {
            last_line = k + 1;
            if let Some(f) = first_field(line) {
                values.push(Value {
                    line: k + 1,
                    text: f.to_string(),
                });
            }
        }
        LineReader {
            file: file.to_path_buf(),
            values,
            next: 0,
            last_line,
        }
    }

    /// The file being read.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// True when every value has been read.
    pub fn at_end(&self) -> bool {
        self.next >= self.values.len()
    }

    /// The next value, or the "file ends" error naming what was expected.
    pub fn value(&mut self, what: &str) -> Result<Value, ImportError> {
        match self.values.get(self.next) {
            Some(v) => {
                self.next += 1;
                Ok(v.clone())
            }
            None => Err(ImportError::Truncated {
                file: self.file.clone(),
                last_line: self.last_line,
                expected: what.to_string(),
            }),
        }
    }

    /// The error for a value that does not parse.
    pub fn bad(&self, v: &Value, what: &str, valid: &str) -> ImportError {
        ImportError::Line {
            file: self.file.clone(),
            line: v.line,
            value: v.text.clone(),
            expected: format!("{what}: {valid}"),
        }
    }

    /// A real number (Fortran forms: `10.`, `.5`, `1.E-3`, `1.0D0`).
    pub fn real(&mut self, what: &str) -> Result<(f64, Value), ImportError> {
        let v = self.value(what)?;
        match parse_real(&v.text) {
            Some(x) => Ok((x, v)),
            None => Err(self.bad(&v, what, "expected a real number (e.g. 0.5, 10., 1.E-3)")),
        }
    }

    /// A real number that must satisfy `ok`, else the error says `valid`.
    pub fn real_where(
        &mut self,
        what: &str,
        ok: impl Fn(f64) -> bool,
        valid: &str,
    ) -> Result<(f64, Value), ImportError> {
        let (x, v) = self.real(what)?;
        if ok(x) {
            Ok((x, v))
        } else {
            Err(self.bad(&v, what, valid))
        }
    }

    /// An integer.
    pub fn int(&mut self, what: &str) -> Result<(i64, Value), ImportError> {
        let v = self.value(what)?;
        match parse_int(&v.text) {
            Some(n) => Ok((n, v)),
            None => Err(self.bad(&v, what, "expected an integer")),
        }
    }

    /// An integer out of `allowed`; `valid` lists what each means.
    pub fn choice(
        &mut self,
        what: &str,
        allowed: &[i64],
        valid: &str,
    ) -> Result<(i64, Value), ImportError> {
        let v = self.value(what)?;
        match parse_int(&v.text) {
            Some(n) if allowed.contains(&n) => Ok((n, v)),
            _ => Err(self.bad(&v, what, &format!("expected {valid}"))),
        }
    }

    /// A yes/no flag written as 1 (yes) or 0 (no).
    pub fn yes_no(&mut self, what: &str) -> Result<(bool, Value), ImportError> {
        let (n, v) = self.choice(what, &[0, 1], "1 (yes) or 0 (no)")?;
        Ok((n == 1, v))
    }

    /// An undelimited word (a file name).
    pub fn word(&mut self, what: &str) -> Result<Value, ImportError> {
        self.value(what)
    }

    /// Lines that still hold values (for the "not read" note).
    pub fn rest(&self) -> &[Value] {
        &self.values[self.next.min(self.values.len())..]
    }
}

/// A Fortran real: optional sign, digits with an optional point, optional exponent with
/// `E`/`D` (either case). `inf`/`nan` are not numbers here.
pub fn parse_real(s: &str) -> Option<f64> {
    let b = s.as_bytes();
    let mut i = 0;
    if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
        i += 1;
    }
    let digits_start = i;
    let mut digits = 0;
    while i < b.len() && b[i].is_ascii_digit() {
        i += 1;
        digits += 1;
    }
    if i < b.len() && b[i] == b'.' {
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
            digits += 1;
        }
    }
    if digits == 0 || i == digits_start {
        return None;
    }
    let mant_end = i;
    let mut exp = String::new();
    if i < b.len() && matches!(b[i], b'e' | b'E' | b'd' | b'D') {
        i += 1;
        let e0 = i;
        if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
            i += 1;
        }
        let d0 = i;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        if i == d0 {
            return None;
        }
        exp = format!("e{}", &s[e0..i]);
    }
    if i != b.len() {
        return None;
    }
    let x: f64 = format!("{}{exp}", &s[..mant_end]).parse().ok()?;
    x.is_finite().then_some(x)
}

/// A Fortran integer: optional sign and digits only.
pub fn parse_int(s: &str) -> Option<i64> {
    let t = s.strip_prefix('+').unwrap_or(s);
    let digits = t.strip_prefix('-').unwrap_or(t);
    if digits.is_empty() || !digits.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    t.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fortran_reals() {
        assert_eq!(parse_real("10."), Some(10.0));
        assert_eq!(parse_real(".13535"), Some(0.13535));
        assert_eq!(parse_real("1.E-3"), Some(1e-3));
        assert_eq!(parse_real("1.0D2"), Some(100.0));
        assert_eq!(parse_real("+.25"), Some(0.25));
        assert_eq!(parse_real("-700.357"), Some(-700.357));
        assert_eq!(parse_real("2"), Some(2.0));
        for bad in ["2.416.667", "+", ".", "inf", "nan", "1e", "1.0x", "E5", ""] {
            assert_eq!(parse_real(bad), None, "{bad}");
        }
    }

    #[test]
    fn fortran_integers() {
        assert_eq!(parse_int("1"), Some(1));
        assert_eq!(parse_int("-3"), Some(-3));
        assert_eq!(parse_int("+2"), Some(2));
        for bad in ["1.", "1.0", "x", "", "-"] {
            assert_eq!(parse_int(bad), None, "{bad}");
        }
    }

    #[test]
    fn first_field_of_each_line_blank_lines_skipped() {
        let mut r = LineReader::new(
            Path::new("c.txt"),
            "0   new run\n\n  1.5\tcomment 7\n0.\ty (m)0.7975\n",
        );
        assert_eq!(r.int("a").unwrap().0, 0);
        let (x, v) = r.real("b").unwrap();
        assert_eq!((x, v.line), (1.5, 3));
        assert_eq!(r.real("c").unwrap().0, 0.0);
        match r.real("d") {
            Err(ImportError::Truncated { last_line, .. }) => assert_eq!(last_line, 4),
            other => panic!("{other:?}"),
        }
    }
}
