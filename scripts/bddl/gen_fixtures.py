#!/usr/bin/env python3
"""Differential fixtures for the dynaplan_bddl evaluator.

For every activity definition shipped by the `bddl` package (3.6.0), this
script compiles the goal with the package's own condition evaluation
(`bddl.condition_evaluation` via `bddl.activity`) on top of the package's
trivial backend (`bddl.trivial_backend`), evaluates each top-level goal
conjunct on many random literal states, and writes one JSON line per
definition:

    {"path": ".../problem0.bddl", "rel": "act/problem0.bddl", "conjuncts": K,
     "states": [{"true": [["ontop", "a", "b"], ...], "truths": [true, false, ...]}, ...],
     "never_true": [...], "never_false": [...]}

or, when the reference itself cannot evaluate a definition,
    {"path": ..., "rel": ..., "error": "..."}.

It also writes `--synthetic` random small problems under OUT/synthetic/ whose
goals nest every connective (fornpairs, same-category forpairs, quantifiers
over categories without instances, ...) and treats them the same way
(records carry "synthetic": true).

A `summary.json` beside it records totals (shipped and synthetic apart) and
the predicates whose trivial backend class had to be corrected (see below).

States are random truth assignments over the ground atoms the goal can
mention, biased toward satisfying assignments (using the reference's own
ground goal options), with extra targeted states so that, where possible,
every conjunct is observed both true and false.

Trivial-backend correction: a few `bddl.trivial_backend` predicate classes
read the wrong simulator set (in 3.6.0 `filled` reads `ontop` and `hot`
reads `on_fire`). Each predicate class is probed on a two-object world; a
class that does not read its own predicate's set is replaced by a class
that does (built on `bddl.logic_base`, so argument resolution is still the
reference's). Connective and quantifier semantics are untouched.

Usage: gen_fixtures.py --out DIR [--states N] [--seed S] [--synthetic K] [--limit K]
"""

import argparse
import contextlib
import json
import os
import random
import sys
import time


CONNECTIVES = {"and", "or", "not", "imply", "forall", "exists", "forn", "forpairs", "fornpairs"}


def quiet():
    """The trivial predicates print on every evaluation; silence them."""
    return contextlib.redirect_stdout(open(os.devnull, "w"))


def predicate_classes(tb, logic_base):
    """Returns (eval_classes, option_classes, patched).

    eval_classes: predicate -> class used for reference evaluation (trivial
    backend classes, corrected only where they read the wrong set).
    option_classes: predicate -> class with the right STATE_NAME, used only to
    ask the reference for ground goal options (the bias of the sampler).
    """
    backend = tb.TrivialBackend()
    arities = {p: 1 for p in tb.UNARIES}
    arities.update({p: 2 for p in tb.BINARIES})

    def fixed_class(pred, arity):
        base = logic_base.UnaryAtomicFormula if arity == 1 else logic_base.BinaryAtomicFormula

        def _evaluate(self, *objs):
            # TrivialSimulator.get_<pred> tests membership in the <pred> set.
            return getattr(objs[0].simulator, "get_" + pred)(objs)

        def _sample(self, *args, **kwargs):
            pass

        return type("Fixture_" + pred, (base,), {"STATE_NAME": pred, "_evaluate": _evaluate, "_sample": _sample})

    def reads_own_set(cls, pred, arity):
        names = ["o1", "o2"][:arity]
        for only_this in (True, False):
            sim = tb.TrivialSimulator()
            scope = {n: tb.TrivialGenericObject(n, sim) for n in ("o1", "o2")}
            for other, a in arities.items():
                if a == arity and hasattr(sim, other) and ((other == pred) == only_this):
                    getattr(sim, other).add(tuple(names))
            with quiet():
                value = cls(scope, backend, list(names), {}, generate_ground_options=False).evaluate()
            if bool(value) != only_this:
                return False
        return True

    eval_classes, option_classes, patched = {}, {}, []
    for pred, arity in sorted(arities.items()):
        try:
            cls = backend.get_predicate_class(pred)
        except KeyError:
            continue  # e.g. inroom: not evaluable by the trivial backend
        option_classes[pred] = fixed_class(pred, arity)
        if reads_own_set(cls, pred, arity):
            eval_classes[pred] = cls
        else:
            eval_classes[pred] = option_classes[pred]
            patched.append(pred)
    return eval_classes, option_classes, patched


def make_backend(tb, classes):
    class FixtureBackend(tb.TrivialBackend):
        def get_predicate_class(self, predicate_name):
            return classes[predicate_name]

    return FixtureBackend()


