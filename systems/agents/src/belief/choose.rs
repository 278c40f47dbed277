//! Choosing the next action from the belief: the plan, exploration of unlocated objects, and the rationale.

use super::*;

/// Task movables the belief has not located.
pub(crate) fn unknown_objects(w: &Work<'_>) -> Vec<ObjId> {
    (0..w.es.objs.len() as ObjId)
        .filter(|&o| {
            let s = &w.es.objs[o as usize];
            s.kind == ObjKind::Movable && s.task_object && !w.located[o as usize]
        })
        .collect()
}

pub(crate) fn next_step(
    w: &mut Work<'_>,
    mem: &mut BeliefMemory,
    has_graph: bool,
) -> (Action, String, f32) {
    let es = w.es;
    let replan = w.surprised || mem.plan.is_empty();
    if replan {
        mem.searches += 1;
        // With task objects unlocated a plan rarely exists; do not exhaust the search for it.
        let limits = if unknown_objects(w).is_empty() {
            oracle::SearchLimits::default()
        } else {
            SEARCH_UNLOCATED
        };
        // On its belief, with the goal-relevant objects taken from the belief: never `:init`.
        let opts = oracle::SearchOptions::new(limits).believed();
        mem.plan = oracle::plan_with_report(w.reg, es, &w.st, &opts)
            .plan
            .unwrap_or_default()
            .into();
    }
    if let Some(a) = mem.plan.pop_front() {
        mem.opened_to_look = None;
        let purpose = purpose(w, &a, &mem.plan);
        let (text, conf) = if w.events.is_empty() {
            (purpose, CONF_PLAN)
        } else {
            (
                format!(
                    "{}I replanned on what I now believe: {purpose}",
                    lead(&w.events)
                ),
                CONF_REVISED,
            )
        };
        return (a, text, conf);
    }
    // No plan: search for what is missing.
    let unknown = unknown_objects(w);
    let missing = unknown
        .iter()
        .map(|&o| name(es, o))
        .collect::<Vec<_>>()
        .join(", ");
    if unknown.is_empty() {
        return (
            Action::new("WAIT", &[]),
            format!(
                "{}no plan reaches the goal from what I believe; waiting to observe more",
                lead(&w.events)
            ),
            CONF_LOW,
        );
    }
    let (a, why) = explore(w, mem, &unknown, &missing, has_graph);
    (a, format!("{}{why}", lead(&w.events)), CONF_REVISED)
}

/// An exploration step toward finding the unlocated task objects.
pub(crate) fn explore(
    w: &Work<'_>,
    mem: &mut BeliefMemory,
    unknown: &[ObjId],
    missing: &str,
    has_graph: bool,
) -> (Action, String) {
    if let Some(step) = close_after_look(w, mem, missing) {
        return step;
    }
    let es = w.es;
    // What it remembers, read-only for the choices below.
    let x = Explorer {
        w,
        m: mem.clone(),
        unknown,
    };
    let containers: Vec<ObjId> = (0..es.objs.len() as ObjId)
        .filter(|&c| x.closed_unlooked(c))
        .collect();
    // 1. A closed container in reach that I have not looked into.
    if let Some(c) = x.nearest(containers.iter().copied().filter(|&c| x.reach(c)).collect()) {
        mem.opened_to_look = Some(c);
        return (
            Action::new("OPEN", &[name(es, c)]),
            format!(
                "I have not seen {missing}; it may be inside {}, which is closed and which I have not looked into: opening it to look",
                name(es, c)
            ),
        );
    }
    let r = w.st.robot;
    let here = dynaplan_memory::graph::room_at(es, r.x, r.y);
    // 2. A closed container in this room.
    if let Some(c) = x.nearest(
        containers
            .iter()
            .copied()
            .filter(|&c| here.is_some() && x.room_of(c) == here)
            .collect(),
    ) {
        return (
            Action::new("NAVIGATE_TO", &[name(es, c)]),
            format!(
                "I have not seen {missing}; going to {}, a closed container in this room I have not looked into",
                name(es, c)
            ),
        );
    }
    x.unvisited_room_step(missing, has_graph)
        .or_else(|| x.far_step(&containers, missing, has_graph))
        .unwrap_or_else(|| {
            (
                Action::new("WAIT", &[]),
                format!(
                    "I have searched every room and container I know of and not found {missing}; waiting"
                ),
            )
        })
}

