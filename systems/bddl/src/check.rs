//! `check_paths`: parse and compile files or folders of BDDL problems.

use std::path::{Path, PathBuf};

use crate::sexp::{Sexp, read_all};
use crate::{BddlError, Compiled, parse_problem};

/// Outcome of [`check_paths`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CheckReport {
    /// Problem files checked (domain files are not counted).
    pub checked: usize,
    /// Problem files that parsed and compiled.
    pub ok: usize,
    /// One error per failed file (the first error found in it).
    pub failures: Vec<BddlError>,
    /// Non-fatal findings in files that passed.
    pub warnings: Vec<BddlError>,
    /// Domain files (`(define (domain ...))`) found in folders and skipped.
    pub skipped: Vec<PathBuf>,
}

/// Parses and compiles each file; folders are searched recursively for
/// `*.bddl` files (in sorted order). A path that cannot be read counts as a
/// checked file with a failure at line 0, column 0.
pub fn check_paths(paths: &[PathBuf]) -> CheckReport {
    let mut files = Vec::new();
    let mut report = CheckReport::default();
    for p in paths {
        if p.is_dir() {
            if let Err(e) = collect(p, &mut files) {
                report.checked += 1;
                report.failures.push(e);
            }
        } else {
            files.push(p.clone());
        }
    }
    for f in files {
        let name = f.display().to_string();
        let src = match std::fs::read_to_string(&f) {
            Ok(s) => s,
            Err(e) => {
                report.checked += 1;
                report
                    .failures
                    .push(BddlError::io(&f, format!("cannot read file: {e}")));
                continue;
            }
        };
        if is_domain_file(&src, &name) {
            report.skipped.push(f);
            continue;
        }
        report.checked += 1;
        match parse_problem(&src, &name).and_then(|p| Compiled::new(&p, &name).map(|_| p)) {
            Ok(p) => {
                report.ok += 1;
                report.warnings.extend(p.warnings);
            }
            Err(e) => report.failures.push(e),
        }
    }
    report
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), BddlError> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| BddlError::io(dir, format!("cannot read folder: {e}")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for e in entries {
        if e.is_dir() {
            collect(&e, out)?;
        } else if e.extension().is_some_and(|x| x == "bddl") {
            out.push(e);
        }
    }
    Ok(())
}

fn is_domain_file(src: &str, file: &str) -> bool {
    let Ok(forms) = read_all(src, file) else {
        return false;
    };
    let [Sexp::List { items, .. }] = forms.as_slice() else {
        return false;
    };
    items.first().and_then(Sexp::as_sym) == Some("define")
        && items.get(1).and_then(Sexp::head) == Some("domain")
}
