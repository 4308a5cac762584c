//! Architecture fitness tests (issue 23): the layout rules of the workspace checked against
//! the source tree and the manifests, so that the tree cannot drift from them unnoticed.
//! The source is read as text (comments and literals blanked, then tokens): no parser crate.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// Longest library file before its tests: a file is read at once.
const MAX_LIBRARY_LINES: usize = 600;

/// The `tandem-*` crates a member's `[dependencies]` may name.
enum Allowed {
    /// Only these.
    Only(&'static [&'static str]),
    /// Any but these.
    Not(&'static [&'static str]),
}

/// The dependency direction of docs/ARCHITECTURE.md: math and payloads at the bottom, the
/// processes above, the tools that read recordings beside them.
const DEPENDENCY_RULES: &[(&str, Allowed)] = &[
    ("tandem-messages", Allowed::Only(&[])),
    ("tandem-tpik", Allowed::Only(&[])),
    ("tandem-robots", Allowed::Only(&[])),
    (
        "tandem-missions",
        Allowed::Only(&["tandem-tpik", "tandem-robots", "tandem-messages"]),
    ),
    (
        "tandem-runtime",
        Allowed::Only(&["tandem-messages", "tandem-bus", "tandem-missions"]),
    ),
    ("tandem-replay", Allowed::Not(&["tandem-plot"])),
    ("tandem-bridge", Allowed::Not(&["tandem-supervisor"])),
    ("tandem-plot", Allowed::Not(&["tandem-logger"])),
    (
        "tandem-view",
        Allowed::Only(&[
            "tandem-messages",
            "tandem-missions",
            "tandem-recording",
            "tandem-robots",
        ]),
    ),
];

/// The transport: only `TRANSPORT_OWNER` (and the root package, whose tests and benches
/// measure it) names these directly; `tandem-messages` uses iceoryx2's marker-trait crates,
/// which carry no transport.
const TRANSPORT: &[&str] = &["iceoryx2", "iceoryx2-bb-posix"];
const TRANSPORT_OWNER: &str = "tandem-bus";

fn workspace_root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn read(path: &Path) -> String {
    fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn manifest(dir: &Path) -> toml::Table {
    let path = dir.join("Cargo.toml");
    read(&path)
        .parse()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The workspace's `members`, as written (`"."` is the root package).
fn members() -> Vec<String> {
    let root = manifest(workspace_root());
    root["workspace"]["members"]
        .as_array()
        .expect("workspace.members is a list")
        .iter()
        .map(|m| m.as_str().expect("a member is a path").to_owned())
        .collect()
}

/// A member's package name, as other manifests name it.
fn package_name(manifest: &toml::Table) -> String {
    manifest["package"]["name"]
        .as_str()
        .expect("package.name")
        .to_owned()
}

/// Every `.rs` file under `dir`, sorted (empty if `dir` does not exist).
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        let Ok(entries) = fs::read_dir(&d) else {
            continue;
        };
        for entry in entries {
            let path = entry.expect("a directory entry").path();
            if path.is_dir() {
                todo.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                files.push(path);
            }
        }
    }
    files.sort();
    files
}

/// `path` relative to the workspace root, for messages.
fn shown(path: &Path) -> String {
    path.strip_prefix(workspace_root())
        .unwrap_or(path)
        .display()
        .to_string()
}

