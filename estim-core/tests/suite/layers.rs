//! estim-core's modules import one way, from the bottom up: this test reads
//! every source file's `crate::` paths (code only: comments, doc examples
//! and trailing `#[cfg(test)]` modules left out) and fails when a module
//! reaches a layer above its own, or a peer in its layer. The layers are
//! the ones the README's layout section shows; a new module must be placed
//! in one here.
//!
//! The expected answer comes from the declared order below, not from the
//! code: the test is the check that the code keeps it.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

/// Bottom to top. A module may use any module of a lower layer, none of its
/// own layer or above.
const LAYERS: &[&[&str]] = &[
    &["error"],
    &["linalg", "chi_square", "classic", "random", "snapshot"],
    &["scalar"],
    &["space"],
    &["innovation"],
    &["model"],
    &["jacobian"],
    &["filter"],
    &["smoother", "history", "diagnostics", "evaluate", "growing"],
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|layer| layer.contains(&module))
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).expect("readable src directory") {
        let path = entry.expect("directory entry").path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The code of a file: comment lines dropped, and every `#[cfg(test)]`
/// module (tests may reach across layers) cut out up to its closing brace.
fn code(text: &str) -> String {
    let mut out = String::new();
    let mut lines = text.lines().peekable();
    while let Some(line) = lines.next() {
        let t = line.trim_start();
        if t.starts_with("#[cfg(test)]") && lines.peek().is_some_and(|next| next.trim_start().starts_with("mod ")) {
            // skip to the brace that closes the module (`mod tests;` has none)
            let mut depth = 0i32;
            let mut opened = false;
            for body in lines.by_ref() {
                let body = body.split("//").next().unwrap_or("");
                depth += body.matches('{').count() as i32 - body.matches('}').count() as i32;
                opened |= body.contains('{');
                if (opened && depth <= 0) || (!opened && body.trim_end().ends_with(';')) {
                    break;
                }
            }
            continue;
        }
        if t.starts_with("//") {
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// The first segments of the paths in a brace group's content, split at
/// its top-level commas: `a::{x, y}, b::Z` gives `a`, `b`.
fn group_heads(group: &str) -> Vec<String> {
    let mut heads = Vec::new();
    let (mut depth, mut start) = (0, 0);
    for (i, ch) in group.char_indices() {
        match ch {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                heads.push(group[start..i].trim().split("::").next().unwrap_or("").to_string());
                start = i + 1;
            }
            _ => {}
        }
    }
    heads.push(group[start..].trim().split("::").next().unwrap_or("").to_string());
    heads
}

/// The `crate::name` paths in `code`.
fn crate_paths(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(at) = rest.find("crate::") {
        let tail = &rest[at + "crate::".len()..];
        let name: String = tail.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        // a brace group `crate::{a, b::{c, d}}` names root items and modules
        if let Some(group) = tail.strip_prefix('{') {
            let mut depth = 1;
            let end = group
                .char_indices()
                .find(|&(_, ch)| {
                    depth += match ch {
                        '{' => 1,
                        '}' => -1,
                        _ => 0,
                    };
                    depth == 0
                })
                .map_or(group.len(), |(i, _)| i);
            out.extend(group_heads(&group[..end]));
        } else if !name.is_empty() {
            out.push(name.clone());
        }
        rest = &tail[name.len().max(1)..];
    }
    out.retain(|s| !s.is_empty());
    out
}

/// Where each item re-exported at the crate root comes from: `pub use
/// module::{A, B}` and `pub use module::A` lines of lib.rs.
fn root_exports(lib: &str) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    let text = code(lib).replace('\n', " ");
    for statement in text.split(';') {
        let s = statement.trim();
        let Some(path) = s.strip_prefix("pub use ") else { continue };
        let Some((module, items)) = path.split_once("::") else { continue };
        let items = items.trim().trim_start_matches('{').trim_end_matches('}');
        for item in items.split(',') {
            let item = item.trim().rsplit("::").next().unwrap_or("").trim();
            if !item.is_empty() {
                map.insert(item.to_string(), module.to_string());
            }
        }
    }
    map
}

#[test]
fn modules_import_only_from_layers_below() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let exports = root_exports(&fs::read_to_string(src.join("lib.rs")).expect("lib.rs"));
    let mut files = Vec::new();
    sources(&src, &mut files);
    let mut problems = Vec::new();
    for file in &files {
        let relative = file.strip_prefix(&src).expect("under src");
        let first = relative.components().next().expect("a component").as_os_str().to_string_lossy().into_owned();
        let module = first.trim_end_matches(".rs").to_string();
        if module == "lib" {
            continue;
        }
        let Some(own) = layer_of(&module) else {
            problems.push(format!("module `{module}` is in no layer: add it to LAYERS and the README"));
            continue;
        };
        for used in crate_paths(&code(&fs::read_to_string(file).expect("readable source"))) {
            let target = if layer_of(&used).is_some() {
                used.clone()
            } else {
                exports.get(&used).cloned().unwrap_or_else(|| used.clone())
            };
            if target == module {
                continue;
            }
            match layer_of(&target) {
                Some(l) if l < own => {}
                Some(l) => problems.push(format!(
                    "{} uses `crate::{used}` ({target}, layer {l}) from layer {own}",
                    relative.display()
                )),
                None => problems.push(format!("{} uses `crate::{used}`, which is in no layer", relative.display())),
            }
        }
    }
    assert!(problems.is_empty(), "estim-core's layering is broken:\n{}", problems.join("\n"));
}

/// The checker itself: a file that reaches upward is caught, and comments,
/// doc examples and test modules are not read as code.
#[test]
fn an_upward_import_is_caught() {
    let text = "//! uses crate::filter in a comment\nuse crate::space::Space;\nfn f() { crate::filter::Kf::new(); }\n\
                #[cfg(test)]\nmod tests { use crate::history::History; }\n";
    assert_eq!(crate_paths(&code(text)), ["space", "filter"]);
    assert_eq!(crate_paths("use crate::{Kf, jacobian::derive_process};"), ["Kf", "jacobian"]);
    assert_eq!(crate_paths("use crate::{filter::{Belief, Kf}, space::State};"), ["filter", "space"]);
    // a test module in the middle of a file is cut out, the code after it kept
    let middle = "use crate::error::Error;\n#[cfg(test)]\nmod tests {\n    use crate::filter::Kf;\n}\nfn g() { crate::space::origin(); }\n";
    assert_eq!(crate_paths(&code(middle)), ["error", "space"]);
    let exports = root_exports("pub use filter::{Belief, Kf};\npub use space::State;");
    assert_eq!(exports.get("Kf").map(String::as_str), Some("filter"));
    assert_eq!(exports.get("State").map(String::as_str), Some("space"));
    assert!(layer_of("space") < layer_of("filter"));
}
