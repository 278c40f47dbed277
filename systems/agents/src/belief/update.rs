//! Updating the belief from the context of each step: the last step's outcome, the hand, the scene graph and what is nearby.

use super::*;

/// Compare the last proposal with what the history says was executed; roll back on failure.
pub(crate) fn reconcile_last_step(w: &mut Work<'_>, mem: &mut BeliefMemory, ctx: &Value) {
    let Some((step, proposed, _)) = mem.last.clone() else {
        return;
    };
    // The step record of a decision made at step s carries step s + 1.
    let Some(h) = history_entry(ctx, step + 1) else {
        // No episodic memory: the prediction stands.
        return;
    };
    let es = w.es;
    let failed = h.status == "Failure";
    let executed = Action::parse(&h.action);
    let replaced = executed.as_ref().is_some_and(|a| *a != proposed);
    if failed || replaced {
        if let Some((b, l)) = mem.before_last.take() {
            w.st = b;
            w.located = l;
        }
        mem.plan.clear();
        w.surprised = true;
    }
    if replaced && let Some(a) = &executed {
        w.events
            .push(format!("{a} was executed instead of my {proposed}"));
        if !failed {
            let mut ex = Exec {
                st: &mut w.st,
                es,
                mode: ExecMode::Symbolic,
            };
            w.reg.run(&mut ex, a);
        }
    }
    let subject = executed.as_ref().unwrap_or(&proposed);
    let target = subject
        .args
        .first()
        .and_then(|a| es.by_name.get(a))
        .copied();
    if !failed && subject.primitive == "NAVIGATE_TO" {
        // It stands somewhere else now: what was out of reach may not be.
        mem.out_of_reach.clear();
    }
    // An OPEN to look inside that did not happen showed nothing: the container stays
    // unsearched and is tried again (after going to it, if it was out of reach).
    let looked = mem.opened_to_look;
    if looked.is_some() && (failed || replaced) {
        mem.opened_to_look = None;
    }
    if failed {
        let args: Vec<&str> = subject.args.iter().map(String::as_str).collect();
        let mut what = format!(
            "the {} {} failed ({}: {})",
            verb(&subject.primitive),
            args.join(" and "),
            h.reason.as_deref().unwrap_or("no reason"),
            h.message
        );
        // "X is inside C, which is closed; open it first": the message tells where X is.
        if let Some((x, rest)) = h.message.split_once(" is inside ")
            && let Some((c, _)) = rest.split_once(", which is closed")
            && let (Some(&xo), Some(&co)) = (es.by_name.get(x), es.by_name.get(c))
            && is_movable(es, xo)
        {
            if believed_place(es, &w.st, &w.located, xo) != Some((co, true)) {
                place_at(es, &mut w.st, xo, co, true);
                w.located[xo as usize] = true;
            }
            w.st.st_mut(co).set(flags::OPEN, false);
            what.push_str(&format!("; so {x} is inside the closed {c}"));
        } else {
            // Where the objects it named are now believed to be.
            what.push_str(&named_after_failure(
                w,
                mem,
                subject,
                h.reason.as_deref(),
                step,
            ));
        }
        if let Some(t) = target {
            if h.reason.as_deref() == Some("OUT_OF_RANGE") && subject.primitive != "NAVIGATE_TO" {
                mem.out_of_reach.insert(t);
            }
            // Navigation to a fixture (movables are searched for instead), or an OPEN to look.
            let exploring = (subject.primitive == "NAVIGATE_TO" && !is_movable(es, t))
                || (subject.primitive == "OPEN" && looked == Some(t));
            if exploring {
                let n = mem.explore_failures.entry(t).or_insert(0);
                *n += 1;
                if *n >= EXPLORE_TRIES {
                    mem.unreachable.insert(t);
                } else if subject.primitive == "OPEN" {
                    what.push_str(&format!(
                        "; I have not seen inside {}, so I will try again",
                        name(es, t)
                    ));
                }
            }
        }
        w.events.push(what);
    }
}

