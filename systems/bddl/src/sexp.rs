//! Hand-written lexer and s-expression reader with 1-based line/column spans.
//!
//! Comments start with `;` and run to the end of the line (as in the `bddl`
//! reference tokenizer, a `;` anywhere starts a comment).

use crate::{BddlError, Span};

/// Deepest list nesting accepted (the BEHAVIOR-1K definitions nest at most 8 deep). Deeper input
/// is an error at the `(` that goes past it, so the reader, the parser, the compiler and the
/// evaluator (which recurse over the nesting) never run out of stack.
pub const MAX_NESTING: usize = 64;

/// One s-expression: a symbol or a parenthesised list.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Sexp {
    Sym {
        text: String,
        span: Span,
    },
    List {
        items: Vec<Sexp>,
        /// Position of the opening `(`.
        open: Span,
        /// Position of the closing `)`.
        close: Span,
    },
}

impl Sexp {
    pub(crate) fn span(&self) -> Span {
        match self {
            Sexp::Sym { span, .. } => *span,
            Sexp::List { open, .. } => *open,
        }
    }

    pub(crate) fn as_sym(&self) -> Option<&str> {
        match self {
            Sexp::Sym { text, .. } => Some(text),
            Sexp::List { .. } => None,
        }
    }

    /// The head symbol of a list, if the list is non-empty and starts with a symbol.
    pub(crate) fn head(&self) -> Option<&str> {
        match self {
            Sexp::List { items, .. } => items.first().and_then(Sexp::as_sym),
            Sexp::Sym { .. } => None,
        }
    }
}

/// Reads every top-level s-expression of `src`.
pub(crate) fn read_all(src: &str, file: &str) -> Result<Vec<Sexp>, BddlError> {
    let mut lexer = Lexer::new(src);
    // Stack of open lists: (items so far, span of the opening paren).
    let mut stack: Vec<(Vec<Sexp>, Span)> = Vec::new();
    let mut top: Vec<Sexp> = Vec::new();
    // Lists still open when a later line starts at or left of their '(' (not
    // with a ')'): on an unbalanced input, the first of them is the likely culprit.
    let mut suspects: Vec<Span> = Vec::new();
    let mut last_line = 0;
    while let Some(tok) = lexer.next_token() {
        if let Token::Open(span) | Token::Sym(_, span) = tok
            && span.line > last_line
        {
            for (_, open) in stack.iter().rev() {
                if open.column >= span.column && !suspects.contains(open) {
                    suspects.push(*open);
                }
            }
        }
        match &tok {
            Token::Open(s) | Token::Close(s) | Token::Sym(_, s) => last_line = s.line,
        }
        match tok {
            Token::Open(span) => {
                if stack.len() >= MAX_NESTING {
                    return Err(BddlError::at(
                        file,
                        span,
                        format!(
                            "lists nested more than {MAX_NESTING} deep: expected at most \
                             {MAX_NESTING} levels of parentheses"
                        ),
                    ));
                }
                stack.push((Vec::new(), span))
            }
            Token::Close(span) => {
                let Some((items, open)) = stack.pop() else {
                    return Err(BddlError::at(
                        file,
                        span,
                        "unexpected ')' without a matching '('",
                    ));
                };
                let list = Sexp::List {
                    items,
                    open,
                    close: span,
                };
                match stack.last_mut() {
                    Some((parent, _)) => parent.push(list),
                    None => top.push(list),
                }
            }
            Token::Sym(text, span) => {
                let sym = Sexp::Sym {
                    text: text.to_string(),
                    span,
                };
                match stack.last_mut() {
                    Some((parent, _)) => parent.push(sym),
                    None => top.push(sym),
                }
            }
        }
    }
    if let Some((_, innermost)) = stack.last() {
        let culprit = suspects.first().unwrap_or(innermost);
        return Err(BddlError::at(
            file,
            *culprit,
            "'(' is never closed (unbalanced parentheses)",
        ));
    }
    Ok(top)
}

enum Token<'a> {
    Open(Span),
    Close(Span),
    Sym(&'a str, Span),
}