/// Where a string, raw string or char literal that starts at `i` ends (exclusive), or
/// `None` if `i` starts none (a lifetime's quote, an identifier's `r`).
fn literal_end(c: &[char], i: usize) -> Option<usize> {
    let ident = |k: usize| c.get(k).is_some_and(|&x| x.is_alphanumeric() || x == '_');
    match c[i] {
        '"' => {
            let mut k = i + 1;
            while k < c.len() && c[k] != '"' {
                k += if c[k] == '\\' { 2 } else { 1 };
            }
            Some(k + 1)
        }
        'r' if !ident(i.wrapping_sub(1)) || (c[i - 1] == 'b' && !ident(i.wrapping_sub(2))) => {
            let hashes = c[i + 1..].iter().take_while(|&&x| x == '#').count();
            if c.get(i + 1 + hashes) != Some(&'"') {
                return None;
            }
            let close: Vec<char> = std::iter::once('"')
                .chain("#".repeat(hashes).chars())
                .collect();
            let start = i + 2 + hashes;
            let end = (start..c.len()).find(|&k| c[k..].starts_with(&close))?;
            Some(end + close.len())
        }
        '\'' if c.get(i + 1) == Some(&'\\') => {
            (i + 3..c.len()).find(|&k| c[k] == '\'').map(|k| k + 1)
        }
        '\'' if c.get(i + 2) == Some(&'\'') => Some(i + 3),
        _ => None,
    }
}

/// The code of a file with comments and literals blanked: paths count only where the
/// compiler reads them, not in docs or messages.
fn code_of(source: &str) -> String {
    let c: Vec<char> = source.chars().collect();
    let mut out = String::with_capacity(source.len());
    let blank = |out: &mut String, from: &[char]| {
        out.extend(from.iter().map(|&x| if x == '\n' { '\n' } else { ' ' }));
    };
    let mut i = 0;
    while i < c.len() {
        let end = if c[i..].starts_with(&['/', '/']) {
            (i..c.len()).find(|&k| c[k] == '\n').unwrap_or(c.len())
        } else if c[i..].starts_with(&['/', '*']) {
            let (mut depth, mut k) = (0, i);
            while k < c.len() {
                if c[k..].starts_with(&['/', '*']) {
                    depth += 1;
                    k += 2;
                } else if c[k..].starts_with(&['*', '/']) {
                    depth -= 1;
                    k += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    k += 1;
                }
            }
            k
        } else if let Some(end) = literal_end(&c, i) {
            end
        } else {
            out.push(c[i]);
            i += 1;
            continue;
        };
        let end = end.min(c.len());
        blank(&mut out, &c[i..end]);
        i = end;
    }
    out
}

/// Identifiers, `::`, and single punctuation characters.
fn tokens(code: &str) -> Vec<String> {
    let c: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        let ident = |x: char| x.is_alphanumeric() || x == '_';
        if c[i].is_whitespace() {
            i += 1;
        } else if ident(c[i]) {
            let end = (i..c.len()).find(|&k| !ident(c[k])).unwrap_or(c.len());
            out.push(c[i..end].iter().collect());
            i = end;
        } else if c[i..].starts_with(&[':', ':']) {
            out.push("::".to_owned());
            i += 2;
        } else {
            out.push(c[i].to_string());
            i += 1;
        }
    }
    out
}

/// Where the item that starts at `i` ends (exclusive): at its `;` or its closing brace.
fn item_end(t: &[String], mut i: usize) -> usize {
    while t.get(i).is_some_and(|x| x == "#") {
        i = balanced_end(t, i + 1);
    }
    let mut keyword = i;
    if t.get(keyword).is_some_and(|x| x == "pub") {
        keyword += 1;
        if t.get(keyword).is_some_and(|x| x == "(") {
            keyword = balanced_end(t, keyword);
        }
    }
    let is_use = t.get(keyword).is_some_and(|x| x == "use");
    let mut depth = 0usize;
    while i < t.len() {
        match t[i].as_str() {
            "(" | "[" | "{" => depth += 1,
            ")" | "]" => depth = depth.saturating_sub(1),
            "}" => {
                depth = depth.saturating_sub(1);
                if depth == 0 && !is_use {
                    return i + 1;
                }
            }
            ";" if depth == 0 => return i + 1,
            _ => {}
        }
        i += 1;
    }
    i
}