/// What a failure of `subject` (decided at `step`, failing for `reason`) says about the movables
/// it named: still where believed, or, after a second failure there, no longer known (the
/// belief forgets the place). The text continues the failure's sentence.
fn named_after_failure(
    w: &mut Work<'_>,
    mem: &mut BeliefMemory,
    subject: &Action,
    reason: Option<&str>,
    step: u32,
) -> String {
    let es = w.es;
    let mut what = String::new();
    for a in &subject.args {
        let Some(&o) = es.by_name.get(a) else {
            continue;
        };
        if !is_movable(es, o) {
            continue;
        }
        if reason == Some("OUT_OF_RANGE") {
            // Where it stands, not where the object is, was wrong.
            if let Some(p) = believed_place(es, &w.st, &w.located, o) {
                what.push_str(&format!("; {a} is still {}", place_text(es, p)));
            }
            continue;
        }
        let n = mem.doubt.entry(o).or_insert(0);
        *n += 1;
        if *n >= 2 {
            // Failed twice where I believed it: forget the location and search.
            let had = believed_place(es, &w.st, &w.located, o);
            w.st.objs[o as usize].pose = parked(o);
            w.located[o as usize] = false;
            mem.lost_at.insert(o, step + 1);
            mem.doubt.remove(&o);
            match had {
                Some(p) => what.push_str(&format!(
                    "; twice now, so {a} is probably no longer {}",
                    place_text(es, p)
                )),
                None => what.push_str(&format!("; I no longer know where {a} is")),
            }
        } else if w.st.is_held(o) {
            what.push_str(&format!("; {a} is still in my hand"));
        } else if let Some(p) = believed_place(es, &w.st, &w.located, o) {
            what.push_str(&format!("; {a} is still {}", place_text(es, p)));
        }
    }
    what
}

/// The hand state is always observed.
pub(crate) fn observe_hand(w: &mut Work<'_>, ctx: &Value) {
    let es = w.es;
    let held = ctx["current_hand_state"]["holding"]
        .as_str()
        .and_then(|n| es.by_name.get(n).copied());
    if held == w.st.robot.held {
        return;
    }
    w.surprised = true;
    match (w.st.robot.held, held) {
        (Some(h), None) => {
            // It left the hand: it fell below the hand.
            let hp = hand_point(&w.st.robot, &es.robot);
            w.st.robot.held = None;
            w.st.objs[h as usize].pose = place::drop_pose(&w.st, es, h, hp);
            w.events.push(format!(
                "my hand is empty, but I expected to hold {}",
                name(es, h)
            ));
        }
        (before, Some(o)) => {
            if let Some(h) = before {
                let hp = hand_point(&w.st.robot, &es.robot);
                w.st.robot.held = None;
                w.st.objs[h as usize].pose = place::drop_pose(&w.st, es, h, hp);
            }
            hold(es, &mut w.st, o);
            w.located[o as usize] = true;
            w.events.push(format!("I am holding {}", name(es, o)));
        }
        (None, None) => {}
    }
}

/// Merge the scene graph into the belief.
pub(crate) fn observe_graph(w: &mut Work<'_>, mem: &mut BeliefMemory, g: &GraphObs<'_>) {
    let es = w.es;
    if let Some((x, y, yaw)) = g.agent_pose {
        mem.pose_known = true;
        w.st.robot.x = x;
        w.st.robot.y = y;
        w.st.robot.yaw = yaw;
        if let Some(h) = w.st.robot.held {
            hold(es, &mut w.st, h);
        }
    }
    let fresh = |o: &ObjObs<'_>| fresh_obs(mem, o);
    // States.
    for o in &g.objects {
        if let Some(m) = o.states
            && fresh(o)
        {
            let changes = apply_states(es, &mut w.st, o.id, m);
            if !changes.is_empty() && mem.last.is_some() {
                let mine = mem.touched.contains_key(&o.id);
                for c in changes {
                    w.events.push(if mine {
                        format!("{c} again, not as I left it")
                    } else {
                        c
                    });
                }
            }
        }
    }
    // Places of movables: supports before what rests on them.
    for (o, p) in observed_places(w, mem, g) {
        let was = believed_place(es, &w.st, &w.located, o);
        if was == Some(p) {
            mem.doubt.remove(&o);
            continue;
        }
        place_at(es, &mut w.st, o, p.0, p.1);
        let first = !w.located[o as usize];
        w.located[o as usize] = true;
        mem.doubt.remove(&o);
        if mem.last.is_none() {
            continue;
        }
        w.surprised = true;
        match (first, was) {
            (true, _) => w
                .events
                .push(format!("I see {} {}", name(es, o), place_text(es, p))),
            (false, Some(b)) => w.events.push(format!(
                "{} is {}, not {} as I believed",
                name(es, o),
                place_text(es, p),
                place_text(es, b)
            )),
            (false, None) => w
                .events
                .push(format!("{} is {}", name(es, o), place_text(es, p))),
        }
    }
}

/// Whether an observation of `o` is newer than what the belief did to it or lost of it.
fn fresh_obs(mem: &BeliefMemory, o: &ObjObs<'_>) -> bool {
    let Some(seen) = o.last_seen else {
        return true;
    };
    mem.touched.get(&o.id).is_none_or(|&t| seen >= t)
        && mem.lost_at.get(&o.id).is_none_or(|&l| seen > l)
}