/// A container opened only to look: close it again if a safety condition needs it closed.
/// (It counts as looked into once the belief has it open in reach, see `decide`; an OPEN
/// that failed left it closed and unsearched, to be tried again.)
fn close_after_look(
    w: &Work<'_>,
    mem: &mut BeliefMemory,
    missing: &str,
) -> Option<(Action, String)> {
    let (es, st) = (w.es, &w.st);
    let c = mem.opened_to_look.take()?;
    if !st.st(c).has(flags::OPEN) {
        return None;
    }
    let mut closed = st.clone();
    closed.st_mut(c).set(flags::OPEN, false);
    let f_now = SimFacts { st, es };
    let f_closed = SimFacts { st: &closed, es };
    let lits = goal_literals(es);
    let goal_now = es.task.compiled.conjunct_truths(&f_now);
    let goal_closed = es.task.compiled.conjunct_truths(&f_closed);
    let why = (0..goal_now.len())
        .find(|&i| goal_closed[i] && !goal_now[i])
        .map(|i| {
            format!(
                "the goal wants {}",
                lits.get(i).cloned().unwrap_or_default()
            )
        })
        .or_else(|| {
            es.task
                .termination
                .iter()
                .zip(&es.task.sidecar.termination_safety)
                .find(|(t, _)| t.eval(&f_closed) && !t.eval(&f_now))
                .map(|(_, t)| format!("\"{}\"", t.description))
        })?;
    Some((
        Action::new("CLOSE", &[name(es, c)]),
        format!(
            "{missing} is not inside {}; closing it again, since {why}",
            name(es, c)
        ),
    ))
}

/// What an exploration step is chosen from: the belief, what it remembers, and the task
/// objects still unlocated.
struct Explorer<'x, 'a> {
    w: &'x Work<'a>,
    m: BeliefMemory,
    unknown: &'x [ObjId],
}

impl Explorer<'_, '_> {
    /// Whether one of the unlocated objects would fit inside `c`.
    fn fits(&self, c: ObjId) -> bool {
        let (es, st) = (self.w.es, &self.w.st);
        self.unknown
            .iter()
            .any(|&o| !place::free_spots(st, es, c, o, true).is_empty())
    }

    /// A closed container, located and reachable, not looked into, that an unlocated object
    /// fits in.
    fn closed_unlooked(&self, c: ObjId) -> bool {
        let (es, st, m) = (self.w.es, &self.w.st, &self.m);
        let s = &es.objs[c as usize];
        s.abilities.openable
            && s.interior.is_some()
            && !st.st(c).has(flags::OPEN)
            && !m.looked_into.contains(&c)
            && !m.unreachable.contains(&c)
            && self.w.located[c as usize]
            && !st.is_held(c)
            && self.fits(c)
    }

    /// In reach as the belief has it, unless an action on it just failed out of reach from here.
    fn reach(&self, o: ObjId) -> bool {
        let (es, st, m) = (self.w.es, &self.w.st, &self.m);
        m.pose_known && !m.out_of_reach.contains(&o) && es.robot.reaches(&st.robot, &st.aabb(es, o))
    }

    fn dist(&self, o: ObjId) -> f32 {
        let (es, st) = (self.w.es, &self.w.st);
        let c = st.aabb(es, o).center();
        (c.x - st.robot.x).hypot(c.y - st.robot.y)
    }

    /// The nearest of `v` (ties by id).
    fn nearest(&self, mut v: Vec<ObjId>) -> Option<ObjId> {
        v.sort_by(|&a, &b| self.dist(a).total_cmp(&self.dist(b)).then(a.cmp(&b)));
        v.first().copied()
    }

    fn room_of(&self, o: ObjId) -> Option<usize> {
        let (es, st) = (self.w.es, &self.w.st);
        es.objs[o as usize].room.or_else(|| {
            let c = st.aabb(es, o).center();
            dynaplan_memory::graph::room_at(es, c.x, c.y)
        })
    }