/// Where the bracketed group that opens at `i` closes (exclusive).
fn balanced_end(t: &[String], mut i: usize) -> usize {
    let mut depth = 0usize;
    while i < t.len() {
        match t[i].as_str() {
            "(" | "[" | "{" => depth += 1,
            ")" | "]" | "}" => {
                depth = depth.saturating_sub(1);
                if depth == 0 {
                    return i + 1;
                }
            }
            _ => {}
        }
        i += 1;
    }
    i
}

/// The tokens outside `#[cfg(test)]` items: tests may reach anywhere.
fn without_tests(t: &[String]) -> Vec<String> {
    const CFG_TEST: [&str; 7] = ["#", "[", "cfg", "(", "test", ")", "]"];
    let mut out = Vec::new();
    let mut i = 0;
    while i < t.len() {
        if t.len() - i >= CFG_TEST.len() && t[i..i + CFG_TEST.len()].iter().eq(CFG_TEST.iter()) {
            i = item_end(t, i + CFG_TEST.len());
        } else {
            out.push(t[i].clone());
            i += 1;
        }
    }
    out
}

/// One leaf of a use tree or a path expression: its segments (`*` last for a glob) and the
/// name it binds in a `use`.
struct Leaf {
    path: Vec<String>,
    name: String,
}

fn is_ident(x: &str) -> bool {
    x.chars().all(|c| c.is_alphanumeric() || c == '_') && !x.is_empty()
}

/// Parses the use tree (or path) at `i` under `prefix` into `out`; returns where it ends.
fn use_tree(t: &[String], mut i: usize, prefix: &[String], out: &mut Vec<Leaf>) -> usize {
    let mut path = prefix.to_vec();
    loop {
        match t.get(i).map(String::as_str) {
            Some("{") => {
                i += 1;
                while t.get(i).is_some_and(|x| x != "}") {
                    i = use_tree(t, i, &path, out);
                    if t.get(i).is_some_and(|x| x == ",") {
                        i += 1;
                    }
                }
                return i + 1;
            }
            Some("*") => {
                path.push("*".to_owned());
                out.push(Leaf {
                    path,
                    name: "*".to_owned(),
                });
                return i + 1;
            }
            Some("self") if path.len() == prefix.len() && !prefix.is_empty() => i += 1,
            Some(x) if is_ident(x) => {
                path.push(x.to_owned());
                i += 1;
            }
            _ => {
                if path.len() > prefix.len() {
                    let name = path.last().cloned().unwrap_or_default();
                    out.push(Leaf { path, name });
                }
                return i;
            }
        }
        if t.get(i).is_some_and(|x| x == "::") {
            i += 1;
            continue;
        }
        let mut name = path.last().cloned().unwrap_or_default();
        if t.get(i).is_some_and(|x| x == "as") {
            name = t.get(i + 1).cloned().unwrap_or_default();
            i += 2;
        }
        out.push(Leaf { path, name });
        return i;
    }
}

/// A module's path from its crate's root (`[]` for the root itself).
type ModulePath = Vec<String>;

/// One file of a crate: where it is and the tokens of its code outside tests.
struct Module {
    file: PathBuf,
    tokens: Vec<String>,
}

/// The directory that holds the files of the modules `file` declares.
fn children_dir(file: &Path) -> PathBuf {
    let dir = file.parent().expect("a file has a directory");
    match file.file_stem().and_then(|s| s.to_str()) {
        Some("lib" | "main" | "mod") => dir.to_path_buf(),
        Some(stem) => dir.join(stem),
        None => unreachable!("a .rs file has a stem"),
    }
}