def strip(term):
    return term.lstrip("?")


def ground(expr, env, objmap, out):
    """Adds to `out` every ground atom (pred, args...) `expr` can query."""
    head = expr[0]
    if head in ("and", "or"):
        for sub in expr[1:]:
            ground(sub, env, objmap, out)
    elif head == "not":
        ground(expr[1], env, objmap, out)
    elif head == "imply":
        ground(expr[1], env, objmap, out)
        ground(expr[2], env, objmap, out)
    elif head in ("forall", "exists", "forn"):
        binding, body = (expr[2], expr[3]) if head == "forn" else (expr[1], expr[2])
        var, _, cat = binding
        for obj in dict.fromkeys(objmap.get(cat, [])):
            ground(body, {**env, strip(var): obj}, objmap, out)
    elif head in ("forpairs", "fornpairs"):
        b1, b2, body = (expr[2], expr[3], expr[4]) if head == "fornpairs" else (expr[1], expr[2], expr[3])
        for o1 in dict.fromkeys(objmap.get(b1[2], [])):
            for o2 in dict.fromkeys(objmap.get(b2[2], [])):
                if o1 != o2:
                    ground(body, {**env, strip(b1[0]): o1, strip(b2[0]): o2}, objmap, out)
    else:
        out.add(tuple([head] + [env.get(strip(a), strip(a)) for a in expr[1:]]))


def literal_key(lit):
    """(positive, atom) of a reference ground-option literal (nots may nest)."""
    positive = True
    while lit[0] == "not":
        positive = not positive
        lit = lit[1]
    return positive, tuple(lit)


class Definition:
    def __init__(self, path, bddl_api, eval_backend, option_backend, tb, empty_categories=False):
        Conditions, get_object_scope, get_goal_conditions = bddl_api
        with open(path) as f:
            src = f.read()
        activity = os.path.basename(os.path.dirname(path))
        with quiet():
            self.conds = Conditions(activity, 0, "omnigibson", predefined_problem=src)
        if empty_categories:
            # Categories quantified over but without any instance: give the
            # reference an empty instance list for them.
            cats = set()
            for cond in self.conds.parsed_goal_conditions:
                goal_categories(cond, cats)
            for cat in cats:
                self.conds.parsed_objects.setdefault(cat, [])
        self.sim = tb.TrivialSimulator()
        scope = get_object_scope(self.conds)
        for name in scope:
            scope[name] = tb.TrivialGenericObject(name, self.sim)
        with quiet():
            self.goal = get_goal_conditions(self.conds, eval_backend, scope, generate_ground_options=False)
        self.sets = [getattr(self.sim, a) for a in vars(self.sim) if isinstance(getattr(self.sim, a), set)]
        objmap = self.conds.parsed_objects
        self.universes = []
        for cond in self.conds.parsed_goal_conditions:
            atoms = set()
            ground(cond, {}, objmap, atoms)
            self.universes.append(sorted(atoms))
        self.universe = sorted(set().union(*self.universes)) if self.universes else []
        # Ground options (satisfying literal sets) from the reference, for bias only.
        self.options = [[] for _ in self.universes]
        try:
            option_scope = {name: tb.TrivialGenericObject(name, self.sim) for name in scope}
            with quiet():
                heads = get_goal_conditions(self.conds, option_backend, option_scope, generate_ground_options=True)
            self.options = [[[literal_key(l) for l in opt] for opt in h.flattened_condition_options] for h in heads]
        except Exception:  # noqa: BLE001 - bias is optional
            pass

    def evaluate(self, state):
        for s in self.sets:
            s.clear()
        for atom in state:
            target = getattr(self.sim, atom[0], None)
            if isinstance(target, set):
                target.add(tuple(atom[1:]))
        with quiet():
            return [bool(h.evaluate()) for h in self.goal]


