//! The documentation stays true to the repository: every relative link in the Markdown files
//! resolves to a file (and heading) in the repository, no document sends the reader outside
//! it, and the command-line reference lists exactly the flags the clap definitions accept.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use clap::CommandFactory;
use headcraft::cli::Cli;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// README, ARCHITECTURE, everything under docs/, and the READMEs of the crates' data.
fn documents() -> Vec<PathBuf> {
    let root = root();
    let mut docs = vec![root.join("README.md"), root.join("ARCHITECTURE.md")];
    let mut stack = vec![root.join("docs"), root.join("crates")];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() && !path.ends_with("target") {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "md") {
                docs.push(path);
            }
        }
    }
    docs.sort();
    docs
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The prose of a Markdown text: fenced code blocks dropped, inline code spans blanked.
fn prose(text: &str) -> String {
    let mut out = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            out.push('\n');
            continue;
        }
        if fenced {
            out.push('\n');
            continue;
        }
        let mut in_code = false;
        for c in line.chars() {
            if c == '`' {
                in_code = !in_code;
            }
            out.push(if in_code || c == '`' { ' ' } else { c });
        }
        out.push('\n');
    }
    out
}

/// Targets of `[text](target)` and `![alt](target)` links, with their line numbers.
fn links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in prose(text).lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(end) = after.find(')') else { break };
            let target = after[..end].split_whitespace().next().unwrap_or("");
            out.push((n + 1, target.to_string()));
            rest = &after[end..];
        }
    }
    out
}

/// GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of a Markdown file's headings (code spans keep their text).
fn anchors(text: &str) -> BTreeSet<String> {
    let mut fenced = false;
    let mut out = BTreeSet::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced && line.starts_with('#') {
            out.insert(slug(line.trim_start_matches('#')));
        }
    }
    out
}