/// The files of the crate whose root is `root`, by their module paths: found from the
/// root through `mod name;` declarations outside tests, as the compiler finds them.
fn crate_modules(root: &Path) -> BTreeMap<ModulePath, Module> {
    let mut modules = BTreeMap::new();
    let mut todo = vec![(Vec::new(), root.to_path_buf())];
    while let Some((path, file)) = todo.pop() {
        let tokens = without_tests(&tokens(&code_of(&read(&file))));
        for w in tokens.windows(3) {
            if w[0] == "mod" && is_ident(&w[1]) && w[2] == ";" {
                let dir = children_dir(&file);
                let flat = dir.join(format!("{}.rs", w[1]));
                let child = if flat.exists() {
                    flat
                } else {
                    dir.join(&w[1]).join("mod.rs")
                };
                let mut child_path = path.clone();
                child_path.push(w[1].clone());
                todo.push((child_path, child));
            }
        }
        modules.insert(path, Module { file, tokens });
    }
    modules
}

/// The `crate::` and `super::` paths in tokens, in `use` items or in code (not the
/// `pub(crate)`, `pub(super)` or `pub(in crate::x)` of a visibility).
fn crate_paths(t: &[String]) -> Vec<Leaf> {
    let mut leaves = Vec::new();
    let mut i = 0;
    while i < t.len() {
        let after = |x: &str| i > 0 && t[i - 1] == x;
        let starts = (t[i] == "crate" || t[i] == "super")
            && t.get(i + 1).is_some_and(|x| x == "::")
            && !after("::")
            && !after("in");
        if starts {
            i = use_tree(t, i, &[], &mut leaves);
        } else {
            i += 1;
        }
    }
    leaves
}

