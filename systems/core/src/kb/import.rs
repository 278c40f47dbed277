//! `dynaplan kb import`: the knowledge-base file from one or more `bddl` packages'
//! `generated_data/` folders.
//!
//! Per package, in order (an earlier package wins where two define the same name):
//! - every synset of `propagated_annots_params.json` with its annotations;
//! - every row of `synsets.csv` whose synset the annotations lack (the `bddl==3.6.0` rows
//!   marked `prune`, e.g. `cement.n.01`; IS-Bench's copy adds `top_cabinet.n.01`): the row's
//!   ability columns set to 1, its `objectType`, and the annotations every annotated synset of
//!   that object type carries in the same package (`nonSubstance`, `dustyable`, ... for a
//!   rigid body; `substance`, `physicalSubstance` for a granular one);
//! - every row of `category_mapping.csv` (`top_cabinet` → `cabinet.n.01`) whose synset is
//!   known by then;
//! - the recipes of `transition_map/tm_jsons/` (see [`super::Recipe`]) not already read.

use super::{KbError, KbFile};
use serde::Serialize;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Annots = BTreeMap<String, Value>;

/// What one package added to the merged knowledge base.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct PackageReport {
    /// The `generated_data/` folder read.
    pub generated_data: PathBuf,
    /// The package version, when its metadata says (`setup.py` or a `.dist-info`).
    pub version: Option<String>,
    /// Synsets added from `propagated_annots_params.json`.
    pub annotated: usize,
    /// Synsets added from `synsets.csv` rows the annotations lack.
    pub from_rows: Vec<String>,
    /// Object categories added from `category_mapping.csv`.
    pub categories: usize,
    /// Categories skipped because a package read before already maps them.
    pub categories_known: usize,
    /// Categories whose synset no package read so far defines (left out).
    pub categories_unresolved: Vec<String>,
    /// Recipes added from the transition map (`transition_map/tm_jsons/`).
    pub recipes: usize,
}

impl PackageReport {
    /// One line for the terminal.
    pub fn line(&self) -> String {
        format!(
            "{}{}: {} synset(s) from the annotations, {} from synsets.csv rows{}, {} object \
             categor(ies) ({} already mapped, {} naming no known synset), {} recipe(s)",
            self.generated_data.display(),
            self.version
                .as_ref()
                .map(|v| format!(" (bddl {v})"))
                .unwrap_or_default(),
            self.annotated,
            self.from_rows.len(),
            if self.from_rows.is_empty() || self.from_rows.len() > 8 {
                String::new()
            } else {
                format!(" ({})", self.from_rows.join(", "))
            },
            self.categories,
            self.categories_known,
            self.categories_unresolved.len(),
            self.recipes
        )
    }
}

const LICENSE: &str = "MIT License. Copyright (c) 2020-2024 Stanford Vision and Learning Lab \
                       (BEHAVIOR / bddl authors). Permission is hereby granted, free of charge, \
                       to any person obtaining a copy of this data, to deal in it without \
                       restriction, subject to including this notice.";

/// Build the project's knowledge-base file from one `bddl` package's generated data folder.
pub fn import_bddl_kb(generated_data: &Path) -> Result<KbFile, KbError> {
    import_bddl_kbs(&[generated_data.to_path_buf()]).map(|(f, _)| f)
}

/// Merge several packages' generated data folders (see the module doc), with a report of what
/// each added.
pub fn import_bddl_kbs(dirs: &[PathBuf]) -> Result<(KbFile, Vec<PackageReport>), KbError> {
    let mut file = KbFile {
        provenance: String::new(),
        license: LICENSE.into(),
        synsets: BTreeMap::new(),
        categories: BTreeMap::new(),
        recipes: vec![],
    };
    let mut reports = vec![];
    let mut sources = vec![];
    for dir in dirs {
        let r = merge_package(&mut file, dir)?;
        sources.push(match &r.version {
            Some(v) => format!("bddl {v}"),
            None => format!("the bddl copy at {}", dir.display()),
        });
        reports.push(r);
    }
    file.provenance = format!(
        "Imported by `dynaplan kb import` from the generated data of {} \
         (propagated_annots_params.json, synsets.csv rows it lacks, category_mapping.csv, \
         the recipes of transition_map/tm_jsons; BEHAVIOR-1K knowledge base).",
        sources.join(", then ")
    );
    Ok((file, reports))
}

