#!/usr/bin/env python3
"""Import cycles between the top-level modules of each crate, and crates that depend on the
root (CLI) package. Exit status 1 if there is either.

    scripts/module-cycles.py [--verbose] [--baseline FILE]

With --baseline, a cycle is accepted when its modules are a subset of one line of FILE
(`crate: a b c`, the known cycles still to be taken apart); any other cycle fails. CI runs it
with scripts/module-cycles.baseline, so cycles can only shrink.

A module's dependencies are the other top-level modules of its crate that its files name
through `crate::` paths (in `use` declarations, grouped ones included, and in expressions).
Test code (files named tests.rs or under tests/, and everything after a `#[cfg(test)]` line)
and the crate root (lib.rs / main.rs: it declares the modules and re-exports them) are left
out, as are the submodules of a feature folder among themselves: `jobs/replay.rs` and
`jobs/mod.rs` are both the module `jobs`.
"""
import json
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
VERBOSE = "--verbose" in sys.argv
BASELINE = {}
if "--baseline" in sys.argv:
    for line in (ROOT / sys.argv[sys.argv.index("--baseline") + 1]).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            crate, mods = line.split(":", 1)
            BASELINE.setdefault(crate.strip(), []).append(set(mods.split()))


def crate_dirs():
    meta = json.loads(subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps"],
        cwd=ROOT, check=True, capture_output=True, text=True).stdout)
    return meta


def production_text(path):
    text = path.read_text()
    i = text.find("#[cfg(test)]")
    return text if i < 0 else text[:i]


def crate_paths(text):
    """Every `crate::a::b` path the text names, as the first segment after `crate::`, plus
    the members of grouped imports `use crate::{a::X, b::{Y, Z}}`."""
    text = re.sub(r"//[^\n]*", "", text)
    out = set()
    for m in re.finditer(r"\bcrate::(\{)?", text):
        if m.group(1):
            depth, j = 1, m.end()
            while depth and j < len(text):
                depth += {"{": 1, "}": -1}.get(text[j], 0)
                j += 1
            group = text[m.end():j - 1]
            # top-level members of the group: split on commas at depth 0
            depth, cur, parts = 0, "", []
            for ch in group:
                if ch == "{":
                    depth += 1
                elif ch == "}":
                    depth -= 1
                if ch == "," and depth == 0:
                    parts.append(cur)
                    cur = ""
                else:
                    cur += ch
            parts.append(cur)
            for p in parts:
                seg = re.match(r"\s*([A-Za-z_][A-Za-z0-9_]*)", p)
                if seg:
                    out.add(seg.group(1))
        else:
            seg = re.match(r"([A-Za-z_][A-Za-z0-9_]*)", text[m.end():])
            if seg:
                out.add(seg.group(1))
    return out


def sccs(graph):
    index, low, stack, on, res, n = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = n[0]
        n[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            res.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in list(graph):
        if v not in index:
            visit(v)
    return res


def main():
    meta = crate_dirs()
    failed = False
    root_manifest = (ROOT / "Cargo.toml").resolve()
    root_pkgs = [p for p in meta["packages"] if pathlib.Path(p["manifest_path"]).resolve() == root_manifest]
    root_names = {p["name"] for p in root_pkgs}
    for p in meta["packages"]:
        for d in p["dependencies"]:
            if d["name"] in root_names:
                print(f"{p['name']} depends on the root package {d['name']} ({d['kind'] or 'normal'})")
                failed = True
    for p in meta["packages"]:
        for t in p["targets"]:
            if not set(t["kind"]) & {"lib", "bin"}:
                continue
            src_root = pathlib.Path(t["src_path"])
            src = src_root.parent
            graph = {}
            for f in sorted(src.rglob("*.rs")):
                rel = f.relative_to(src)
                if f == src_root or rel.parts[0] in ("bin",) or f.name == "tests.rs" or "tests" in rel.parts[:-1]:
                    continue
                if t["kind"] == ["lib"] and f.name == "main.rs" and len(rel.parts) == 1:
                    continue
                module = rel.parts[0][:-3] if len(rel.parts) == 1 else rel.parts[0]
                deps = {d for d in crate_paths(production_text(f)) if d != module}
                graph.setdefault(module, set()).update(deps)
            mods = set(graph)
            for m in graph:
                graph[m] = {d for d in graph[m] if d in mods}
            if VERBOSE:
                for m in sorted(graph):
                    print(f"{p['name']}::{m} -> {', '.join(sorted(graph[m])) or '-'}")
            for comp in sccs(graph):
                if len(comp) > 1:
                    known = any(set(comp) <= b for b in BASELINE.get(p["name"], []))
                    print(f"{p['name']} ({t['name']}): import cycle among {{{', '.join(comp)}}}"
                          + (" (known, in the baseline)" if known else ""))
                    failed |= not known
    if not failed:
        print("no new import cycles between modules, no crate depends on the root package")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
