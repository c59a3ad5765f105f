//! A Markdown report as one HTML page: the subset the demo's `report.md` uses (headings,
//! paragraphs, lists, tables, images, code blocks, `code` and **bold**), images linked
//! relative to the page as in the Markdown.

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Inline markup: `code`, **bold** and [text](link), over escaped text.
fn inline(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while !rest.is_empty() {
        if let Some(body) = rest.strip_prefix('`')
            && let Some(end) = body.find('`')
        {
            out += &format!("<code>{}</code>", escape(&body[..end]));
            rest = &body[end + 1..];
        } else if let Some(body) = rest.strip_prefix("**")
            && let Some(end) = body.find("**")
        {
            out += &format!("<strong>{}</strong>", inline(&body[..end]));
            rest = &body[end + 2..];
        } else if let Some(body) = rest.strip_prefix('[')
            && let Some(mid) = body.find("](")
            && let Some(end) = body[mid..].find(')')
        {
            let (label, link) = (&body[..mid], &body[mid + 2..mid + end]);
            out += &format!("<a href=\"{}\">{}</a>", escape(link), inline(label));
            rest = &body[mid + end + 1..];
        } else {
            let c = rest.chars().next().expect("not empty");
            out += &escape(&c.to_string());
            rest = &rest[c.len_utf8()..];
        }
    }
    out
}

fn cells(row: &str) -> Vec<&str> {
    let row = row.trim().trim_start_matches('|').trim_end_matches('|');
    row.split('|').map(str::trim).collect()
}

const STYLE: &str = "body{font:15px/1.5 'DejaVu Sans',Verdana,sans-serif;max-width:1250px;\
margin:2em auto;padding:0 1em;color:#1c1c22}table{border-collapse:collapse;margin:.5em 0 1em}\
td,th{border:1px solid #ccc;padding:3px 8px}td:not(:first-child){text-align:right}\
th{background:#f0f0f4}img{max-width:100%;margin:4px 0}pre{background:#f4f4f6;padding:8px;\
overflow-x:auto}code{background:#f4f4f6;padding:0 2px}";

/// The page of `markdown`, titled `title`.
pub fn markdown_to_html(title: &str, markdown: &str) -> String {
    let mut html = format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style></head><body>\n",
        escape(title)
    );
    let lines: Vec<&str> = markdown.lines().collect();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        if line.starts_with("```") {
            let end = (i + 1..lines.len())
                .find(|&j| lines[j].starts_with("```"))
                .unwrap_or(lines.len());
            html += "<pre><code>";
            for l in &lines[i + 1..end] {
                html += &escape(l);
                html += "\n";
            }
            html += "</code></pre>\n";
            i = end + 1;
        } else if line.starts_with('#') {
            let level = line.chars().take_while(|&c| c == '#').count().min(6);
            let text = inline(line[level..].trim());
            html += &format!("<h{level}>{text}</h{level}>\n");
            i += 1;
        } else if line.starts_with('|') {
            let end = (i..lines.len())
                .find(|&j| !lines[j].starts_with('|'))
                .unwrap_or(lines.len());
            html += "<table>\n";
            for (k, row) in lines[i..end].iter().enumerate() {
                if k == 1 && row.contains("---") {
                    continue;
                }
                let tag = if k == 0 { "th" } else { "td" };
                html += "<tr>";
                for cell in cells(row) {
                    html += &format!("<{tag}>{}</{tag}>", inline(cell));
                }
                html += "</tr>\n";
            }
            html += "</table>\n";
            i = end;
        } else if let Some(rest) = line.strip_prefix("![")
            && let Some(mid) = rest.find("](")
        {
            let (alt, src) = (&rest[..mid], rest[mid + 2..].trim_end_matches(')'));
            html += &format!("<img src=\"{}\" alt=\"{}\">\n", escape(src), escape(alt));
            i += 1;
        } else if line.starts_with("- ") {
            html += "<ul>\n";
            while i < lines.len() && lines[i].starts_with("- ") {
                html += &format!("<li>{}</li>\n", inline(&lines[i][2..]));
                i += 1;
            }
            html += "</ul>\n";
        } else if line.trim().is_empty() {
            i += 1;
        } else {
            html += &format!("<p>{}</p>\n", inline(line));
            i += 1;
        }
    }
    html += "</body></html>\n";
    html
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_subset_becomes_html() {
        let md = "# Title\n\nSome **bold** `x<y` and [a link](b.html).\n\n| a | b |\n|---|---:|\n| r | 1.5 |\n\n![c](charts/c.png)\n- one\n- two\n\n```sh\nrecoat demo\n```\n";
        let html = markdown_to_html("t", md);
        for part in [
            "<h1>Title</h1>",
            "<strong>bold</strong>",
            "<code>x&lt;y</code>",
            "<a href=\"b.html\">a link</a>",
            "<tr><th>a</th><th>b</th></tr>",
            "<tr><td>r</td><td>1.5</td></tr>",
            "<img src=\"charts/c.png\" alt=\"c\">",
            "<li>two</li>",
            "<pre><code>recoat demo\n</code></pre>",
        ] {
            assert!(html.contains(part), "{part} in {html}");
        }
        assert!(!html.contains("---"));
    }
}
