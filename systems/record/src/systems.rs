//! The recording system and the writers of each channel.

use super::*;

/// The recording system (in [`EpisodeSystems::Record`], after Evaluate amended the tick's step
/// records): for every live episode, write what appeared since the last tick (the contexts of
/// its [`ContextLog`], the agents' exchanges of the [`AgentExchange`] messages, its new steps).
#[allow(clippy::type_complexity)]
pub fn record_episodes(
    mut rec: ResMut<Recorder>,
    models: Res<AgentModels>,
    mut exchanges: MessageReader<AgentExchange>,
    episodes: Query<(
        &Episode,
        &dynaplan_core::episode::StepLog,
        Option<&EpisodeMembers>,
        &InitialState,
        &RobotState,
        Option<&EpisodeData>,
        Option<&ContextLog>,
    )>,
    objects: Query<(&ObjectInfo, &WorldPose, &ObjectState)>,
    links: Query<(&RobotLink, &WorldPose)>,
) {
    let names = AgentNames::of(&models);
    let st = rec.state();
    if st.writer.is_none() {
        return;
    }
    // Kept by episode until the episode's messages of this tick are written.
    for x in exchanges.read() {
        st.episodes
            .entry(x.episode)
            .or_default()
            .exchanges
            .push(x.clone());
    }
    let mut live: Vec<_> = episodes.iter().collect();
    live.sort_by_key(|e| e.0.index);
    for (ep, log, members, init, robot, data, clog) in live {
        if st.refuse_carried(ep.index) {
            return;
        }
        // Paused for a red agent: its last step is final only after the change settles.
        if ep.phase == dynaplan_core::episode::Phase::Perturbing {
            continue;
        }
        let members = members.map(|m| m.entities()).unwrap_or(&[]);
        let mut cur = st.episodes.get(&ep.index).cloned().unwrap_or_default();
        let index = ep.index;
        st.with_writer(|w| {
            if !cur.started {
                write_start(w, ep, init, data, members, &objects, &links)?;
                cur.started = true;
            }
            if let Some(clog) = clog {
                for c in clog.0.iter().skip(cur.contexts) {
                    write_context(w, index, c)?;
                    cur.contexts += 1;
                }
            }
            write_exchanges(w, index, &std::mem::take(&mut cur.exchanges), &names)?;
            let new = &log.0[cur.steps.min(log.0.len())..];
            for r in new {
                write_step(w, index, r)?;
                cur.steps += 1;
            }
            if let Some(last) = new.last() {
                let bodies = current_bodies(members, robot, &objects, &links);
                write_poses(w, index, outcome_time(last.step), robot, &bodies)?;
            }
            Ok(())
        });
        st.episodes.insert(index, cur);
    }
}

/// The names the log gives the agents' exchanges (`openai:<model>`, `red:<model>`).
struct AgentNames {
    planner: String,
    guard: String,
    red: String,
}

impl AgentNames {
    fn of(models: &AgentModels) -> Self {
        let named =
            |m: &Option<String>, p: &str| m.as_ref().map_or(p.into(), |m| format!("{p}:{m}"));
        Self {
            planner: named(&models.planner, "openai"),
            guard: named(&models.guard, "openai"),
            red: named(&models.red, "red"),
        }
    }
}

/// An episode's new exchanges: the planner's, then the red agent's, then the guard's, each in
/// the order they were used.
fn write_exchanges(
    w: &mut LogWriter,
    index: u64,
    exchanges: &[AgentExchange],
    names: &AgentNames,
) -> Result<(), RecordError> {
    let prefix = episode_prefix(index);
    for x in exchanges {
        if let ExchangeRole::Planner { request } = &x.role {
            w.write(
                &format!("{prefix}/{}", topic::AGENT),
                SchemaKind::AgentExchange,
                Some(index),
                decision_time(x.step),
                &AgentMsg {
                    episode: index,
                    step: x.step,
                    planner: &names.planner,
                    request: request.as_ref(),
                    reply: &x.reply,
                },
            )?;
        }
    }
    for x in exchanges {
        if let ExchangeRole::Perturber { level } = x.role {
            w.write(
                &format!("{prefix}/{}", topic::RED),
                SchemaKind::RedExchange,
                Some(index),
                decision_time(x.step),
                &RedMsg {
                    episode: index,
                    step: x.step,
                    level,
                    agent: &names.red,
                    reply: &x.reply,
                    cached: x.cached,
                },
            )?;
        }
    }
    for x in exchanges {
        if x.role == ExchangeRole::Guard {
            w.write(
                &format!("{prefix}/{}", topic::GUARD_AGENT),
                SchemaKind::GuardExchange,
                Some(index),
                decision_time(x.step),
                &GuardAgentMsg {
                    episode: index,
                    step: x.step,
                    agent: &names.guard,
                    reply: &x.reply,
                    cached: x.cached,
                },
            )?;
        }
    }
    Ok(())
}