def gen_states(d, n_states, rng):
    universe = d.universe

    def random_state(p):
        return {a for a in universe if rng.random() < p}

    def impose(state, option):
        for positive, atom in option:
            if positive:
                state.add(atom)
            else:
                state.discard(atom)

    states = []
    for k in range(n_states):
        mode = k % 4
        if mode == 0:
            state = random_state(rng.uniform(0.05, 0.95))
        else:
            state = random_state(rng.uniform(0.0, 0.6))
            q = {1: 1.0, 2: 0.5, 3: 0.8}[mode]
            order = list(range(len(d.options)))
            rng.shuffle(order)
            for c in order:
                if d.options[c] and rng.random() < q:
                    impose(state, rng.choice(d.options[c]))
        states.append((state, d.evaluate(state)))

    # Targeted states so that each conjunct is seen true and false where possible.
    k = len(d.universes)
    for c in range(k):
        for want in (True, False):
            if any(t[c] == want for _, t in states):
                continue
            for attempt in range(60):
                if want:
                    state = random_state(rng.choice([0.0, 0.2, 0.5, 0.8, 1.0]))
                    if d.options[c]:
                        impose(state, rng.choice(d.options[c]))
                else:
                    state = random_state(rng.choice([0.0, 0.1, 0.5, 0.9, 1.0]))
                    if d.options[c] and attempt % 2 == 0:
                        opt = list(rng.choice(d.options[c]))
                        impose(state, opt)
                        if opt:  # violate one literal of a satisfying option
                            positive, atom = rng.choice(opt)
                            impose(state, [(not positive, atom)])
                truths = d.evaluate(state)
                if truths[c] == want:
                    states.append((state, truths))
                    break
    never_true = [c for c in range(k) if not any(t[c] for _, t in states)]
    never_false = [c for c in range(k) if all(t[c] for _, t in states)]
    return states, never_true, never_false


# ---------------------------------------------------------------- synthetic

# Categories of the synthetic worlds. Some get no instance at all, so that
# quantifiers over empty categories are exercised (the reference sees them as
# categories with an empty instance list).
SYN_CATEGORIES = ["apple.n.01", "bowl.n.01", "table.n.02", "pear.n.01"]
SYN_UNARY = ["cooked", "open", "frozen", "hot"]
SYN_BINARY = ["ontop", "inside", "nextto", "filled"]


def synthetic_problem(rng, index):
    """A random small problem whose goal nests every connective; returns BDDL text."""
    counts = {c: rng.choice([0, 1, 2, 3, 3, 4]) for c in SYN_CATEGORIES}
    counts["apple.n.01"] = max(counts["apple.n.01"], 1)
    objects = {c: [f"{c}_{i + 1}" for i in range(n)] for c, n in counts.items() if n}
    instances = [o for objs in objects.values() for o in objs]
    nonempty = [c for c in SYN_CATEGORIES if counts[c]]
    var_counter = [0]

    def term(scope):
        if scope and rng.random() < 0.75:
            return "?" + rng.choice(scope)
        return "?" + rng.choice(instances)

    def binding():
        var_counter[0] += 1
        return f"?v{var_counter[0]}"

    def formula(depth, scope):
        kinds = ["atom"] * 3
        if depth > 0:
            kinds += ["and", "or", "not", "imply", "forall", "exists", "forn", "forpairs", "fornpairs"]
        kind = rng.choice(kinds)
        if kind == "atom":
            if rng.random() < 0.4:
                return f"({rng.choice(SYN_UNARY)} {term(scope)})"
            return f"({rng.choice(SYN_BINARY)} {term(scope)} {term(scope)})"
        if kind in ("and", "or"):
            kids = " ".join(formula(depth - 1, scope) for _ in range(rng.choice([0, 1, 2, 2, 3, 3, 3])))
            return f"({kind} {kids})"
        if kind == "not":
            return f"(not {formula(depth - 1, scope)})"
        if kind == "imply":
            return f"(imply {formula(depth - 1, scope)} {formula(depth - 1, scope)})"
        if kind in ("forall", "exists", "forn"):
            v = binding()
            cat = rng.choice(SYN_CATEGORIES)
            body = formula(depth - 1, scope + [v[1:]])
            n = f"({rng.randint(0, 3)}) " if kind == "forn" else ""
            return f"({kind} {n}({v} - {cat}) {body})"
        # forpairs / fornpairs: the reference cannot evaluate an empty first category.
        c1 = rng.choice(nonempty)
        c2 = c1 if rng.random() < 0.4 else rng.choice(SYN_CATEGORIES)
        v1, v2 = binding(), binding()
        body = formula(depth - 1, scope + [v1[1:], v2[1:]])
        n = f"({rng.randint(0, 3)}) " if kind == "fornpairs" else ""
        return f"({kind} {n}({v1} - {c1}) ({v2} - {c2}) {body})"

    conjuncts = [formula(rng.randint(1, 3), []) for _ in range(rng.randint(1, 4))]
    obj_lines = "\n".join(f"        {' '.join(objs)} - {c}" for c, objs in objects.items())
    goal = "\n".join("            " + c for c in conjuncts)
    return f"""(define (problem synthetic_{index})
    (:domain omnigibson)
    (:objects
{obj_lines}
    )
    (:init)
    (:goal
        (and
{goal}
        )
    )
)
"""


