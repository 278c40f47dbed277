#!/usr/bin/env python3
"""Lengths of the non-test Rust functions of the workspace, and CI's cap on them.

    scripts/fn-lengths.py [--top N] [--max M] [--over L] [--baseline FILE] [--write-baseline FILE]

A function's length is the number of lines from its `fn` keyword to the brace that closes its
body, found by brace depth after comments, string and char literals are blanked out. Test code
is left out: `tests/` folders, files named `tests.rs`, files declared as `#[cfg(test)] mod x;`
and items under `#[cfg(test)]`; so are `target/`, `fuzz/`, `benches/` and `train/`.

Without options it prints the `--top` (default 25) longest functions and the counts.

With `--baseline FILE` (CI: scripts/fn-lengths.baseline) it fails (exit status 1) when
- a function is longer than `--over` lines (default 100) and is not listed in FILE, or
- a listed function is longer than its recorded length (a baseline entry can only shrink), or
- a function is longer than `--max` lines (default 150) and not listed in FILE, or
- a listed function is gone or at most `--over` lines (take its line out: the list shrinks).
A FILE line is `path name lines` (the function named `name` in `path`, at most `lines` lines;
several functions of one name in a file share the entry and each must fit). `#` starts a
comment. `--write-baseline FILE` writes today's list.
"""
import argparse
import os
import re
import sys

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
SKIP_DIRS = {"target", "fuzz", "tests", "benches", ".git", "train", ".venv"}


def blank(text):
    """`text` with every character but newlines replaced by a space."""
    return re.sub(r"[^\n]", " ", text)


def strip(src):
    """The source with comments, string and char literals blanked out (newlines kept)."""
    out = []
    i, n = 0, len(src)
    while i < n:
        c = src[i]
        if src.startswith("//", i):
            j = src.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
            continue
        if src.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if src.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif src.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append(blank(src[i:j]))
            i = j
            continue
        raw = re.match(r'b?r(#*)"', src[i:i + 10])
        if raw and (i == 0 or not (src[i - 1].isalnum() or src[i - 1] == "_")):
            end = '"' + raw.group(1)
            j = src.find(end, i + raw.end())
            j = n if j < 0 else j + len(end)
            out.append(blank(src[i:j]))
            i = j
            continue
        if c == '"':
            j = i + 1
            while j < n and src[j] != '"':
                j += 2 if src[j] == "\\" else 1
            j += 1
            out.append(blank(src[i:j]))
            i = j
            continue
        if c == "'":
            ch = re.match(r"'(\\.[^']*|[^\\'])'", src[i:i + 12])
            if ch:
                out.append(" " * ch.end())
                i += ch.end()
                continue
        out.append(c)
        i += 1
    return "".join(out)


def test_module_files(path, text):
    """The files of the `#[cfg(test)] mod x;` declarations in `path`."""
    d, base = os.path.dirname(path), os.path.basename(path)
    sub = d if base in ("lib.rs", "main.rs", "mod.rs") else os.path.join(d, base[:-3])
    found = set()
    pat = r"#\[cfg\(test\)\]\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+(\w+)\s*;"
    for m in re.finditer(pat, text):
        found.add(os.path.normpath(os.path.join(sub, m.group(1) + ".rs")))
        found.add(os.path.normpath(os.path.join(sub, m.group(1), "mod.rs")))
    return found


def closing_brace(s, k):
    depth = 0
    for j in range(k, len(s)):
        if s[j] == "{":
            depth += 1
        elif s[j] == "}":
            depth -= 1
            if depth == 0:
                return j
    return len(s) - 1


def functions(rel, s):
    """(lines, path, first line, name) of every fn body in the stripped source `s`."""
    for m in list(re.finditer(r"#\[cfg\(test\)\]", s)):
        b, sc = s.find("{", m.end()), s.find(";", m.end())
        if b >= 0 and (sc < 0 or b < sc):
            e = closing_brace(s, b)
            s = s[:m.start()] + blank(s[m.start():e + 1]) + s[e + 1:]
    found = []
    for m in re.finditer(r"\bfn\s+([A-Za-z_]\w*)", s):
        k, depth, body = m.end(), 0, None
        while k < len(s):
            ch = s[k]
            if ch in "(<[":
                depth += 1
            elif ch in ")>]":
                depth -= 1
            elif ch == ";" and depth <= 0:
                break
            elif ch == "{" and depth <= 0:
                body = k
                break
            k += 1
        if body is None:
            continue
        first = s.count("\n", 0, m.start()) + 1
        last = s.count("\n", 0, closing_brace(s, body)) + 1
        found.append((last - first + 1, rel, first, m.group(1)))
    return found