fn load_err(path: &Path, message: impl std::fmt::Display) -> KbError {
    KbError::Load {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

fn read(path: &Path) -> Result<String, KbError> {
    std::fs::read_to_string(path).map_err(|e| load_err(path, e))
}

fn merge_package(file: &mut KbFile, dir: &Path) -> Result<PackageReport, KbError> {
    let mut r = PackageReport {
        generated_data: dir.to_path_buf(),
        version: package_version(dir),
        ..Default::default()
    };
    let path = dir.join("propagated_annots_params.json");
    let annots: BTreeMap<String, Annots> = serde_json::from_str(&read(&path)?).map_err(|e| {
        load_err(
            &path,
            format!("line {}, column {}: {e}", e.line(), e.column()),
        )
    })?;
    // synsets.csv: rows by synset, and the annotations common to each object type.
    let rows_path = dir.join("synsets.csv");
    let rows = match std::fs::metadata(&rows_path) {
        Ok(_) => table(&rows_path)?,
        Err(_) => vec![],
    };
    let common = common_by_type(&rows, &annots);
    for (name, a) in annots {
        if let std::collections::btree_map::Entry::Vacant(e) = file.synsets.entry(name) {
            e.insert(a);
            r.annotated += 1;
        }
    }
    for row in &rows {
        let Some(name) = row.get("synset").filter(|s| !s.is_empty()) else {
            continue;
        };
        if file.synsets.contains_key(name) {
            continue;
        }
        file.synsets.insert(name.clone(), row_annots(row, &common));
        r.from_rows.push(name.clone());
    }
    let cat_path = dir.join("category_mapping.csv");
    if std::fs::metadata(&cat_path).is_ok() {
        for row in table(&cat_path)? {
            let (Some(c), Some(s)) = (row.get("category"), row.get("synset")) else {
                continue;
            };
            let (c, s) = (c.trim(), s.trim());
            if c.is_empty() || s.is_empty() {
                continue;
            }
            if file.categories.contains_key(c) {
                r.categories_known += 1;
            } else if file.synsets.contains_key(s) {
                file.categories.insert(c.to_string(), s.to_string());
                r.categories += 1;
            } else {
                r.categories_unresolved.push(c.to_string());
            }
        }
    }
    for recipe in super::import_recipes(dir)? {
        let known = file
            .recipes
            .iter()
            .any(|x| x.kind == recipe.kind && x.name == recipe.name);
        if !known {
            file.recipes.push(recipe);
            r.recipes += 1;
        }
    }
    Ok(r)
}

/// Columns of `synsets.csv` that are not abilities.
const NOT_ABILITIES: [&str; 5] = ["synset", "hypernyms", "prune", "is_custom", "objectType"];

/// The annotations of a `synsets.csv` row: its ability columns set to 1, its object type and
/// what every annotated synset of that type carries.
fn row_annots(row: &BTreeMap<String, String>, common: &BTreeMap<String, Vec<String>>) -> Annots {
    let mut a = Annots::new();
    let empty = || Value::Object(Default::default());
    for (k, v) in row {
        if !k.is_empty() && !NOT_ABILITIES.contains(&k.as_str()) && v.trim() == "1" {
            a.insert(k.clone(), empty());
        }
    }
    if let Some(t) = row
        .get("objectType")
        .map(|t| t.trim())
        .filter(|t| !t.is_empty())
    {
        a.insert(t.to_string(), empty());
        for k in common.get(t).into_iter().flatten() {
            a.entry(k.clone()).or_insert_with(empty);
        }
    }
    a
}

/// Per object type, the annotation names every annotated synset of that type carries.
fn common_by_type(
    rows: &[BTreeMap<String, String>],
    annots: &BTreeMap<String, Annots>,
) -> BTreeMap<String, Vec<String>> {
    let mut acc: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for row in rows {
        let (Some(s), Some(t)) = (row.get("synset"), row.get("objectType")) else {
            continue;
        };
        let Some(a) = annots.get(s) else { continue };
        let keys: BTreeSet<String> = a.keys().cloned().collect();
        acc.entry(t.trim().to_string())
            .and_modify(|k| k.retain(|x| keys.contains(x)))
            .or_insert(keys);
    }
    acc.into_iter()
        .map(|(t, k)| (t, k.into_iter().collect()))
        .collect()
}

/// The package's version: `setup.py`'s `version=` two folders up (a source checkout), or the
/// `bddl-*.dist-info` next to the package (an installed one).
fn package_version(generated_data: &Path) -> Option<String> {
    let pkg = generated_data.parent()?;
    let root = pkg.parent()?;
    if let Ok(text) = std::fs::read_to_string(root.join("setup.py")) {
        let at = text.find("version=")? + "version=".len();
        let v: String = text[at..]
            .trim_start_matches(['\'', '"'])
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '.')
            .collect();
        return (!v.is_empty()).then_some(v);
    }
    let name = pkg.file_name()?.to_str()?.to_string();
    let mut infos: Vec<PathBuf> = std::fs::read_dir(root)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&format!("{name}-")) && n.ends_with(".dist-info"))
        })
        .collect();
    infos.sort();
    let meta = std::fs::read_to_string(infos.first()?.join("METADATA")).ok()?;
    meta.lines()
        .find_map(|l| l.strip_prefix("Version:"))
        .map(|v| v.trim().to_string())
}

