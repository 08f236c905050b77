//! Tokens of SymPy syntax: the lexer, and the binary operators with their precedence.

use super::error::ParseError;
use crate::expr::CmpOp;
use crate::num::{Num, Rational};

/// A binary operator.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(super) enum Bin {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Cmp(CmpOp),
}

impl Bin {
    /// Binding strength (higher binds tighter).
    pub(super) fn prec(self) -> u8 {
        match self {
            Bin::Cmp(_) => 1,
            Bin::Add | Bin::Sub => 2,
            Bin::Mul | Bin::Div => 3,
            Bin::Pow => 5,
        }
    }
}

/// Binding strength of unary `+`/`-`: above `*`, below `**`.
pub(super) const UNARY_PREC: u8 = 4;

/// A token.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Tok {
    Num(Num),
    Ident(String),
    Str(String),
    Op(Bin),
    /// `+` or `-` (binary or unary by position).
    Plus,
    Minus,
    LParen,
    RParen,
    Comma,
    End,
}

/// The tokens of a text, one at a time.
pub(super) struct Lexer<'t> {
    text: &'t str,
    pos: usize,
}

impl<'t> Lexer<'t> {
    /// A lexer at the start of `text`.
    pub(super) fn new(text: &'t str) -> Lexer<'t> {
        Lexer { text, pos: 0 }
    }

    fn err(&self, at: usize, msg: impl Into<String>) -> ParseError {
        ParseError::new(self.text, at, msg)
    }

    fn peek(&self) -> Option<char> {
        self.text[self.pos..].chars().next()
    }

    fn peek2(&self) -> Option<char> {
        let mut it = self.text[self.pos..].chars();
        it.next();
        it.next()
    }

    /// The next token and its start offset.
    pub(super) fn next(&mut self) -> Result<(Tok, usize), ParseError> {
        while let Some(c) = self.peek() {
            if c.is_whitespace() {
                self.pos += c.len_utf8();
            } else {
                break;
            }
        }
        let start = self.pos;
        let Some(c) = self.peek() else { return Ok((Tok::End, start)) };
        if c.is_ascii_digit() || (c == '.' && self.peek2().is_some_and(|d| d.is_ascii_digit())) {
            return self.number().map(|t| (t, start));
        }
        if c.is_alphabetic() || c == '_' {
            let len: usize = self.text[start..]
                .chars()
                .take_while(|&ch| ch.is_alphanumeric() || ch == '_')
                .map(char::len_utf8)
                .sum();
            self.pos += len;
            let name = &self.text[start..self.pos];
            if self.peek().is_some_and(|q| q == '\'' || q == '"') {
                return Err(self.err(start, format!("string prefix '{name}' is not supported")));
            }
            return Ok((Tok::Ident(name.to_string()), start));
        }
        if c == '\'' || c == '"' {
            return self.string(c).map(|s| (Tok::Str(s), start));
        }
        let two = |a: char, b: char| c == a && self.peek2() == Some(b);
        let (tok, len) = if two('*', '*') {
            (Tok::Op(Bin::Pow), 2)
        } else if two('<', '=') {
            (Tok::Op(Bin::Cmp(CmpOp::Le)), 2)
        } else if two('>', '=') {
            (Tok::Op(Bin::Cmp(CmpOp::Ge)), 2)
        } else if two('=', '=') {
            (Tok::Op(Bin::Cmp(CmpOp::Eq)), 2)
        } else if two('!', '=') {
            (Tok::Op(Bin::Cmp(CmpOp::Ne)), 2)
        } else if two('/', '/') {
            return Err(self.err(start, "floor division '//' is not supported"));
        } else {
            let t = match c {
                '*' => Tok::Op(Bin::Mul),
                '/' => Tok::Op(Bin::Div),
                '^' => Tok::Op(Bin::Pow),
                '<' => Tok::Op(Bin::Cmp(CmpOp::Lt)),
                '>' => Tok::Op(Bin::Cmp(CmpOp::Gt)),
                '+' => Tok::Plus,
                '-' => Tok::Minus,
                '(' => Tok::LParen,
                ')' => Tok::RParen,
                ',' => Tok::Comma,
                '=' => return Err(self.err(start, "'=' is not supported (keyword arguments or assignment)")),
                _ => return Err(self.err(start, format!("unexpected character {c:?}"))),
            };
            (t, 1)
        };
        self.pos += len;
        Ok((tok, start))
    }

    /// Digits with Python's single `_` separators; returns them without the separators.
    fn digits(&mut self, out: &mut String) {
        let bytes = self.text.as_bytes();
        while self.pos < bytes.len() {
            let b = bytes[self.pos];
            if b.is_ascii_digit() {
                out.push(b as char);
                self.pos += 1;
            } else if b == b'_' && bytes.get(self.pos + 1).is_some_and(u8::is_ascii_digit) && !out.is_empty() {
                self.pos += 1;
            } else {
                break;
            }
        }
    }

    fn number(&mut self) -> Result<Tok, ParseError> {
        let start = self.pos;
        let bytes = self.text.as_bytes();
        let mut s = String::new();
        self.digits(&mut s);
        let mut float = false;
        if bytes.get(self.pos) == Some(&b'.') {
            float = true;
            s.push('.');
            self.pos += 1;
            let mut frac = String::new();
            self.digits(&mut frac);
            s.push_str(&frac);
        }
        if matches!(bytes.get(self.pos), Some(b'e' | b'E')) {
            let sign = matches!(bytes.get(self.pos + 1), Some(b'+' | b'-'));
            let d = self.pos + 1 + usize::from(sign);
            if bytes.get(d).is_some_and(u8::is_ascii_digit) {
                float = true;
                s.push('e');
                if sign {
                    s.push(bytes[self.pos + 1] as char);
                }
                self.pos = d;
                let mut exp = String::new();
                self.digits(&mut exp);
                s.push_str(&exp);
            }
        }
        if matches!(bytes.get(self.pos), Some(b'j' | b'J')) {
            return Err(self.err(start, "imaginary numbers are not supported"));
        }
        if !float {
            if let Ok(n) = s.parse::<i128>() {
                return Ok(Tok::Num(Num::Rat(Rational::int(n))));
            }
        }
        // Decimal text (or an integer beyond i128): the correctly rounded double.
        let text = if s.starts_with('.') { format!("0{s}") } else { s };
        match text.parse::<f64>() {
            Ok(x) => Ok(Tok::Num(Num::float(x))),
            Err(_) => Err(self.err(start, "malformed number")),
        }
    }

    /// A Python string literal (no prefixes), with the usual escapes.
    fn string(&mut self, quote: char) -> Result<String, ParseError> {
        let start = self.pos;
        self.pos += 1;
        let mut out = String::new();
        loop {
            let Some(c) = self.peek() else { return Err(self.err(start, "unterminated string")) };
            self.pos += c.len_utf8();
            match c {
                '\n' => return Err(self.err(start, "unterminated string")),
                c if c == quote => return Ok(out),
                '\\' => {
                    let esc_at = self.pos - 1;
                    let Some(e) = self.peek() else { return Err(self.err(start, "unterminated string")) };
                    self.pos += e.len_utf8();
                    match e {
                        '\\' | '\'' | '"' => out.push(e),
                        'n' => out.push('\n'),
                        't' => out.push('\t'),
                        'r' => out.push('\r'),
                        '0' => out.push('\0'),
                        'a' => out.push('\u{7}'),
                        'b' => out.push('\u{8}'),
                        'f' => out.push('\u{c}'),
                        'v' => out.push('\u{b}'),
                        '\n' => {}
                        'x' | 'u' | 'U' => {
                            let n = match e {
                                'x' => 2,
                                'u' => 4,
                                _ => 8,
                            };
                            let hex = self.text.get(self.pos..self.pos + n);
                            let code = hex
                                .filter(|h| h.bytes().all(|b| b.is_ascii_hexdigit()))
                                .and_then(|h| u32::from_str_radix(h, 16).ok())
                                .and_then(char::from_u32);
                            match code {
                                Some(ch) => {
                                    out.push(ch);
                                    self.pos += n;
                                }
                                None => return Err(self.err(esc_at, "malformed escape in string")),
                            }
                        }
                        other => {
                            // Python keeps unknown escapes as written.
                            out.push('\\');
                            out.push(other);
                        }
                    }
                }
                c => out.push(c),
            }
        }
    }
}
