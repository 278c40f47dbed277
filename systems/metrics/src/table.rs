//! A small table model rendered as aligned plain text, Markdown or HTML, plus number formatting.

use crate::accum::Ci;

pub(crate) enum Row {
    Cells(Vec<String>),
    /// A full-width section heading inside the table (the paper's regime bands).
    Band(String),
}

pub(crate) struct Table {
    pub title: String,
    pub headers: Vec<String>,
    pub rows: Vec<Row>,
    /// Columns (besides the first) that hold text and are left-aligned.
    left: Vec<usize>,
}

impl Table {
    pub fn new(title: impl Into<String>, headers: &[&str]) -> Self {
        Self {
            title: title.into(),
            headers: headers.iter().map(|h| h.to_string()).collect(),
            rows: vec![],
            left: vec![0],
        }
    }

    /// Left-align these columns (the first always is).
    pub fn left_align(mut self, cols: &[usize]) -> Self {
        self.left.extend_from_slice(cols);
        self
    }

    fn is_left(&self, col: usize) -> bool {
        self.left.contains(&col)
    }

    pub fn row(&mut self, cells: Vec<String>) {
        self.rows.push(Row::Cells(cells));
    }

    pub fn band(&mut self, s: impl Into<String>) {
        self.rows.push(Row::Band(s.into()));
    }

    fn widths(&self) -> Vec<usize> {
        let mut w: Vec<usize> = self.headers.iter().map(|h| h.chars().count()).collect();
        for r in &self.rows {
            if let Row::Cells(c) = r {
                for (i, s) in c.iter().enumerate() {
                    if i < w.len() {
                        w[i] = w[i].max(s.chars().count());
                    }
                }
            }
        }
        w
    }

    /// Aligned plain text: title, header, rule, rows; first column left-aligned, the others
    /// right-aligned.
    pub fn text(&self) -> String {
        let w = self.widths();
        let line = |cells: &[String]| -> String {
            let mut s = String::new();
            for (i, width) in w.iter().enumerate() {
                let c = cells.get(i).map_or("", String::as_str);
                let pad = width.saturating_sub(c.chars().count());
                if i > 0 {
                    s.push_str("  ");
                }
                if self.is_left(i) {
                    s.push_str(c);
                    s.push_str(&" ".repeat(pad));
                } else {
                    s.push_str(&" ".repeat(pad));
                    s.push_str(c);
                }
            }
            s.trim_end().to_string()
        };
        let total = w.iter().sum::<usize>() + 2 * w.len().saturating_sub(1);
        let mut out = format!("{}\n", self.title);
        out.push_str(&line(&self.headers));
        out.push('\n');
        out.push_str(&"-".repeat(total));
        out.push('\n');
        for r in &self.rows {
            match r {
                Row::Cells(c) => out.push_str(&line(c)),
                Row::Band(b) => out.push_str(&format!("[{b}]")),
            }
            out.push('\n');
        }
        out
    }

    /// A Markdown pipe table under a bold title line.
    pub fn markdown(&self) -> String {
        let cell = |s: &str| s.replace('|', "\\|").replace('\n', " ");
        let n = self.headers.len();
        let mut out = format!("**{}**\n\n", cell(&self.title));
        out.push_str(&format!(
            "| {} |\n",
            self.headers
                .iter()
                .map(|h| cell(h))
                .collect::<Vec<_>>()
                .join(" | ")
        ));
        let rule: Vec<String> = (0..n)
            .map(|i| if self.is_left(i) { ":---" } else { "---:" }.to_string())
            .collect();
        out.push_str(&format!("| {} |\n", rule.join(" | ")));
        for r in &self.rows {
            let cells: Vec<String> = match r {
                Row::Cells(c) => (0..n)
                    .map(|i| cell(c.get(i).map_or("", String::as_str)))
                    .collect(),
                Row::Band(b) => {
                    let mut v = vec![format!("*{}*", cell(b))];
                    v.extend((1..n).map(|_| String::new()));
                    v
                }
            };
            out.push_str(&format!("| {} |\n", cells.join(" | ")));
        }
        out
    }

    /// An HTML table with a caption; `id` is put on the `<table>` element.
    pub fn html(&self, id: &str) -> String {
        let n = self.headers.len();
        let mut out = format!(
            "<table id=\"{}\" class=\"metrics\">\n<caption>{}</caption>\n<thead><tr>",
            esc(id),
            esc(&self.title)
        );
        for h in &self.headers {
            out.push_str(&format!("<th>{}</th>", esc(h)));
        }
        out.push_str("</tr></thead>\n<tbody>\n");
        for r in &self.rows {
            match r {
                Row::Cells(c) => {
                    out.push_str("<tr>");
                    for i in 0..n {
                        let text = esc(c.get(i).map_or("", String::as_str));
                        if i == 0 {
                            out.push_str(&format!("<th>{text}</th>"));
                        } else if self.is_left(i) {
                            out.push_str(&format!("<td class=\"l\">{text}</td>"));
                        } else {
                            out.push_str(&format!("<td>{text}</td>"));
                        }
                    }
                    out.push_str("</tr>\n");
                }
                Row::Band(b) => {
                    out.push_str(&format!(
                        "<tr class=\"band\"><th colspan=\"{n}\">{}</th></tr>\n",
                        esc(b)
                    ));
                }
            }
        }
        out.push_str("</tbody>\n</table>\n");
        out
    }
}

/// Escape text for HTML element content and quoted attribute values.
pub(crate) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// A value with two decimals, `-` when undefined.
pub(crate) fn num(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.2}"))
}

/// A signed difference with two decimals.
pub(crate) fn signed(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:+.2}"))
}

/// `0.76 [0.62, 0.88]`, or just the value when there is no interval.
pub(crate) fn with_ci(v: Option<f64>, ci: Option<Ci>) -> String {
    match (v, ci) {
        (Some(_), Some(c)) => format!("{} [{:.2}, {:.2}]", num(v), c.lo, c.hi),
        _ => num(v),
    }
}

/// Signed difference with its interval.
pub(crate) fn signed_ci(v: Option<f64>, ci: Option<Ci>) -> String {
    match (v, ci) {
        (Some(_), Some(c)) => format!("{} [{:+.2}, {:+.2}]", signed(v), c.lo, c.hi),
        _ => signed(v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_aligns_and_markdown_escapes() {
        let mut t = Table::new("T", &["Name", "Value"]);
        t.row(vec!["a|b".into(), "1.00".into()]);
        t.band("group");
        t.row(vec!["longer name".into(), "10.00".into()]);
        let text = t.text();
        assert!(text.contains("a|b           1.00\n"), "{text}");
        assert!(text.contains("[group]"));
        let md = t.markdown();
        assert!(md.contains("| a\\|b | 1.00 |"), "{md}");
        assert!(md.contains("| *group* |  |"), "{md}");
        let html = t.html("x");
        assert!(html.contains("<th colspan=\"2\">group</th>"));
    }

    #[test]
    fn escapes_markup() {
        assert_eq!(
            esc("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }

    #[test]
    fn formats_numbers() {
        assert_eq!(num(None), "-");
        assert_eq!(
            with_ci(Some(0.5), Some(Ci { lo: 0.25, hi: 0.75 })),
            "0.50 [0.25, 0.75]"
        );
        assert_eq!(
            signed_ci(Some(0.1), Some(Ci { lo: -0.05, hi: 0.3 })),
            "+0.10 [-0.05, +0.30]"
        );
    }
}