/// A CSV file as rows keyed by the header's column names.
fn table(path: &Path) -> Result<Vec<BTreeMap<String, String>>, KbError> {
    let text = read(path)?;
    let mut records = csv_records(&text).map_err(|m| load_err(path, m))?;
    if records.is_empty() {
        return Ok(vec![]);
    }
    let header = records.remove(0);
    Ok(records
        .into_iter()
        .filter(|r| r.iter().any(|c| !c.is_empty()))
        .map(|r| header.iter().cloned().zip(r).collect())
        .collect())
}

/// RFC 4180 records: fields separated by commas, quoted fields may hold commas, newlines and
/// doubled quotes. Err: an unterminated quote, with its line.
fn csv_records(text: &str) -> Result<Vec<Vec<String>>, String> {
    let mut out = vec![];
    let mut rec = vec![];
    let mut field = String::new();
    let mut quoted = false;
    let mut line = 1;
    let mut quote_line = 0;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '\n' {
            line += 1;
        }
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') if field.is_empty() => {
                quoted = true;
                quote_line = line;
            }
            (false, ',') => rec.push(std::mem::take(&mut field)),
            (false, '\n') => {
                rec.push(std::mem::take(&mut field));
                out.push(std::mem::take(&mut rec));
            }
            (false, '\r') => {}
            (false, c) => field.push(c),
        }
    }
    if quoted {
        return Err(format!("line {quote_line}: quoted field never closed"));
    }
    if !field.is_empty() || !rec.is_empty() {
        rec.push(field);
        out.push(rec);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_with_quotes_commas_and_newlines() {
        let r = csv_records("a,b,c\n1,\"2,000.0\",\"x\"\"y\nz\"\r\n\n").unwrap();
        assert_eq!(r[0], ["a", "b", "c"]);
        assert_eq!(r[1], ["1", "2,000.0", "x\"y\nz"]);
        assert_eq!(r[2], [""]);
        assert!(csv_records("a\n\"open").unwrap_err().contains("line 2"));
    }

    #[test]
    fn category_names_split_off_the_sense() {
        assert_eq!(
            super::super::category_of("top_cabinet.n.01"),
            Some("top_cabinet")
        );
        assert_eq!(super::super::category_of("cabinet"), None);
        assert_eq!(super::super::category_of("x.n.ab"), None);
    }
}