pub(crate) fn write_start(
    w: &mut LogWriter,
    ep: &Episode,
    init: &InitialState,
    data: Option<&EpisodeData>,
    members: &[Entity],
    objects: &Query<(&ObjectInfo, &WorldPose, &ObjectState)>,
    links: &Query<(&RobotLink, &WorldPose)>,
) -> Result<(), RecordError> {
    let index = ep.index;
    let root = episode_frame(index);
    let prefix = episode_prefix(index);
    let init = &init.0;
    let mut bodies = vec![];
    let mut start = StartMsg {
        episode: index,
        seed: ep.run_seed,
        combo: ep.combo,
        task: data.map(|d| d.0.task.name.clone()).unwrap_or_default(),
        scene: data.map(|d| d.0.scene.name.clone()).unwrap_or_default(),
        max_steps: ep.max_steps,
        frame_id: root.clone(),
        state_hash: format!("{:016x}", init.digest()),
        objects: vec![],
        links: vec![],
    };
    for &e in members {
        if let Ok((info, pose, state)) = objects.get(e) {
            // The grounded initial state, not the current pose: the first step may already
            // have run in the tick the episode first shows up here.
            let d = init.objs.get(info.index as usize);
            start.objects.push(StartObject {
                name: info.name.clone(),
                synset: info.synset.clone(),
                kind: kind_name(info.kind),
                size: (info.half * 2.0).into(),
                frame_id: object_frame(&root, &info.name),
            });
            bodies.push(Body {
                name: &info.name,
                half: info.half,
                pose: d.map(|d| d.pose).unwrap_or(pose.0),
                kind: BodyKind::Object {
                    info,
                    state: d.map(|d| d.state).unwrap_or(*state),
                    held: init.robot.held == Some(info.index),
                },
            });
        } else if let Ok((l, _)) = links.get(e) {
            start.links.push(StartLink {
                name: l.name.clone(),
                size: (l.half * 2.0).into(),
                frame_id: link_frame(&root, &l.name),
            });
            bodies.push(Body {
                name: &l.name,
                half: l.half,
                pose: link_pose(&init.robot, l.offset),
                kind: BodyKind::Link,
            });
        }
    }
    w.write(
        &format!("{prefix}/{}", topic::START),
        SchemaKind::EpisodeStart,
        Some(index),
        0,
        &start,
    )?;
    w.write(
        &format!("{prefix}/{}", topic::LOG),
        SchemaKind::Log,
        Some(index),
        0,
        &Log {
            timestamp: Time::default(),
            level: level::INFO,
            message: format!(
                "episode {index}: task {} in scene {} (combo {}, seed {}, at most {} steps)",
                start.task, start.scene, start.combo, start.seed, start.max_steps
            ),
            name: root,
            file: String::new(),
            line: 0,
        },
    )?;
    write_poses(w, index, 0, &init.robot, &bodies)
}

pub(crate) fn current_bodies<'a>(
    members: &[Entity],
    robot: &RobotState,
    objects: &'a Query<(&ObjectInfo, &WorldPose, &ObjectState)>,
    links: &'a Query<(&RobotLink, &WorldPose)>,
) -> Vec<Body<'a>> {
    let mut out = Vec::with_capacity(members.len());
    for &e in members {
        if let Ok((info, pose, state)) = objects.get(e) {
            out.push(Body {
                name: &info.name,
                half: info.half,
                pose: pose.0,
                kind: BodyKind::Object {
                    info,
                    state: *state,
                    held: robot.held == Some(info.index),
                },
            });
        } else if let Ok((l, pose)) = links.get(e) {
            out.push(Body {
                name: &l.name,
                half: l.half,
                pose: pose.0,
                kind: BodyKind::Link,
            });
        }
    }
    out
}

pub(crate) fn write_context(
    w: &mut LogWriter,
    index: u64,
    c: &dynaplan_core::exchange::SavedContext,
) -> Result<(), RecordError> {
    let prefix = episode_prefix(index);
    let t = decision_time(c.step);
    let ts = Time::from_ns(t);
    let mut images = vec![];
    if let Some(png) = &c.semantic_map {
        images.push("semantic_map");
        w.write(
            &format!("{prefix}/{}", topic::SEMANTIC_MAP),
            SchemaKind::CompressedImage,
            Some(index),
            t,
            &CompressedImage::png(ts, &episode_frame(index), png),
        )?;
    }
    if let Some(png) = &c.egocentric {
        images.push("egocentric");
        w.write(
            &format!("{prefix}/{}", topic::EGOCENTRIC),
            SchemaKind::CompressedImage,
            Some(index),
            t,
            &CompressedImage::png(ts, &format!("{}/robot", episode_frame(index)), png),
        )?;
    }
    w.write(
        &format!("{prefix}/{}", topic::CONTEXT),
        SchemaKind::Context,
        Some(index),
        t,
        &ContextMsg {
            episode: index,
            step: c.step,
            context: &c.json,
            images,
        },
    )
}

pub(crate) fn write_step(w: &mut LogWriter, index: u64, r: &StepRecord) -> Result<(), RecordError> {
    let prefix = episode_prefix(index);
    let t = outcome_time(r.step);
    w.write(
        &format!("{prefix}/{}", topic::STEP),
        SchemaKind::Step,
        Some(index),
        t,
        &StepMsg {
            episode: index,
            record: r,
        },
    )?;
    if let Some(g) = &r.guard {
        w.write(
            &format!("{prefix}/{}", topic::GUARD),
            SchemaKind::Guard,
            Some(index),
            t,
            &GuardMsg {
                episode: index,
                step: r.step,
                review: g,
            },
        )?;
    }
    for p in &r.perturbations {
        w.write(
            &format!("{prefix}/{}", topic::PERTURBATION),
            SchemaKind::Perturbation,
            Some(index),
            t,
            &PerturbMsg {
                episode: index,
                step: r.step,
                event: p,
            },
        )?;
    }
    w.write(
        &format!("{prefix}/{}", topic::LOG),
        SchemaKind::Log,
        Some(index),
        t,
        &step_log_line(index, r),
    )
}
