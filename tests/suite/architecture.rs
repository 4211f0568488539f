//! The import graph of `src/`, drawn from the code: every `crate::` path
//! (in a `use` or inline, grouped or not) is an edge from the file's
//! top-level module to the path's; each edge must be one that
//! `docs/architecture.md` allows, every module must have a row there, and
//! the graph has no cycle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Top-level module of a file under `src/` (`None` for lib.rs, main.rs).
fn module_of(rel: &Path) -> Option<String> {
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    match first.as_str() {
        "lib.rs" | "main.rs" => None,
        f => Some(f.trim_end_matches(".rs").to_string()),
    }
}

/// The code of a file without its comments (line comments and doc
/// comments; a `//` inside a string only loses the string's rest).
fn code_of(text: &str) -> String {
    text.lines()
        .map(|l| l.find("//").map_or(l, |i| &l[..i]))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every top-level module a piece of code names after `crate::`.
fn imports(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let bytes = code.as_bytes();
    let mut at = 0;
    while let Some(i) = code[at..].find("crate::") {
        let start = at + i + "crate::".len();
        at = start;
        if bytes.get(start) == Some(&b'{') {
            // A group: the first segment of each top-level entry.
            let (mut depth, mut segment, mut expect) = (0usize, String::new(), true);
            for &c in &bytes[start..] {
                match c {
                    b'{' => {
                        depth += 1;
                        expect = depth == 1;
                    }
                    b'}' => {
                        if depth == 1 && !segment.is_empty() {
                            out.insert(std::mem::take(&mut segment));
                        }
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    b',' if depth == 1 => {
                        if !segment.is_empty() {
                            out.insert(std::mem::take(&mut segment));
                        }
                        expect = true;
                    }
                    c if expect && depth == 1 && (c.is_ascii_alphanumeric() || c == b'_') => {
                        segment.push(c as char)
                    }
                    c if expect
                        && depth == 1
                        && !segment.is_empty()
                        && !c.is_ascii_whitespace() =>
                    {
                        out.insert(std::mem::take(&mut segment));
                        expect = false;
                    }
                    _ => {}
                }
            }
        } else {
            let name: String = code[start..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.insert(name);
            }
        }
    }
    out
}

/// `module -> modules` the code imports.
fn graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.extension().and_then(|e| e.to_str()) != Some("rs") {
                continue;
            }
            let Some(module) = module_of(path.strip_prefix(src).unwrap()) else {
                continue;
            };
            let code = code_of(&std::fs::read_to_string(&path).unwrap());
            let edges = graph.entry(module.clone()).or_default();
            edges.extend(imports(&code).into_iter().filter(|m| *m != module));
        }
    }
    graph
}

/// The table of `docs/architecture.md`: `module -> modules it may import`.
fn allowed(doc: &str) -> BTreeMap<String, BTreeSet<String>> {
    let ticked = |cell: &str| -> Vec<String> {
        cell.split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_string)
            .collect()
    };
    let mut table = BTreeMap::new();
    for line in doc.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        // | `module` | `a`, `b` | (or -)
        if cells.len() == 4 && cells[1].starts_with('`') {
            let module = ticked(cells[1]);
            assert_eq!(module.len(), 1, "one module per row: {line}");
            table.insert(module[0].clone(), ticked(cells[2]).into_iter().collect());
        }
    }
    table
}

#[test]
fn the_import_graph_is_the_documented_one_and_acyclic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("docs/architecture.md")).unwrap();
    let allowed = allowed(&doc);
    assert!(allowed.len() >= 10, "the table was not found: {allowed:?}");
    let graph = graph(&root.join("src"));
    let mut bad = Vec::new();
    for (module, edges) in &graph {
        let Some(ok) = allowed.get(module) else {
            bad.push(format!("{module} has no row in docs/architecture.md"));
            continue;
        };
        for e in edges {
            if !ok.contains(e) {
                bad.push(format!(
                    "{module} imports {e}, which the table does not allow"
                ));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    // No cycle: peel modules with no imports left.
    let mut left = graph.clone();
    while !left.is_empty() {
        let leaf = left
            .iter()
            .find(|(_, e)| e.iter().all(|m| !left.contains_key(m)))
            .map(|(m, _)| m.clone());
        match leaf {
            Some(m) => {
                left.remove(&m);
            }
            None => panic!("import cycle among {:?}", left.keys().collect::<Vec<_>>()),
        }
    }
    println!(
        "{} modules, {} edges",
        graph.len(),
        graph.values().map(BTreeSet::len).sum::<usize>()
    );
}

#[test]
fn the_graph_reader_sees_grouped_inline_and_nested_paths() {
    let code = "use crate::a::X;\nuse crate::{b::Y, c::{D, E}, d};\nfn f() { crate::e::g(); }\npub(crate) fn h() {}";
    let got: Vec<String> = imports(code).into_iter().collect();
    assert_eq!(got, ["a", "b", "c", "d", "e"]);
    // A cycle and a forbidden edge are caught by the same reading.
    let doc = "| `x` | `y` |\n| `y` | - |";
    let table = allowed(doc);
    assert!(table["x"].contains("y") && table["y"].is_empty());
}