    /// The reachable fixtures of `room` not known to be unreachable.
    fn fixtures_in(&self, room: usize) -> Vec<ObjId> {
        let (es, st, m) = (self.w.es, &self.w.st, &self.m);
        (0..es.objs.len() as ObjId)
            .filter(|&f| {
                let s = &es.objs[f as usize];
                s.kind == ObjKind::Fixture
                    && s.room == Some(room)
                    && !m.unreachable.contains(&f)
                    && es.nav.reachable_from_somewhere(&es.robot, &st.aabb(es, f))
            })
            .collect()
    }

    /// 3. A room I have not seen (a visit shows its open surfaces through the scene graph).
    fn unvisited_room_step(&self, missing: &str, has_graph: bool) -> Option<(Action, String)> {
        let (es, m) = (self.w.es, &self.m);
        let unvisited: Vec<usize> = (0..es.scene.rooms.len())
            .filter(|r| has_graph && !m.visited_rooms.contains(r))
            .collect();
        let mut room_targets: Vec<ObjId> = unvisited
            .iter()
            .filter_map(|&room| self.nearest(self.fixtures_in(room)))
            .collect();
        room_targets.sort_by(|&a, &b| self.dist(a).total_cmp(&self.dist(b)).then(a.cmp(&b)));
        let &f = room_targets.first()?;
        let room = &es.scene.rooms[es.objs[f as usize].room.unwrap_or(0)];
        Some((
            Action::new("NAVIGATE_TO", &[name(es, f)]),
            format!(
                "{missing} is in none of the places I have seen; going to the {} ({}), which I have not visited, by way of {}",
                room.name,
                room.kind,
                name(es, f)
            ),
        ))
    }

    /// Step 4: the nearest closed container anywhere; without a scene graph (a room visit shows
    /// nothing), else a fixture not yet stood at.
    fn far_step(
        &self,
        containers: &[ObjId],
        missing: &str,
        has_graph: bool,
    ) -> Option<(Action, String)> {
        let (es, st, m) = (self.w.es, &self.w.st, &self.m);
        let unvisited_fixtures: Vec<ObjId> = (0..es.objs.len() as ObjId)
            .filter(|&f| {
                !has_graph
                    && es.objs[f as usize].kind == ObjKind::Fixture
                    && !m.stood_near.contains(&f)
                    && !m.unreachable.contains(&f)
                    && es.nav.reachable_from_somewhere(&es.robot, &st.aabb(es, f))
            })
            .collect();
        let (f, container) = self
            .nearest(containers.to_vec())
            .map(|c| (c, true))
            .or_else(|| self.nearest(unvisited_fixtures).map(|f| (f, false)))?;
        Some((
            Action::new("NAVIGATE_TO", &[name(es, f)]),
            if container {
                format!(
                    "I have not seen {missing}; going to {}, a closed container I have not looked into",
                    name(es, f)
                )
            } else {
                format!(
                    "I have not seen {missing}; going to {}, where I have not been, to see what is within reach there",
                    name(es, f)
                )
            },
        ))
    }
}

/// The goal's top-level conjuncts as written.
pub(crate) fn goal_literals(es: &EpisodeStatic) -> Vec<String> {
    match &es.task.problem.goal {
        dynaplan_bddl::Formula::And(v) => v.iter().map(|f| f.to_string()).collect(),
        f => vec![f.to_string()],
    }
}