def scan(root):
    files = []
    for dp, dns, fns in os.walk(root):
        dns[:] = sorted(d for d in dns if d not in SKIP_DIRS and not d.startswith("."))
        files += [os.path.normpath(os.path.join(dp, f)) for f in fns if f.endswith(".rs")]
    texts = {p: open(p, encoding="utf-8").read() for p in files}
    excluded = set()
    for p, t in texts.items():
        excluded |= test_module_files(p, t)
    out = []
    for p in sorted(files):
        if p in excluded or os.path.basename(p) == "tests.rs":
            continue
        out += functions(os.path.relpath(p, root), strip(texts[p]))
    out.sort(key=lambda f: (-f[0], f[1], f[2]))
    return out


def read_baseline(path):
    entries = {}
    for no, line in enumerate(open(path, encoding="utf-8"), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) != 3 or not parts[2].isdigit():
            sys.exit(f"{path}:{no}: expected `path name lines`, got `{line}`")
        entries[(parts[0], parts[1])] = int(parts[2])
    return entries


def check(funcs, baseline, over, cap):
    problems = []
    longest = {}
    for n, p, a, name in funcs:
        key = (p, name)
        longest[key] = max(longest.get(key, 0), n)
        if key in baseline:
            if n > baseline[key]:
                problems.append(f"{p}:{a} {name}: {n} lines, the baseline allows {baseline[key]}")
        elif n > cap:
            problems.append(f"{p}:{a} {name}: {n} lines, over the cap of {cap}")
        elif n > over:
            problems.append(f"{p}:{a} {name}: {n} lines, over {over} and not in the baseline")
    for (p, name), allowed in sorted(baseline.items()):
        now = longest.get((p, name))
        if now is None:
            problems.append(f"baseline: {p} {name} is gone; take its line out")
        elif now <= over:
            problems.append(f"baseline: {p} {name} is {now} lines now; take its line out")
    return problems


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--max", type=int, default=150, dest="cap")
    ap.add_argument("--over", type=int, default=100)
    ap.add_argument("--baseline")
    ap.add_argument("--write-baseline")
    ap.add_argument("--root", default=ROOT)
    args = ap.parse_args()
    funcs = scan(args.root)
    long = [f for f in funcs if f[0] > args.over]
    if args.write_baseline:
        with open(args.write_baseline, "w", encoding="utf-8") as f:
            f.write(f"# Non-test functions over {args.over} lines still to be split "
                    "(scripts/fn-lengths.py).\n# A line: path name lines. CI fails on a "
                    "function over the limit not listed here,\n# on a listed one grown past "
                    "its length, and on a line no longer needed: the list only shrinks.\n")
            worst = {}
            for n, p, _, name in long:
                worst[(p, name)] = max(worst.get((p, name), 0), n)
            for (p, name), n in sorted(worst.items()):
                f.write(f"{p} {name} {n}\n")
    if args.baseline:
        baseline = read_baseline(os.path.join(args.root, args.baseline)
                                 if not os.path.isabs(args.baseline) else args.baseline)
        problems = check(funcs, baseline, args.over, args.cap)
        for line in problems:
            print(line)
        over_cap = sum(1 for f in funcs if f[0] > args.cap)
        print(f"functions scanned: {len(funcs)}, over {args.over} lines: {len(long)} "
              f"(baseline {len(baseline)}), over {args.cap}: {over_cap}")
        sys.exit(1 if problems else 0)
    for n, p, a, name in funcs[:args.top]:
        print(f"{n:5d}  {p}:{a}  {name}")
    print(f"functions scanned: {len(funcs)}, over {args.over} lines: {len(long)}, "
          f"over 60: {sum(1 for f in funcs if f[0] > 60)}")


if __name__ == "__main__":
    main()
