//! The engine's layers depend one way only: foundation (error, rng,
//! config) -> grid -> sensing -> robot -> world -> obs -> episode ->
//! mcts and render. This test reads every source file's `crate::` and
//! `super::` paths and fails when a file reaches into a later layer, or
//! when files depend on each other in a circle.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

const LAYERS: &[&[&str]] = &[
    &["error", "rng", "config", "threads", "bytes"],
    &["grid"],
    &["sensing"],
    &["robot"],
    &["world"],
    &["obs"],
    &["episode"],
    &["mcts", "render"],
];

fn rank(top: &str) -> Option<usize> {
    LAYERS.iter().position(|layer| layer.contains(&top))
}

/// Module path of a file below `src/`: `world/step.rs` is `world::step`,
/// `world/mod.rs` is `world`.
fn module_of(rel: &str) -> Vec<String> {
    let mut parts: Vec<String> = rel
        .trim_end_matches(".rs")
        .split('/')
        .map(String::from)
        .collect();
    if parts.last().is_some_and(|p| p == "mod" || p == "lib") {
        parts.pop();
    }
    parts
}

/// The module paths a file's text names, resolved against `module`. A
/// `pub use` line is a re-export for callers, not a dependency.
fn references(text: &str, module: &[String]) -> Vec<Vec<String>> {
    let mut out = vec![];
    for line in text.lines() {
        let line = line.trim_start();
        if line.starts_with("//") || line.starts_with("pub use") {
            continue;
        }
        for (anchor, up) in [("crate::", None), ("super::", Some(1))] {
            let mut rest = line;
            while let Some(at) = rest.find(anchor) {
                let before = rest[..at].chars().last();
                rest = &rest[at + anchor.len()..];
                if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                    continue;
                }
                let mut path: Vec<String> = match up {
                    None => vec![],
                    Some(n) => module[..module.len().saturating_sub(n)].to_vec(),
                };
                let mut tail = rest;
                loop {
                    let end = tail
                        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
                        .unwrap_or(tail.len());
                    if end == 0 {
                        break;
                    }
                    path.push(tail[..end].to_string());
                    match tail[end..].strip_prefix("::") {
                        Some(t) => tail = t,
                        None => break,
                    }
                }
                out.push(path);
            }
        }
    }
    out
}

/// Every file's module and the file modules it depends on.
fn graph(files: &BTreeMap<String, String>) -> BTreeMap<Vec<String>, Vec<Vec<String>>> {
    let modules: Vec<Vec<String>> = files.keys().map(|f| module_of(f)).collect();
    let mut g = BTreeMap::new();
    for (file, text) in files {
        let me = module_of(file);
        let mut deps: Vec<Vec<String>> = references(text, &me)
            .into_iter()
            .filter_map(|path| {
                // The longest prefix of the path that is a file's module.
                (1..=path.len())
                    .rev()
                    .map(|n| path[..n].to_vec())
                    .find(|p| modules.contains(p))
            })
            .filter(|dep| *dep != me)
            .collect();
        deps.sort();
        deps.dedup();
        g.insert(me, deps);
    }
    g
}

/// What breaks the layering: uses of a later layer, and cycles.
fn violations(files: &BTreeMap<String, String>) -> Vec<String> {
    let g = graph(files);
    let mut bad = vec![];
    for (me, deps) in &g {
        let Some(top) = me.first() else { continue };
        let Some(mine) = rank(top) else {
            bad.push(format!("{} is in no layer", me.join("::")));
            continue;
        };
        for dep in deps {
            if rank(&dep[0]).is_some_and(|r| r > mine) {
                bad.push(format!(
                    "{} uses the later layer {}",
                    me.join("::"),
                    dep.join("::")
                ));
            }
        }
    }
    // Depth-first search for a back edge.
    fn visit(
        g: &BTreeMap<Vec<String>, Vec<Vec<String>>>,
        node: &Vec<String>,
        state: &mut BTreeMap<Vec<String>, u8>,
        stack: &mut Vec<Vec<String>>,
        bad: &mut Vec<String>,
    ) {
        state.insert(node.clone(), 1);
        stack.push(node.clone());
        for dep in &g[node] {
            match state.get(dep).copied().unwrap_or(0) {
                0 => visit(g, dep, state, stack, bad),
                1 => {
                    let from = stack.iter().position(|m| m == dep).unwrap_or(0);
                    let names: Vec<String> = stack[from..].iter().map(|m| m.join("::")).collect();
                    bad.push(format!(
                        "cycle: {} -> {}",
                        names.join(" -> "),
                        dep.join("::")
                    ));
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(node.clone(), 2);
    }
    let mut state = BTreeMap::new();
    for node in g.keys() {
        if !state.contains_key(node) {
            visit(&g, node, &mut state, &mut vec![], &mut bad);
        }
    }
    bad
}

fn read_tree(dir: &Path, root: &Path, out: &mut BTreeMap<String, String>) {
    for entry in fs::read_dir(dir).expect("read src") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            read_tree(&path, root, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let rel = path
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            out.insert(rel, fs::read_to_string(&path).expect("read file"));
        }
    }
}

#[test]
fn the_engine_has_no_backward_dependency_and_no_cycle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = BTreeMap::new();
    read_tree(&src, &src, &mut files);
    assert!(files.len() > 20, "read {} files", files.len());
    let bad = violations(&files);
    assert!(bad.is_empty(), "layering broken:\n{}", bad.join("\n"));
}

#[test]
fn the_check_finds_a_backward_use_and_a_cycle() {
    let files: BTreeMap<String, String> = [
        ("config.rs", "use crate::robot::actions::N;"),
        ("robot/mod.rs", "pub mod actions;"),
        ("robot/actions.rs", "use crate::config::Config;"),
        (
            "world/mod.rs",
            "use crate::world::step::x;\npub use step::y;",
        ),
        ("world/step.rs", "use super::World;"),
    ]
    .into_iter()
    .map(|(f, t)| (f.to_string(), t.to_string()))
    .collect();
    let bad = violations(&files);
    assert!(
        bad.iter()
            .any(|b| b == "config uses the later layer robot::actions"),
        "{bad:?}"
    );
    assert!(
        bad.iter()
            .any(|b| b.starts_with("cycle:") && b.contains("config")),
        "{bad:?}"
    );
    assert!(
        bad.iter()
            .any(|b| b.contains("world::step") && b.starts_with("cycle")),
        "{bad:?}"
    );
}
