//! The repository documents its own method: no tracked file points to notes that live
//! outside it (the method is `docs/method.md`, the toolchain `docs/toolchain.md`), and every
//! relative Markdown link in README.md, docs/ and data/ leads to a file that exists.

use std::path::{Component, Path, PathBuf};
use std::process::Command;

/// The repository root (this crate is `tests/` inside it).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Paths (relative to the root, `/`-separated) that are never scanned: data, build
/// outputs, virtual environments and npm packages.
fn skipped(rel: &str) -> bool {
    rel.starts_with("data/")
        || rel
            .split('/')
            .any(|c| c == "target" || c == "node_modules" || c.starts_with(".venv"))
}

/// The tracked files (`git ls-files`), or, without git, every file under the root except
/// the usual untracked places.
fn repo_files(root: &Path) -> Vec<String> {
    let git = Command::new("git")
        .arg("-C")
        .arg(root)
        .args(["ls-files", "-z"])
        .output();
    if let Ok(out) = git {
        if out.status.success() {
            return String::from_utf8_lossy(&out.stdout)
                .split('\0')
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect();
        }
    }
    let mut files = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(root.join(&dir)) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let rel = dir.join(&name);
            let Ok(ft) = e.file_type() else { continue };
            if ft.is_dir() {
                if !matches!(
                    name.as_str(),
                    ".git" | "target" | "node_modules" | "pkg" | "runs" | "dist"
                ) && !name.starts_with(".venv")
                {
                    stack.push(rel);
                }
            } else if ft.is_file() {
                files.push(rel.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    files.sort();
    files
}

/// The file as text, or `None` for binaries (a NUL byte, or not UTF-8) and missing files.
fn text(path: &Path) -> Option<String> {
    const BINARY: [&str; 8] = [".png", ".ttf", ".hdf5", ".h5", ".safetensors", ".wasm", ".zip", ".gz"];
    let name = path.to_string_lossy();
    if BINARY.iter().any(|ext| name.ends_with(ext)) {
        return None;
    }
    let bytes = std::fs::read(path).ok()?;
    if bytes[..bytes.len().min(8000)].contains(&0) {
        return None;
    }
    String::from_utf8(bytes).ok()
}

/// `rel` joined onto the directory `base` (both relative to the root), lexically; `None`
/// when it climbs out of the repository.
fn resolve(base: &Path, rel: &str) -> Option<PathBuf> {
    let mut out: Vec<Component> = Vec::new();
    let start = if let Some(abs) = rel.strip_prefix('/') {
        Path::new(abs).to_path_buf()
    } else {
        base.join(rel)
    };
    for c in start.components() {
        match c {
            Component::ParentDir => {
                out.pop()?;
            }
            Component::CurDir => {}
            Component::Normal(_) => out.push(c),
            _ => return None,
        }
    }
    Some(out.iter().collect())
}

fn is_word_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Characters that end a path written in prose, code or a link.
fn ends_path(c: char) -> bool {
    c.is_whitespace() || "()[]<>\"'`,;:#*|".contains(c)
}

/// Every reference in `line` (of the file `rel`) to the old out-of-repository notes: the
/// spec as a word, the toolchain notes' file name, and a path into the `shared` folder
/// beside the checkout: a parent-relative path to `shared/` that leaves the repository or
/// does not exist (the core crate's own folder, reached from `docs/`, is fine).
fn outside_refs(root: &Path, rel: &str, line: &str) -> Vec<String> {
    let spec = concat!("SP", "EC");
    let toolchain = concat!("TOOL", "CHAIN.md");
    let sibling = concat!("..", "/shared/");
    let mut found = Vec::new();
    for (i, _) in line.match_indices(spec) {
        let before = line[..i].chars().next_back();
        let after = line[i + spec.len()..].chars().next();
        if !before.is_some_and(is_word_char) && !after.is_some_and(is_word_char) {
            found.push(format!("`{spec}`"));
        }
    }
    if line.contains(toolchain) {
        found.push(format!("`{toolchain}`"));
    }
    let base = Path::new(rel).parent().unwrap_or(Path::new(""));
    for (i, _) in line.match_indices(sibling) {
        let start = line[..i]
            .rfind(ends_path)
            .map_or(0, |k| k + line[k..].chars().next().unwrap().len_utf8());
        let end = line[i..].find(ends_path).map_or(line.len(), |k| i + k);
        let path = &line[start..end];
        let inside = !path.starts_with('/') && resolve(base, path).is_some_and(|p| root.join(p).exists());
        if !inside {
            found.push(format!("`{path}` (outside the repository)"));
        }
    }
    found
}

#[test]
fn no_references_outside_the_repository() {
    let t0 = std::time::Instant::now();
    let root = root();
    let mut hits = Vec::new();
    let mut scanned = 0;
    for rel in repo_files(&root) {
        if skipped(&rel) {
            continue;
        }
        let Some(body) = text(&root.join(&rel)) else {
            continue;
        };
        scanned += 1;
        for (n, line) in body.lines().enumerate() {
            for what in outside_refs(&root, &rel, line) {
                hits.push(format!("{rel}:{}: {what}: {}", n + 1, line.trim()));
            }
        }
    }
    assert!(scanned > 50, "only {scanned} text files found under {}", root.display());
    assert!(
        hits.is_empty(),
        "{} references to notes outside the repository (cite docs/method.md §n or docs/toolchain.md instead):\n{}",
        hits.len(),
        hits.join("\n")
    );
    assert!(t0.elapsed().as_secs_f64() < 5.0, "the scan took {:?}", t0.elapsed());
}

/// The targets of the inline links `[text](target)` of a Markdown line, outside code spans.
fn link_targets(line: &str) -> Vec<String> {
    let prose: String = line.split('`').step_by(2).collect::<Vec<_>>().join(" ");
    let mut out = Vec::new();
    let mut rest = prose.as_str();
    while let Some(i) = rest.find("](") {
        let tail = &rest[i + 2..];
        let end = tail.find(')').unwrap_or(tail.len());
        let target = tail[..end].trim();
        // `[text](path "title")`: the path is the first word
        let target = target.split_whitespace().next().unwrap_or("");
        out.push(target.trim_start_matches('<').trim_end_matches('>').to_string());
        rest = &tail[end.min(tail.len())..];
    }
    out
}

#[test]
fn markdown_links_resolve() {
    let root = root();
    let mut broken = Vec::new();
    let mut links = 0;
    for rel in repo_files(&root) {
        let is_doc = rel == "README.md" || rel.starts_with("docs/") || rel.starts_with("data/");
        if !is_doc || !rel.ends_with(".md") {
            continue;
        }
        let Some(body) = text(&root.join(&rel)) else {
            continue;
        };
        let base = Path::new(&rel).parent().unwrap_or(Path::new("")).to_path_buf();
        let mut fenced = false;
        for (n, line) in body.lines().enumerate() {
            if line.trim_start().starts_with("```") {
                fenced = !fenced;
                continue;
            }
            if fenced {
                continue;
            }
            for target in link_targets(line) {
                let lower = target.to_ascii_lowercase();
                if target.is_empty()
                    || target.starts_with('#')
                    || lower.starts_with("http://")
                    || lower.starts_with("https://")
                    || lower.starts_with("mailto:")
                {
                    continue;
                }
                links += 1;
                let path = target.split(['#', '?']).next().unwrap_or("");
                let ok = resolve(&base, path).is_some_and(|p| root.join(p).exists());
                if !ok {
                    broken.push(format!("{rel}:{}: ({target})", n + 1));
                }
            }
        }
    }
    assert!(links > 10, "only {links} relative links found: is the parser broken?");
    assert!(
        broken.is_empty(),
        "{} relative Markdown links lead nowhere:\n{}",
        broken.len(),
        broken.join("\n")
    );
}

#[test]
fn the_checks_see_what_they_should() {
    let root = root();
    let spec = concat!("SP", "EC");
    let refs = |rel: &str, line: &str| outside_refs(&root, rel, line).len();
    assert_eq!(refs("x.rs", &format!("// ({spec} §3)")), 1);
    assert_eq!(refs("x.rs", &format!("// see {spec}.md")), 1);
    assert_eq!(refs("x.rs", "// SPECIAL, spectral, env_spec"), 0);
    assert_eq!(refs("x.rs", concat!("// (TOOL", "CHAIN.md)")), 1);
    assert_eq!(refs("README.md", concat!("[m](..", "/shared/SPEC_X.md)")), 1);
    assert_eq!(
        refs("docs/models.md", concat!("[d](..", "/shared/src/model/dynamics.rs)")),
        0
    );
    assert_eq!(refs("docs/models.md", concat!("[d](..", "/shared/src/missing.rs)")), 1);
    assert_eq!(refs("x.md", concat!("/work/..", "/shared/src")), 1);
    assert_eq!(
        link_targets("a [x](docs/method.md#3-the-learners) b ![i](img/a.png \"t\") `[c](no)`"),
        vec!["docs/method.md#3-the-learners", "img/a.png"]
    );
    assert_eq!(
        resolve(Path::new("docs"), concat!("..", "/shared/src")),
        Some(PathBuf::from("shared/src"))
    );
    assert_eq!(resolve(Path::new(""), "../x"), None);
}