#[test]
fn relative_links_resolve_to_files_and_headings() {
    let mut broken = Vec::new();
    let mut checked = 0;
    for doc in documents() {
        let text = read(&doc);
        for (line, target) in links(&text) {
            if target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            checked += 1;
            let (file, anchor) = match target.split_once('#') {
                Some((f, a)) => (f, Some(a)),
                None => (target.as_str(), None),
            };
            let path = if file.is_empty() {
                doc.clone()
            } else {
                doc.parent().unwrap().join(file)
            };
            let shown = format!("{}:{line}: {target}", doc.display());
            if !path.exists() {
                broken.push(format!("{shown} (no such file)"));
                continue;
            }
            let inside = path
                .canonicalize()
                .is_ok_and(|p| p.starts_with(root().canonicalize().unwrap()));
            if !inside {
                broken.push(format!("{shown} (outside the repository)"));
            }
            if let Some(anchor) = anchor
                && !anchors(&read(&path)).contains(anchor)
            {
                broken.push(format!("{shown} (no heading with this anchor)"));
            }
        }
    }
    assert!(
        checked > 20,
        "only {checked} links found: is the parser broken?"
    );
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn the_link_checker_sees_links_and_not_code() {
    let text = "See [a](docs/a.md#x) and ![b](b.png \"t\").\n`[c](c.md)`\n```\n[d](d.md)\n```\n";
    let found: Vec<String> = links(text).into_iter().map(|(_, t)| t).collect();
    assert_eq!(found, ["docs/a.md#x", "b.png"]);
    assert_eq!(
        slug(" 2. Stage 1: vector offsets"),
        "2-stage-1-vector-offsets"
    );
    assert_eq!(
        slug(" Synthetic datasets (`synth`)"),
        "synthetic-datasets-synth"
    );
}

#[test]
fn no_document_points_outside_the_repository() {
    let outside = [
        "../shared",
        "shared/notes",
        "shared/peer",
        "DESIGN.md",
        "headcraft-reference",
    ];
    let mut found = Vec::new();
    for doc in documents() {
        for (n, line) in read(&doc).lines().enumerate() {
            for word in outside {
                if line.contains(word) {
                    found.push(format!("{}:{}: {word}", doc.display(), n + 1));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "references outside the repository:\n{}",
        found.join("\n")
    );
}

/// Long flags of every leaf command, keyed by its path (`uv bake`), from the clap definitions.
fn clap_flags() -> BTreeMap<String, BTreeSet<String>> {
    fn walk(cmd: &clap::Command, path: &str, out: &mut BTreeMap<String, BTreeSet<String>>) {
        let subs: Vec<&clap::Command> = cmd
            .get_subcommands()
            .filter(|s| s.get_name() != "help")
            .collect();
        if subs.is_empty() {
            let flags = cmd
                .get_arguments()
                .filter_map(|a| a.get_long())
                .filter(|l| *l != "help" && *l != "version")
                .map(str::to_string)
                .collect();
            out.insert(path.trim().to_string(), flags);
        }
        for s in subs {
            walk(s, &format!("{path} {}", s.get_name()), out);
        }
    }
    let mut out = BTreeMap::new();
    walk(&Cli::command(), "", &mut out);
    out
}

/// `--flag` words in a text.
fn flags_in(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut rest = text;
    while let Some(i) = rest.find("--") {
        let name: String = rest[i + 2..]
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
            .collect();
        if name.chars().next().is_some_and(|c| c.is_ascii_lowercase()) {
            out.insert(name.clone());
        }
        rest = &rest[i + 2 + name.len()..];
    }
    out
}

#[test]
fn the_cli_reference_lists_exactly_the_flags_of_every_command() {
    let text = read(&root().join("docs/cli.md"));
    let commands = clap_flags();
    let mut documented: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        if let Some(cmd) = line.strip_prefix("## headcraft ") {
            current = Some(cmd.trim().to_string());
            documented.entry(cmd.trim().to_string()).or_default();
        } else if line.starts_with("## ") {
            current = None;
        } else if let (Some(cmd), Some(row)) = (&current, line.strip_prefix("| `--")) {
            // The first column of a flag table row names the flag.
            let first = row.split('`').next().unwrap_or("");
            let name = first.split([' ', '…']).next().unwrap_or("").to_string();
            documented.get_mut(cmd).unwrap().insert(name);
        }
    }
    let mut problems = Vec::new();
    for (cmd, flags) in &commands {
        match documented.get(cmd) {
            None => problems.push(format!("`headcraft {cmd}` has no section")),
            Some(doc) => {
                for f in flags.difference(doc) {
                    problems.push(format!("`headcraft {cmd}`: --{f} is not documented"));
                }
                for f in doc.difference(flags) {
                    problems.push(format!("`headcraft {cmd}`: --{f} does not exist"));
                }
            }
        }
    }
    for cmd in documented.keys().filter(|c| !commands.contains_key(*c)) {
        problems.push(format!("section `headcraft {cmd}` names no command"));
    }
    assert!(problems.is_empty(), "docs/cli.md:\n{}", problems.join("\n"));
}

#[test]
fn flags_in_readme_and_docs_command_lines_exist() {
    let commands = clap_flags();
    let mut problems = Vec::new();
    for doc in documents() {
        for (n, line) in read(&doc).lines().enumerate() {
            // Command lines: `headcraft CMD [SUB] …` starting a line or an inline code span.
            let spans = line.split('`').skip(1).step_by(2);
            for rest in std::iter::once(line.trim_start())
                .chain(spans)
                .filter_map(|s| s.strip_prefix("headcraft "))
            {
                let words: Vec<&str> = rest.split_whitespace().collect();
                let two = words.iter().take(2).copied().collect::<Vec<_>>().join(" ");
                let cmd = if commands.contains_key(&two) {
                    two
                } else {
                    match words.first() {
                        Some(w) if commands.contains_key(*w) => w.to_string(),
                        _ => continue,
                    }
                };
                // A shell comment after the command is prose.
                let code = rest.split(" #").next().unwrap_or("");
                for f in flags_in(code) {
                    if !commands[&cmd].contains(&f) {
                        problems.push(format!(
                            "{}:{}: `headcraft {cmd}` has no --{f}",
                            doc.display(),
                            n + 1
                        ));
                    }
                }
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
