//! A self-contained HTML page: its style inline, its figures as `data:` URIs, no script and
//! nothing fetched, so a report opens offline in any browser and can be mailed as one file.
//!
//! The structure is regular so that a test can read it back: every section is
//! `<section id=ID><h2>`, every table `<table id=ID>` with one `<tr>` per row, every figure
//! `<figure id=NAME><img>`.

use std::fmt::Write as _;

use base64::Engine as _;

use super::figure::Rendered;

/// The page's style: readable at 100 % zoom, tables that scroll when long, flagged rows.
const STYLE: &str = "
body { font-family: 'Noto Sans', 'DejaVu Sans', 'Liberation Sans', Arial, sans-serif; font-size: 16px;
       line-height: 1.45; color: #111; margin: 0 auto; max-width: 1220px; padding: 16px 24px; }
h1 { font-size: 28px; margin: 8px 0 4px; }
h2 { font-size: 22px; border-bottom: 2px solid #0072b2; padding-bottom: 2px; margin-top: 28px; }
p.meta { color: #444; margin-top: 0; }
table { border-collapse: collapse; margin: 8px 0 12px; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #bbb; padding: 3px 8px; }
th { background: #eef3f8; text-align: left; position: sticky; top: 0; }
td.num { text-align: right; font-family: 'DejaVu Sans Mono', 'Liberation Mono', monospace; font-size: 14px; }
caption { text-align: left; font-weight: bold; padding: 4px 0; }
div.scroll { max-height: 420px; overflow-y: auto; display: inline-block; border: 1px solid #ddd; }
tr.rejected td { background: #fbe3d4; }
tr.skipped td { background: #fdf1cc; }
.verdict { font-size: 18px; padding: 10px 14px; border-radius: 4px; margin: 8px 0; }
.verdict.good { background: #dff3ea; border: 2px solid #009e73; }
.verdict.bad { background: #fbe3d4; border: 2px solid #d55e00; }
figure { margin: 16px 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { color: #333; max-width: 1000px; }
dl { display: grid; grid-template-columns: max-content auto; gap: 2px 16px; }
dt { font-weight: bold; }
dd { margin: 0; }
";

/// How a table row is marked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowMark {
    /// An ordinary row.
    Plain,
    /// A rejected position (gross error).
    Rejected,
    /// A skipped position (no usable reading).
    Skipped,
}

/// One table cell.
#[derive(Debug, Clone)]
pub enum Cell {
    /// Text, left-aligned.
    Text(String),
    /// A number, already formatted, right-aligned.
    Num(String),
}

/// A cell with a number formatted to `decimals` places.
pub fn num(value: f64, decimals: usize) -> Cell {
    Cell::Num(format!("{value:.decimals$}"))
}

/// A cell with a number in scientific notation to `digits` significant digits.
pub fn sci(value: f64, digits: usize) -> Cell {
    Cell::Num(format!("{value:.*e}", digits.saturating_sub(1)))
}

/// A text cell.
pub fn text(value: impl Into<String>) -> Cell {
    Cell::Text(value.into())
}

/// A table: its id, caption, header and rows.
#[derive(Debug, Clone)]
pub struct Table {
    /// The `id` of the `<table>`.
    pub id: String,
    /// Its caption.
    pub caption: String,
    /// Column headings.
    pub header: Vec<String>,
    /// The rows, each with its mark.
    pub rows: Vec<(RowMark, Vec<Cell>)>,
    /// Whether the table sits in a scrolling box (long per-position tables).
    pub scroll: bool,
}

impl Table {
    /// An empty table.
    pub fn new(id: &str, caption: &str, header: &[&str]) -> Self {
        Self {
            id: id.to_owned(),
            caption: caption.to_owned(),
            header: header.iter().map(|h| (*h).to_owned()).collect(),
            rows: Vec::new(),
            scroll: false,
        }
    }

    /// The same table in a scrolling box.
    pub fn scrolling(mut self) -> Self {
        self.scroll = true;
        self
    }

    /// Adds a plain row.
    pub fn row(&mut self, cells: Vec<Cell>) {
        self.rows.push((RowMark::Plain, cells));
    }

    /// Adds a row with a mark.
    pub fn marked_row(&mut self, mark: RowMark, cells: Vec<Cell>) {
        self.rows.push((mark, cells));
    }
}

/// Escapes text for HTML content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// A page being written.
#[derive(Debug, Clone)]
pub struct Page {
    title: String,
    body: String,
    in_section: bool,
}

impl Page {
    /// A page with `title` (also its `<h1>`) and a line of metadata under it.
    pub fn new(title: &str, meta: &str) -> Self {
        let mut body = String::new();
        let _ = writeln!(
            body,
            "<h1>{}</h1>\n<p class=\"meta\">{}</p>",
            escape(title),
            escape(meta)
        );
        Self {
            title: title.to_owned(),
            body,
            in_section: false,
        }
    }

    /// Starts a section (ending the one before).
    pub fn section(&mut self, id: &str, heading: &str) {
        self.end_section();
        let _ = writeln!(
            self.body,
            "<section id=\"{}\">\n<h2>{}</h2>",
            escape(id),
            escape(heading)
        );
        self.in_section = true;
    }

    fn end_section(&mut self) {
        if self.in_section {
            self.body.push_str("</section>\n");
            self.in_section = false;
        }
    }

    /// A paragraph of text.
    pub fn paragraph(&mut self, text: &str) {
        let _ = writeln!(self.body, "<p>{}</p>", escape(text));
    }

    /// A boxed verdict line, good or bad.
    pub fn verdict(&mut self, good: bool, text: &str) {
        let _ = writeln!(
            self.body,
            "<div class=\"verdict {}\">{}</div>",
            if good { "good" } else { "bad" },
            escape(text)
        );
    }

    /// A list of terms and their descriptions.
    pub fn definitions(&mut self, id: &str, items: &[(String, String)]) {
        let _ = writeln!(self.body, "<dl id=\"{}\">", escape(id));
        for (term, description) in items {
            let _ = writeln!(
                self.body,
                "<dt>{}</dt><dd>{}</dd>",
                escape(term),
                escape(description)
            );
        }
        self.body.push_str("</dl>\n");
    }

    /// A table.
    pub fn table(&mut self, table: &Table) {
        if table.scroll {
            self.body.push_str("<div class=\"scroll\">\n");
        }
        let _ = writeln!(
            self.body,
            "<table id=\"{}\">\n<caption>{}</caption>\n<thead><tr>{}</tr></thead>\n<tbody>",
            escape(&table.id),
            escape(&table.caption),
            table.header.iter().fold(String::new(), |mut s, h| {
                let _ = write!(s, "<th>{}</th>", escape(h));
                s
            })
        );
        for (mark, cells) in &table.rows {
            let class = match mark {
                RowMark::Plain => "",
                RowMark::Rejected => " class=\"rejected\"",
                RowMark::Skipped => " class=\"skipped\"",
            };
            let _ = write!(self.body, "<tr{class}>");
            for cell in cells {
                let _ = match cell {
                    Cell::Text(t) => write!(self.body, "<td>{}</td>", escape(t)),
                    Cell::Num(n) => write!(self.body, "<td class=\"num\">{}</td>", escape(n)),
                };
            }
            self.body.push_str("</tr>\n");
        }
        self.body.push_str("</tbody>\n</table>\n");
        if table.scroll {
            self.body.push_str("</div>\n");
        }
    }

    /// The figures' section: every figure, in order.
    pub fn figures(&mut self, figures: &[Rendered]) {
        self.section("figures", "Figures");
        for figure in figures {
            self.figure(figure);
        }
    }

    /// A figure, its PNG inlined as a `data:` URI, with its caption.
    pub fn figure(&mut self, figure: &Rendered) {
        let png = base64::engine::general_purpose::STANDARD.encode(&figure.png);
        let _ = writeln!(
            self.body,
            "<figure id=\"{}\"><img src=\"data:image/png;base64,{png}\" width=\"{}\" height=\"{}\" alt=\"{}\">\n<figcaption>{}</figcaption></figure>",
            escape(&figure.name),
            figure.size.0,
            figure.size.1,
            escape(&figure.caption),
            escape(&figure.caption)
        );
    }

    /// The finished document.
    pub fn finish(mut self) -> String {
        self.end_section();
        format!(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n{}</body>\n</html>\n",
            escape(&self.title),
            self.body
        )
    }
}

/// The outline of a page this module wrote, one line each: every section (id and heading),
/// every table in it (id, columns, row count), every figure (id) and the figures' total. What
/// a reader finds where, and not the numbers: the golden tests compare it.
pub fn outline(html: &str) -> String {
    let mut out = String::new();
    let mut rest = html;
    while let Some(start) = rest.find('<') {
        rest = &rest[start..];
        let tag_end = rest.find('>').map_or(rest.len(), |e| e + 1);
        let tag = &rest[..tag_end];
        let id = attribute(tag, "id");
        if tag.starts_with("<section") {
            let heading = between(rest, "<h2>", "</h2>").unwrap_or_default();
            let _ = writeln!(out, "section {}: {heading}", id.unwrap_or_default());
        } else if tag.starts_with("<table") {
            let table = &rest[..rest.find("</table>").unwrap_or(rest.len())];
            let columns = table.matches("<th>").count();
            let rows = table.matches("<tr").count().saturating_sub(1);
            let _ = writeln!(
                out,
                "  table {}: {columns} columns, {rows} rows",
                id.unwrap_or_default()
            );
        } else if tag.starts_with("<figure") {
            let _ = writeln!(out, "  figure {}", id.unwrap_or_default());
        } else if tag.starts_with("<dl") {
            let items = rest[..rest.find("</dl>").unwrap_or(rest.len())]
                .matches("<dt>")
                .count();
            let _ = writeln!(out, "  list {}: {items} items", id.unwrap_or_default());
        }
        rest = &rest[tag_end..];
    }
    out
}

/// The value of `name="…"` in a tag.
fn attribute<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    between(tag, &format!(" {name}=\""), "\"")
}

/// The text between the first `open` and the next `close`.
fn between<'a>(text: &'a str, open: &str, close: &str) -> Option<&'a str> {
    let start = text.find(open)? + open.len();
    let len = text[start..].find(close)?;
    Some(&text[start..start + len])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped() {
        assert_eq!(escape("a<b & \"c\"'"), "a&lt;b &amp; &quot;c&quot;&#39;");
        let mut page = Page::new("<t>", "m");
        page.section("s", "x > y");
        let mut table = Table::new("t", "c", &["h"]);
        table.row(vec![text("<script>")]);
        page.table(&table);
        let html = page.finish();
        assert!(!html.contains("<script>"), "{html}");
        assert!(html.contains("<h2>x &gt; y</h2>"));
        assert!(html.contains("<title>&lt;t&gt;</title>"));
        assert_eq!(
            outline(&html),
            "section s: x &gt; y\n  table t: 1 columns, 1 rows\n"
        );
    }
}