/// The leaves of the `use` items at the top level of a module's tokens.
fn top_level_uses(t: &[String]) -> Vec<Leaf> {
    let mut leaves = Vec::new();
    let (mut depth, mut i) = (0i64, 0);
    while i < t.len() {
        match t[i].as_str() {
            "{" => depth += 1,
            "}" => depth -= 1,
            "use" if depth == 0 => {
                i = use_tree(t, i + 1, &[], &mut leaves);
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    leaves
}

/// Per module, the modules it uses, each with one path that shows it.
type Graph = BTreeMap<ModulePath, BTreeMap<ModulePath, String>>;

/// One crate's files and what each binds with `use`, to follow re-exports to their source.
struct Crate {
    modules: BTreeMap<ModulePath, Module>,
    /// Per module, the names its top-level `use`s bind, to the absolute paths they name.
    uses: BTreeMap<ModulePath, BTreeMap<String, ModulePath>>,
    /// Per module, the modules of this crate it glob-imports.
    globs: BTreeMap<ModulePath, Vec<ModulePath>>,
}

/// The absolute path (from the crate root) of `path` written in module `at`, or `None`
/// when it leaves the crate. A plain first segment counts only as a child module of `at`
/// (otherwise it is an extern crate or an imported name).
fn absolute(at: &[String], path: &[String], crate_: &Crate) -> Option<ModulePath> {
    let mut base = at.to_vec();
    let mut rest = path;
    match path.first()?.as_str() {
        "crate" => {
            base.clear();
            rest = &path[1..];
        }
        "self" => rest = &path[1..],
        "super" => {
            while rest.first().is_some_and(|x| x == "super") {
                base.pop()?;
                rest = &rest[1..];
            }
        }
        first => {
            let mut child = at.to_vec();
            child.push(first.to_owned());
            if !crate_.modules.contains_key(&child) {
                return None;
            }
        }
    }
    base.extend(rest.iter().cloned());
    Some(base)
}

/// Keywords that define a named item (`macro_rules!` apart).
const ITEM_KEYWORDS: &[&str] = &[
    "fn", "struct", "enum", "union", "trait", "type", "const", "static", "mod",
];

impl Crate {
    fn new(root: &Path) -> Self {
        let mut crate_ = Crate {
            modules: crate_modules(root),
            uses: BTreeMap::new(),
            globs: BTreeMap::new(),
        };
        for (at, module) in &crate_.modules {
            let mut uses = BTreeMap::new();
            let mut globs = Vec::new();
            for leaf in top_level_uses(&module.tokens) {
                let Some(target) = absolute(at, &leaf.path, &crate_) else {
                    continue;
                };
                if leaf.name == "*" {
                    let target = target[..target.len() - 1].to_vec();
                    if crate_.modules.contains_key(&target) {
                        globs.push(target);
                    }
                } else if leaf.name != "_" {
                    uses.insert(leaf.name, target);
                }
            }
            crate_.uses.insert(at.clone(), uses);
            crate_.globs.insert(at.clone(), globs);
        }
        crate_
    }

    /// Whether `module` defines or imports `name`.
    fn binds(&self, module: &[String], name: &str) -> bool {
        self.uses[module].contains_key(name)
            || self.modules[module].tokens.windows(3).any(|w| {
                (ITEM_KEYWORDS.contains(&w[0].as_str()) && w[1] == name)
                    || (w[0] == "macro_rules" && w[2] == name)
            })
    }

    /// The module that defines what an absolute path names: its longest module prefix,
    /// with names that module imports (re-exports) followed to their source.
    fn resolve(&self, path: &[String]) -> ModulePath {
        let mut path = path.to_vec();
        let mut module = Vec::new();
        for _ in 0..16 {
            let n = (0..=path.len())
                .rev()
                .find(|&n| self.modules.contains_key(&path[..n]))
                .expect("the root is a module");
            module = path[..n].to_vec();
            let Some(next) = path.get(n).filter(|x| *x != "*") else {
                break;
            };
            let imported = self.uses[&module].get(next).filter(|to| **to != path[..=n]);
            let globbed = || {
                let globs = &self.globs[&module];
                let by_name = globs.iter().find(|g| self.binds(g, next));
                by_name.or(if globs.len() == 1 {
                    globs.first()
                } else {
                    None
                })
            };
            let source = match imported {
                Some(to) => to.clone(),
                None if self.binds(&module, next) => break,
                None => match globbed() {
                    Some(g) => g.iter().chain(std::iter::once(next)).cloned().collect(),
                    None => break,
                },
            };
            path = source
                .into_iter()
                .chain(path[n + 1..].iter().cloned())
                .collect();
        }
        module
    }

    /// The modules each module names through `crate::` and `super::` paths, with one such
    /// path each. A module's own children are left out: declaring them is not using them.
    fn edges(&self) -> Graph {
        let mut edges = BTreeMap::new();
        for (at, module) in &self.modules {
            let named: &mut BTreeMap<ModulePath, String> = edges.entry(at.clone()).or_default();
            for leaf in crate_paths(&module.tokens) {
                let Some(path) = absolute(at, &leaf.path, self) else {
                    continue;
                };
                let to = self.resolve(&path);
                let own_child = to.len() == at.len() + 1 && to.starts_with(at);
                if to != *at && !own_child {
                    named.entry(to).or_insert_with(|| leaf.path.join("::"));
                }
            }
        }
        edges
    }
}

/// Every circle a depth-first search of `graph` meets, each starting at its least module.
fn circles(graph: &Graph) -> BTreeSet<Vec<ModulePath>> {
    fn visit<'g>(
        at: &'g ModulePath,
        graph: &'g Graph,
        done: &mut BTreeSet<&'g ModulePath>,
        stack: &mut Vec<&'g ModulePath>,
        found: &mut BTreeSet<Vec<ModulePath>>,
    ) {
        stack.push(at);
        for to in graph.get(at).into_iter().flat_map(BTreeMap::keys) {
            if let Some(start) = stack.iter().position(|m| *m == to) {
                let mut circle: Vec<ModulePath> =
                    stack[start..].iter().map(|m| (*m).clone()).collect();
                let least = (0..circle.len()).min_by_key(|&k| &circle[k]).unwrap_or(0);
                circle.rotate_left(least);
                found.insert(circle);
            } else if !done.contains(to) {
                visit(to, graph, done, stack, found);
            }
        }
        stack.pop();
        done.insert(at);
    }
    let mut found = BTreeSet::new();
    let mut done = BTreeSet::new();
    for at in graph.keys() {
        if !done.contains(at) {
            visit(at, graph, &mut done, &mut Vec::new(), &mut found);
        }
    }
    found
}

/// A member's crate roots: its library, its binary and `src/bin/*.rs`.
fn crate_roots(member: &Path) -> Vec<PathBuf> {
    let src = member.join("src");
    let mut roots: Vec<PathBuf> = ["lib.rs", "main.rs"]
        .iter()
        .map(|f| src.join(f))
        .filter(|f| f.exists())
        .collect();
    let bins = fs::read_dir(src.join("bin")).into_iter().flatten();
    roots.extend(
        bins.map(|e| e.expect("a directory entry").path())
            .filter(|p| p.extension().is_some_and(|e| e == "rs") || p.join("main.rs").exists()),
    );
    roots.iter_mut().for_each(|p| {
        if p.is_dir() {
            *p = p.join("main.rs");
        }
    });
    roots
}

/// The reader itself: a path in a comment, a string or a test module is no use, and a use
/// tree counts every leaf, so that a wrong reader cannot pass the rules by seeing nothing.
#[test]
fn the_path_reader_sees_every_crate_path_of_the_code_and_only_those() {
    let source = r#"
use crate::{a::{self, B as C}, d::*};
use super::e;
pub(crate) fn f<'a>(c: char, s: &'a str) -> bool {
    // crate::in_a_comment::X
    c == '"' && s != "crate::in_a_string::X" && crate::g::h::<u8>() /* crate::i::X */
}
#[cfg(test)]
mod tests {
    use crate::test_only::X;
}
pub(in crate::j) struct K;
"#;
    let tokens = without_tests(&tokens(&code_of(source)));
    let paths: Vec<String> = crate_paths(&tokens)
        .iter()
        .map(|leaf| format!("{} as {}", leaf.path.join("::"), leaf.name))
        .collect();
    let expected = [
        "crate::a as a",
        "crate::a::B as C",
        "crate::d::* as *",
        "super::e as e",
        "crate::g::h as h",
    ];
    assert_eq!(paths, expected);
}

/// A circle between files makes none of them readable or testable alone, and is the
/// first step to a crate that can only be split by rewriting it.
#[test]
fn no_crate_has_an_import_circle_between_its_files() {
    let mut report = Vec::new();
    for member in members() {
        for root in crate_roots(&workspace_root().join(&member)) {
            let crate_ = Crate::new(&root);
            let edges = crate_.edges();
            for circle in circles(&edges) {
                let mut line = shown(&crate_.modules[&circle[0]].file);
                for (k, from) in circle.iter().enumerate() {
                    let to = &circle[(k + 1) % circle.len()];
                    let why = &edges[from][to];
                    line += &format!(" -> ({why}) {}", shown(&crate_.modules[to].file));
                }
                report.push(line);
            }
        }
    }
    assert!(
        report.is_empty(),
        "import circles between the files of a crate:\n{}",
        report.join("\n")
    );
}

/// Lines of `source` before its first `#[cfg(test)]`: the library part of the file.
fn library_lines(source: &str) -> usize {
    source
        .lines()
        .position(|l| l.trim_start().starts_with("#[cfg(test)]"))
        .unwrap_or_else(|| source.lines().count())
}

/// A file is read at once; past this length it holds more than one idea (the tests below
/// it do not count: they grow with the cases).
#[test]
fn no_library_file_is_longer_than_600_lines_before_its_tests() {
    let mut report = Vec::new();
    for member in members() {
        for file in rust_files(&workspace_root().join(&member).join("src")) {
            let lines = library_lines(&read(&file));
            if lines > MAX_LIBRARY_LINES {
                report.push(format!("{}: {lines} lines", shown(&file)));
            }
        }
    }
    assert!(
        report.is_empty(),
        "library files longer than {MAX_LIBRARY_LINES} lines before #[cfg(test)]:\n{}",
        report.join("\n")
    );
}

/// Whether `text` names the directory `dir/` as a word (not inside `configs/dir/`).
fn names_directory(text: &str, dir: &str) -> bool {
    let word = format!("{dir}/");
    text.match_indices(&word).any(|(at, _)| {
        let before = text[..at].chars().next_back();
        !before.is_some_and(|c| c.is_alphanumeric() || "_-./".contains(c))
    })
}

/// The map of the tree in docs/ARCHITECTURE.md must not fall behind it: a new member is
/// added to the map with it.
#[test]
fn architecture_map_names_every_workspace_member() {
    let map = read(&workspace_root().join("docs/ARCHITECTURE.md"));
    let missing: Vec<String> = members()
        .into_iter()
        .filter(|m| m != ".")
        .filter(|m| !names_directory(&map, m.trim_end_matches('/')))
        .collect();
    assert!(
        missing.is_empty(),
        "docs/ARCHITECTURE.md does not name these workspace members: {}",
        missing
            .iter()
            .map(|m| format!("{m}/"))
            .collect::<Vec<_>>()
            .join(", ")
    );
}

/// The packages a manifest's `[dependencies]` (also per target) name, renames resolved;
/// dev-dependencies are free.
fn dependencies(manifest: &toml::Table) -> BTreeSet<String> {
    let mut tables: Vec<&toml::Table> = manifest
        .get("dependencies")
        .and_then(toml::Value::as_table)
        .into_iter()
        .collect();
    let targets = manifest.get("target").and_then(toml::Value::as_table);
    for target in targets.into_iter().flat_map(toml::Table::values) {
        tables.extend(target.get("dependencies").and_then(toml::Value::as_table));
    }
    let package = |key: &String, value: &toml::Value| {
        let renamed = value.get("package").and_then(toml::Value::as_str);
        renamed.map_or_else(|| key.clone(), str::to_owned)
    };
    tables
        .into_iter()
        .flat_map(|t| t.iter().map(|(k, v)| package(k, v)))
        .collect()
}

/// The dependency direction of docs/ARCHITECTURE.md, so that a shortcut between layers is
/// a failing test rather than a review comment.
#[test]
fn members_depend_only_on_the_crates_the_architecture_allows() {
    let mut by_name = BTreeMap::new();
    for member in members() {
        let manifest = manifest(&workspace_root().join(&member));
        by_name.insert(package_name(&manifest), dependencies(&manifest));
    }
    let mut report = Vec::new();
    for (name, allowed) in DEPENDENCY_RULES {
        let Some(deps) = by_name.get(*name) else {
            report.push(format!("{name}: a rule names it, no such member"));
            continue;
        };
        let (Allowed::Only(named) | Allowed::Not(named)) = allowed;
        for unknown in named.iter().filter(|n| !by_name.contains_key(**n)) {
            report.push(format!("{name}: its rule names {unknown}, no such member"));
        }
        for dep in deps.iter().filter(|d| d.starts_with("tandem-")) {
            let ok = match allowed {
                Allowed::Only(only) => only.contains(&dep.as_str()),
                Allowed::Not(not) => !not.contains(&dep.as_str()),
            };
            if !ok {
                report.push(format!("{name} depends on {dep}"));
            }
        }
    }
    let root_package = package_name(&manifest(workspace_root()));
    for (name, deps) in &by_name {
        if name == TRANSPORT_OWNER || *name == root_package {
            continue;
        }
        for dep in deps.iter().filter(|d| TRANSPORT.contains(&d.as_str())) {
            report.push(format!(
                "{name} depends on {dep} (only {TRANSPORT_OWNER} may)"
            ));
        }
    }
    assert!(
        report.is_empty(),
        "dependencies against the architecture:\n{}",
        report.join("\n")
    );
}