/// The observed places of fresh, unheld movables (inside wins over on top; among supports a
/// non-floor one), supports before what rests on them.
fn observed_places(
    w: &Work<'_>,
    mem: &BeliefMemory,
    g: &GraphObs<'_>,
) -> Vec<(ObjId, (ObjId, bool))> {
    let es = w.es;
    let fresh = |o: &ObjObs<'_>| fresh_obs(mem, o);
    let mut todo: Vec<(ObjId, (ObjId, bool))> = vec![];
    for o in &g.objects {
        if !is_movable(es, o.id) || w.st.is_held(o.id) || !fresh(o) {
            continue;
        }
        let rels: Vec<(ObjId, bool)> = g
            .relations
            .iter()
            .filter(|r| r.0 == o.id && r.2 != o.id)
            .map(|r| (r.2, r.1))
            .collect();
        // Inside wins over on top; among supports prefer a non-floor one.
        let obs = rels.iter().find(|r| r.1).copied().or_else(|| {
            rels.iter()
                .find(|r| es.objs[r.0 as usize].kind != ObjKind::Floor)
                .or(rels.first())
                .copied()
        });
        if let Some(p) = obs {
            todo.push((o.id, p));
        }
    }
    let depth = |mut o: ObjId| {
        let mut d = 0;
        while let Some(&(_, (s, _))) = todo.iter().find(|t| t.0 == o) {
            d += 1;
            o = s;
            if d > 8 {
                break;
            }
        }
        d
    };
    let mut order: Vec<(usize, ObjId, (ObjId, bool))> =
        todo.iter().map(|&(o, p)| (depth(o), o, p)).collect();
    order.sort_by_key(|t| (t.0, t.1));
    order.into_iter().map(|(_, o, p)| (o, p)).collect()
}

/// Task objects in reach that the belief has not located.
pub(crate) fn observe_nearby(
    w: &mut Work<'_>,
    mem: &mut BeliefMemory,
    ctx: &Value,
    has_graph: bool,
) {
    let es = w.es;
    let names: Vec<ObjId> = ctx["nearby_task_objects"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_str)
        .filter_map(|n| es.by_name.get(n).copied())
        .collect();
    // Located task objects whose believed spot disagrees with the nearby list: move them to
    // the nearest spot of the same support that agrees (in reach or out of it).
    for o in 0..es.objs.len() as ObjId {
        let s = &es.objs[o as usize];
        if s.kind != ObjKind::Movable || !s.task_object || !w.located[o as usize] || w.st.is_held(o)
        {
            continue;
        }
        let r = w.st.robot;
        let near = names.contains(&o);
        if es.robot.reaches(&r, &w.st.aabb(es, o)) == near {
            continue;
        }
        let Some((dest, inside)) = believed_place(es, &w.st, &w.located, o) else {
            continue;
        };
        let half = s.half;
        let mut spots: Vec<Pose> = place::free_spots(&w.st, es, dest, o, inside)
            .into_iter()
            .filter(|p| es.robot.reaches(&r, &Aabb::from_pose(p, &half)) == near)
            .collect();
        let d = |p: &Pose| (p.pos.x - r.x).hypot(p.pos.y - r.y);
        spots.sort_by(|a, b| d(a).total_cmp(&d(b)));
        if let Some(p) = spots.first() {
            w.st.objs[o as usize].pose = *p;
        }
    }
    for o in names {
        if !is_movable(es, o) || w.st.is_held(o) || w.located[o as usize] {
            continue;
        }
        // Fixtures in reach, nearest first.
        let r = w.st.robot;
        let mut near: Vec<(f32, ObjId)> = (0..es.objs.len() as ObjId)
            .filter(|&f| {
                es.objs[f as usize].kind == ObjKind::Fixture
                    && es.robot.reaches(&r, &w.st.aabb(es, f))
            })
            .map(|f| {
                let c = w.st.aabb(es, f).center();
                ((c.x - r.x).hypot(c.y - r.y), f)
            })
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let closed_container = |f: ObjId| {
            let s = &es.objs[f as usize];
            s.abilities.openable
                && s.interior.is_some()
                && !w.st.st(f).has(flags::OPEN)
                && !place::free_spots(&w.st, es, f, o, true).is_empty()
        };
        // With a scene graph that does not list it, it must be hidden: in a closed container.
        let guess = near
            .iter()
            .find(|&&(_, f)| closed_container(f))
            .map(|&(_, f)| (f, true))
            .or_else(|| {
                (!has_graph)
                    .then(|| near.first().map(|&(_, f)| (f, false)))
                    .flatten()
            });
        if let Some(p) = guess {
            place_at(es, &mut w.st, o, p.0, p.1);
            w.located[o as usize] = true;
            w.surprised = true;
            mem.lost_at.remove(&o);
            w.events.push(format!(
                "{} is within reach although I have not seen it, so I take it to be {}",
                name(es, o),
                place_text(es, p)
            ));
        }
    }
}