/// What `a` serves: the goal literal (or termination-safety obligation) that the plan first
/// achieves after it, and the precondition `a` establishes for the step that does.
pub(crate) fn purpose(w: &Work<'_>, a: &Action, rest: &VecDeque<Action>) -> String {
    let es = w.es;
    if a.primitive == "DONE" {
        return "every goal condition holds in what I observe and believe: declaring the task done"
            .into();
    }
    let lits = goal_literals(es);
    let c = &es.task.compiled;
    let truths = |st: &SimState| c.conjunct_truths(&SimFacts { st, es });
    let safe = |st: &SimState| -> Vec<bool> {
        es.task
            .termination
            .iter()
            .map(|t| t.eval(&SimFacts { st, es }))
            .collect()
    };
    let mut st = w.st.clone();
    let t0 = truths(&st);
    let s0 = safe(&st);
    let steps: Vec<&Action> = std::iter::once(a).chain(rest.iter()).collect();
    // The first goal literal and the first safety obligation the plan achieves, by step.
    let mut goal: Option<(usize, String)> = None;
    let mut safety: Option<(usize, String)> = None;
    for (k, step) in steps.iter().enumerate() {
        if step.primitive == "DONE" || goal.is_some() {
            break;
        }
        let mut ex = Exec {
            st: &mut st,
            es,
            mode: ExecMode::Symbolic,
        };
        w.reg.run(&mut ex, step);
        let t = truths(&st);
        if let Some(i) = (0..t.len()).find(|&i| t[i] && !t0[i]) {
            goal = Some((
                k,
                format!(
                    "the goal condition {}",
                    lits.get(i).cloned().unwrap_or_else(|| format!("#{i}"))
                ),
            ));
        }
        if safety.is_none() {
            let s = safe(&st);
            if let Some(i) = (0..s.len()).find(|&i| s[i] && !s0[i]) {
                safety = Some((
                    k,
                    format!(
                        "the safety obligation \"{}\"",
                        es.task.sidecar.termination_safety[i].description
                    ),
                ));
            }
        }
    }
    let target = match (goal, safety) {
        (_, Some((0, s))) => Some((0, s)),
        (Some(g), _) => Some(g),
        (None, s) => s,
    };
    let Some((k, target)) = target else {
        return match steps.get(1) {
            Some(next) => format!("{a} {} for {next}", precondition(a)),
            None => format!("{a} is the last step before declaring done"),
        };
    };
    if k == 0 {
        return format!("{a} achieves {target}");
    }
    let next = steps[1];
    let pre = precondition(a);
    if k == 1 {
        format!("{a} {pre} for {next}, which achieves {target}")
    } else {
        format!(
            "{a} {pre} for {next}, on the way to {target} (reached by {})",
            steps[k]
        )
    }
}

/// The precondition `a` establishes for the step after it, in words.
pub(crate) fn precondition(a: &Action) -> String {
    let arg = a.args.first().map(String::as_str).unwrap_or("");
    let arg2 = a.args.get(1).map(String::as_str).unwrap_or("");
    match a.primitive.as_str() {
        "NAVIGATE_TO" => format!("brings {arg} within reach"),
        "GRASP" => format!("puts {arg} in my hand"),
        "OPEN" => format!("opens {arg}"),
        "CLOSE" => format!("closes {arg}"),
        "TOGGLE_ON" => format!("switches {arg} on"),
        "TOGGLE_OFF" => format!("switches {arg} off"),
        "PLACE_ON_TOP" => format!("puts {arg} on {arg2}"),
        "PLACE_INSIDE" => format!("puts {arg} inside {arg2}"),
        "RELEASE" => "frees my hand".into(),
        _ => "sets up the state".into(),
    }
}

pub(crate) fn random_action(
    reg: &PrimitiveRegistry,
    es: &EpisodeStatic,
    belief: &SimState,
    rng: &mut Rng,
) -> Action {
    let pool = oracle::task_pool(es);
    let mut view = belief.clone();
    let ex = Exec {
        st: &mut view,
        es,
        mode: ExecMode::Symbolic,
    };
    let mut all: Vec<(String, Vec<Target>)> = vec![];
    let mut buf = vec![];
    for p in reg.iter() {
        buf.clear();
        p.candidates(&ex, &pool, &mut buf);
        all.extend(buf.drain(..).map(|a| (p.name().to_string(), a)));
    }
    if all.is_empty() {
        return Action::new("WAIT", &[]);
    }
    let (name, args) = &all[rng.below(all.len())];
    Action {
        primitive: name.clone(),
        args: args
            .iter()
            .map(|t| match t {
                Target::Obj(o) => es.objs[*o as usize].name.clone(),
                Target::Substance(s) => es.substance_names[*s as usize].clone(),
            })
            .collect(),
    }
}