struct Lexer<'a> {
    src: &'a str,
    pos: usize,
    line: usize,
    column: usize,
}

impl<'a> Lexer<'a> {
    fn new(src: &'a str) -> Self {
        Lexer {
            src,
            pos: 0,
            line: 1,
            column: 1,
        }
    }

    fn peek(&self) -> Option<char> {
        self.src[self.pos..].chars().next()
    }

    fn bump(&mut self) -> Option<char> {
        let c = self.peek()?;
        self.pos += c.len_utf8();
        if c == '\n' {
            self.line += 1;
            self.column = 1;
        } else {
            self.column += 1;
        }
        Some(c)
    }

    fn span(&self) -> Span {
        Span {
            line: self.line,
            column: self.column,
        }
    }

    fn next_token(&mut self) -> Option<Token<'a>> {
        loop {
            let c = self.peek()?;
            if c.is_whitespace() {
                self.bump();
            } else if c == ';' {
                while let Some(c) = self.peek() {
                    if c == '\n' {
                        break;
                    }
                    self.bump();
                }
            } else {
                break;
            }
        }
        let span = self.span();
        let start = self.pos;
        match self.bump()? {
            '(' => Some(Token::Open(span)),
            ')' => Some(Token::Close(span)),
            _ => {
                while let Some(c) = self.peek() {
                    if c.is_whitespace() || c == '(' || c == ')' || c == ';' {
                        break;
                    }
                    self.bump();
                }
                Some(Token::Sym(&self.src[start..self.pos], span))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_nested_lists_with_spans() {
        let v = read_all("; c\n(a (b c) ; x\n d)", "f").unwrap();
        assert_eq!(v.len(), 1);
        let Sexp::List { items, open, close } = &v[0] else {
            panic!()
        };
        assert_eq!(*open, Span { line: 2, column: 1 });
        assert_eq!(*close, Span { line: 3, column: 3 });
        assert_eq!(items.len(), 3);
        assert_eq!(items[2].span(), Span { line: 3, column: 2 });
        assert_eq!(items[1].head(), Some("b"));
    }

    #[test]
    fn unbalanced_parens_are_located() {
        let e = read_all("(a\n  (b c)\n  (d", "x.bddl").unwrap_err();
        assert_eq!((e.line, e.column), (3, 3));
        // The list whose '(' is not closed before a line at its indentation.
        let e = read_all("(a\n  (b c\n  (d)\n  (e))", "x.bddl").unwrap_err();
        assert_eq!((e.line, e.column), (2, 3));
        let e = read_all("(a)\n  )", "x.bddl").unwrap_err();
        assert_eq!((e.line, e.column), (2, 3));
        assert_eq!(
            e.to_string(),
            "x.bddl:2:3: unexpected ')' without a matching '('"
        );
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_stack_overflow() {
        // 10k nested `(and`: the error names the first '(' past the limit.
        let deep = format!(
            "(define (problem p)\n (:goal {}(on a b){}))",
            "(and ".repeat(10_000),
            ")".repeat(10_000)
        );
        let e = read_all(&deep, "deep.bddl").unwrap_err();
        assert_eq!(e.line, 2, "{e}");
        assert!(e.message.contains("nested more than 64 deep"), "{e}");
        // 200k bare parens, unbalanced or not.
        for src in [
            "(".repeat(200_000),
            "(".repeat(100_000) + &")".repeat(100_000),
        ] {
            let e = read_all(&src, "parens.bddl").unwrap_err();
            assert_eq!((e.line, e.column), (1, MAX_NESTING + 1), "{e}");
        }
        // Exactly at the limit is fine.
        let ok = "(".repeat(MAX_NESTING) + &")".repeat(MAX_NESTING);
        assert!(read_all(&ok, "ok.bddl").is_ok());
    }

    #[test]
    fn columns_count_characters_not_bytes() {
        let v = read_all("(é b)", "f").unwrap();
        let Sexp::List { items, .. } = &v[0] else {
            panic!()
        };
        assert_eq!(items[1].span(), Span { line: 1, column: 4 });
    }
}