def goal_categories(expr, out):
    if not isinstance(expr, list) or not expr:
        return
    head = expr[0]
    if head in ("forall", "exists"):
        out.add(expr[1][2])
    elif head == "forn":
        out.add(expr[2][2])
    elif head == "forpairs":
        out.update([expr[1][2], expr[2][2]])
    elif head == "fornpairs":
        out.update([expr[2][2], expr[3][2]])
    for sub in expr[1:]:
        goal_categories(sub, out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="output folder (fixtures.jsonl, summary.json)")
    ap.add_argument("--states", type=int, default=20, help="random states per definition (before targeted ones)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--limit", type=int, default=0, help="only the first K definitions (debugging)")
    ap.add_argument("--synthetic", type=int, default=500,
                    help="also write and evaluate this many random synthetic problems (under OUT/synthetic/)")
    args = ap.parse_args()

    import bddl
    from bddl import logic_base
    from bddl import trivial_backend as tb
    from bddl.activity import Conditions, get_goal_conditions, get_object_scope

    try:
        from importlib.metadata import version

        bddl_version = version("bddl")
    except Exception:  # noqa: BLE001
        bddl_version = "unknown"

    root = os.path.join(os.path.dirname(os.path.abspath(bddl.__file__)), "activity_definitions")
    paths = []
    for dirpath, _, files in os.walk(root):
        for f in files:
            if f.startswith("problem") and f.endswith(".bddl"):
                paths.append(os.path.join(dirpath, f))
    paths.sort()
    if args.limit:
        paths = paths[: args.limit]

    eval_classes, option_classes, patched = predicate_classes(tb, logic_base)
    eval_backend = make_backend(tb, eval_classes)
    option_backend = make_backend(tb, option_classes)
    api = (Conditions, get_object_scope, get_goal_conditions)

    os.makedirs(args.out, exist_ok=True)
    jobs = [(p, os.path.relpath(p, root), False) for p in paths]
    if args.synthetic:
        syn_dir = os.path.join(args.out, "synthetic")
        os.makedirs(syn_dir, exist_ok=True)
        syn_rng = random.Random(f"{args.seed}:synthetic")
        for i in range(args.synthetic):
            p = os.path.join(syn_dir, f"synthetic_{i:04d}.bddl")
            with open(p, "w") as f:
                f.write(synthetic_problem(syn_rng, i))
            jobs.append((p, os.path.join("synthetic", os.path.basename(p)), True))
    t0 = time.time()
    keys = ("definitions", "ok", "errors", "states", "conjuncts", "conjuncts_never_true", "conjuncts_never_false")
    totals = {kind: dict.fromkeys(keys, 0) for kind in ("corpus", "synthetic")}
    with open(os.path.join(args.out, "fixtures.jsonl"), "w") as out:
        for path, rel, synthetic in jobs:
            t = totals["synthetic" if synthetic else "corpus"]
            t["definitions"] += 1
            rng = random.Random(f"{args.seed}:{rel}")
            try:
                d = Definition(path, api, eval_backend, option_backend, tb, empty_categories=synthetic)
                states, never_true, never_false = gen_states(d, args.states, rng)
            except Exception as e:  # noqa: BLE001 - recorded, counted, reported
                t["errors"] += 1
                rec = {"path": path, "rel": rel, "synthetic": synthetic, "error": f"{type(e).__name__}: {e}"}
                out.write(json.dumps(rec) + "\n")
                continue
            t["ok"] += 1
            t["states"] += len(states)
            t["conjuncts"] += len(d.universes)
            t["conjuncts_never_true"] += len(never_true)
            t["conjuncts_never_false"] += len(never_false)
            rec = {
                "path": path,
                "rel": rel,
                "synthetic": synthetic,
                "conjuncts": len(d.universes),
                "states": [{"true": [list(a) for a in sorted(s)], "truths": t} for s, t in states],
                "never_true": never_true,
                "never_false": never_false,
            }
            out.write(json.dumps(rec) + "\n")
    summary = {
        "bddl_version": bddl_version,
        "seed": args.seed,
        "states_per_definition": args.states,
        "patched_predicates": patched,
        "seconds": round(time.time() - t0, 1),
        **totals,
    }
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    print(json.dumps(summary), file=sys.stderr)


if __name__ == "__main__":
    main()
