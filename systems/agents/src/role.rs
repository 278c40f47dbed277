//! One plugin for the three agents that ask a chat model: the `openai` planner
//! ([`crate::openai::PlannerRole`]), the chat-model guard (`dynaplan_guard::llm::GuardRole`) and
//! the red agent (`dynaplan_perturb::red::RedRole`).
//!
//! A role is a [`Role`] impl: its name, the phase an episode waiting on it is in, what a request
//! is made of ([`Role::request`]) and how a reply is read ([`Role::parse`]), the key its replies
//! are recorded under, and the per-episode component holding its [`AgentCounts`] and the
//! exchanges it has not published yet. [`LlmRolePlugin<R>`] gives every role the same parts:
//! - one backend resource, [`ChatModel<R>`]: none (the role is not a chat model in this run),
//!   a live server ([`LiveAgent<R>`], a handle on a shared [`LlmPool`]), or the replies a log
//!   recorded ([`Replies<R>`], for replay);
//! - one counter type, [`AgentCounts`], written into the role's trajectory field when an
//!   episode ends ([`annotate_counts`]);
//! - one publisher ([`publish_exchanges`]): the exchanges become [`AgentExchange`] messages,
//!   which the recorder reads.
//!
//! The run's assembly inserts each role's backend ([`ChatModel::Live`], [`ChatModel::Replay`])
//! and waits on the pools of the live ones ([`LiveAgent::pool`]).

use bevy_app::{App, Plugin, Update};
use bevy_ecs::component::Mutable;
use bevy_ecs::prelude::*;
use dynaplan_core::exchange::AgentExchange;
use dynaplan_core::prelude::*;
use dynaplan_core::trajectory::AgentCounts;
use dynaplan_llm::{ChatOutcome, ChatReply, ChatRequest, LlmPool};
use std::collections::BTreeMap;
use std::marker::PhantomData;
use std::sync::Arc;

/// Prefix of the text recorded for a transport fault (every role's).
pub const FAULT_PREFIX: &str = "agent fault after";

/// One agent that asks a chat model.
pub trait Role: Send + Sync + Sized + 'static {
    /// `planner`, `guard` or `perturber` (the runner's messages name the role so).
    const NAME: &'static str;
    /// The phase an episode waiting on this role's server is in.
    const WAITING: Phase;
    /// The key a recorded reply is found under (episode, step and what else tells two apart).
    type Key: Ord + Clone + Send + Sync + 'static;
    /// A recorded reply as the log gives it back.
    type Recorded: Clone + Send + Sync + 'static;
    /// The per-episode component with the role's counters and unpublished exchanges.
    type State: Component<Mutability = Mutable>;
    /// What a request is made from.
    type Ask<'a>;
    /// What a reply is read against.
    type Context<'a>;
    /// What a reply becomes.
    type Output;

    /// The request for `ask` (the system prompt is the live agent's).
    fn request(system_prompt: &str, ask: &Self::Ask<'_>) -> ChatRequest;
    /// Read a recorded reply text (never a fault text: those are counted before).
    fn parse(text: &str, cx: &Self::Context<'_>) -> Self::Output;
    /// The text a reply is recorded as (and parsed from, live and in replay).
    fn reply_text(reply: &ChatReply) -> String {
        reply.content.clone()
    }
    /// The role's counters of an episode.
    fn counts(state: &Self::State) -> &AgentCounts;
    /// The exchanges of an episode not yet published.
    fn outbox(state: &mut Self::State) -> &mut Vec<AgentExchange>;
    /// The trajectory field the role's counters go into.
    fn slot(traj: &mut Trajectory) -> &mut Option<AgentCounts>;
    /// Whether the episodes with [`Role::State`] get counters in their trajectories (by
    /// default when the role is a chat model in this run, live or replayed).
    fn counted(model: &ChatModel<Self>) -> bool {
        model.is_chat_model()
    }
}

/// The text an outcome is recorded as: the reply's ([`Role::reply_text`]) or the fault message
/// (starting with [`FAULT_PREFIX`]).
pub fn outcome_text<R: Role>(outcome: &ChatOutcome) -> String {
    match outcome {
        ChatOutcome::Ok(r) => R::reply_text(r),
        ChatOutcome::Fault(f) => format!("{FAULT_PREFIX} {} attempt(s): {}", f.attempts, f.message),
    }
}

/// A role's live chat model: a handle on the run's pool, the model name and the system prompt.
pub struct LiveAgent<R> {
    pub pool: LlmPool,
    pub model: String,
    pub system_prompt: String,
    role: PhantomData<fn() -> R>,
}

impl<R: Role> LiveAgent<R> {
    pub fn new(pool: LlmPool, model: impl Into<String>, system_prompt: impl Into<String>) -> Self {
        Self {
            pool,
            model: model.into(),
            system_prompt: system_prompt.into(),
            role: PhantomData,
        }
    }

    /// Submit the role's request for `ask`.
    pub fn submit(&self, ask: &R::Ask<'_>) -> dynaplan_llm::Ticket {
        self.pool.submit(R::request(&self.system_prompt, ask))
    }
}

/// Recorded replies of a role, by key.
pub type ReplyMap<R> = BTreeMap<<R as Role>::Key, <R as Role>::Recorded>;

/// A role's replay source: the model the log named and the replies it recorded (no request is
/// sent).
pub struct Replies<R: Role> {
    pub model: String,
    pub replies: Arc<ReplyMap<R>>,
}

impl<R: Role> Replies<R> {
    pub fn new(model: impl Into<String>, replies: Arc<ReplyMap<R>>) -> Self {
        Self {
            model: model.into(),
            replies,
        }
    }

    /// The recorded reply under `key`.
    pub fn get(&self, key: &R::Key) -> Option<&R::Recorded> {
        self.replies.get(key)
    }
}

/// Who answers a role in this run.
#[derive(Resource)]
pub enum ChatModel<R: Role> {
    /// The role asks no chat model (the built-in review, the sampler, another planner).
    None,
    Live(LiveAgent<R>),
    Replay(Replies<R>),
}

// Not derived: the derive would ask every role type to be `Default`.
#[allow(clippy::derivable_impls)]
impl<R: Role> Default for ChatModel<R> {
    fn default() -> Self {
        Self::None
    }
}

impl<R: Role> ChatModel<R> {
    /// The live chat model, if it answers.
    pub fn live(&self) -> Option<&LiveAgent<R>> {
        match self {
            Self::Live(l) => Some(l),
            _ => None,
        }
    }

    /// The recorded replies, if they answer (replay).
    pub fn replay(&self) -> Option<&Replies<R>> {
        match self {
            Self::Replay(r) => Some(r),
            _ => None,
        }
    }

    /// Whether a chat model answers (live or replayed).
    pub fn is_chat_model(&self) -> bool {
        !matches!(self, Self::None)
    }

    /// The model's name, if a chat model answers.
    pub fn model(&self) -> Option<&str> {
        match self {
            Self::None => None,
            Self::Live(l) => Some(&l.model),
            Self::Replay(r) => Some(&r.model),
        }
    }

    /// Run condition: a live chat model answers.
    pub fn is_live(model: Res<Self>) -> bool {
        model.live().is_some()
    }

    /// Run condition: recorded replies answer.
    pub fn is_replay(model: Res<Self>) -> bool {
        model.replay().is_some()
    }
}

/// The parts every chat-model role shares: its [`ChatModel<R>`] (none until the run's assembly
/// sets it), its counters into the trajectory, its exchanges published as messages. The role's
/// own systems (asking, collecting, concluding) come with the role's crate plugin.
pub struct LlmRolePlugin<R>(PhantomData<fn() -> R>);

impl<R> Default for LlmRolePlugin<R> {
    fn default() -> Self {
        Self(PhantomData)
    }
}

impl<R: Role> Plugin for LlmRolePlugin<R> {
    fn build(&self, app: &mut App) {
        // Counters and exchanges touch only the role's own component and field; the exchanges
        // of different roles go to different channels, in any order between roles.
        app.init_resource::<ChatModel<R>>()
            .add_message::<AgentExchange>()
            .add_systems(
                Update,
                (
                    annotate_counts::<R>.run_if(|m: Res<ChatModel<R>>| R::counted(&m)),
                    publish_exchanges::<R>,
                )
                    .in_set(EvaluateSystems::Annotate)
                    .ambiguous_with(EvaluateSystems::Annotate),
            );
    }
}

/// The role's counters of every episode that just ended, into its trajectory.
pub fn annotate_counts<R: Role>(mut ended: Query<(&mut Finished, &R::State), Added<Finished>>) {
    for (mut f, s) in &mut ended {
        *R::slot(&mut f.0) = Some(R::counts(s).clone());
    }
}

/// The exchanges the role's episodes used this tick, as messages (in query order; each
/// episode's in the order it used them).
pub fn publish_exchanges<R: Role>(
    mut episodes: Query<&mut R::State>,
    mut out: MessageWriter<AgentExchange>,
) {
    for mut s in &mut episodes {
        // Looked at without marking the component changed; taken only when there is something.
        if R::outbox(s.bypass_change_detection()).is_empty() {
            continue;
        }
        out.write_batch(std::mem::take(R::outbox(&mut s)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynaplan_core::exchange::ExchangeRole;

    /// A role of the test: the guard's key and record shape, counters into `guard_agent`.
    struct Echo;

    #[derive(Component, Default)]
    struct EchoState {
        counts: AgentCounts,
        outbox: Vec<AgentExchange>,
    }

    impl Role for Echo {
        const NAME: &'static str = "echo";
        const WAITING: Phase = Phase::Reviewing;
        type Key = (u64, u32);
        type Recorded = (String, bool);
        type State = EchoState;
        type Ask<'a> = &'a str;
        type Context<'a> = ();
        type Output = usize;
        fn request(system_prompt: &str, ask: &&str) -> ChatRequest {
            ChatRequest::new(system_prompt.to_string(), ask.to_string())
        }
        fn parse(text: &str, _: &()) -> usize {
            text.len()
        }
        fn counts(s: &EchoState) -> &AgentCounts {
            &s.counts
        }
        fn outbox(s: &mut EchoState) -> &mut Vec<AgentExchange> {
            &mut s.outbox
        }
        fn slot(t: &mut Trajectory) -> &mut Option<AgentCounts> {
            &mut t.guard_agent
        }
    }

    fn exchange(episode: u64, step: u32) -> AgentExchange {
        AgentExchange {
            episode,
            step,
            role: ExchangeRole::Guard,
            reply: format!("reply {episode}/{step}"),
            cached: step.is_multiple_of(2),
        }
    }

    fn trajectory(episode: u64) -> Trajectory {
        serde_json::from_value(serde_json::json!({
            "episode": episode, "seed": 0, "task": "t", "family": "f", "scene": "s",
            "combo": 0, "planner": "p", "success": false, "end": null, "num_steps": 0,
            "reference_length": 0, "horizon_length": 0, "goal_progress": 0.0, "steps": [],
        }))
        .unwrap()
    }

    fn app() -> App {
        let mut app = App::new();
        app.add_plugins(LlmRolePlugin::<Echo>::default());
        app
    }

    fn published(app: &App) -> Vec<AgentExchange> {
        let msgs = app.world().resource::<Messages<AgentExchange>>();
        msgs.iter_current_update_messages().cloned().collect()
    }

    #[test]
    fn exchanges_are_published_once_in_order_and_the_outbox_empties() {
        let mut app = app();
        let a = app
            .world_mut()
            .spawn(EchoState {
                outbox: vec![exchange(0, 1), exchange(0, 2)],
                ..Default::default()
            })
            .id();
        app.update();
        assert_eq!(published(&app), vec![exchange(0, 1), exchange(0, 2)]);
        assert!(app.world().get::<EchoState>(a).unwrap().outbox.is_empty());
        app.world_mut()
            .get_mut::<EchoState>(a)
            .unwrap()
            .outbox
            .push(exchange(0, 3));
        app.update();
        assert_eq!(published(&app), vec![exchange(0, 3)]);
        app.update();
        assert_eq!(published(&app), vec![]);
    }

    #[test]
    fn counters_go_into_the_trajectory_only_when_a_chat_model_answers() {
        let counts = AgentCounts {
            faults: 1,
            unusable: 2,
            cached: 3,
        };
        for replayed in [false, true] {
            let mut app = app();
            if replayed {
                app.insert_resource(ChatModel::<Echo>::Replay(Replies::new("m", Arc::default())));
            }
            let e = app
                .world_mut()
                .spawn((
                    EchoState {
                        counts: counts.clone(),
                        ..Default::default()
                    },
                    Finished(trajectory(4)),
                ))
                .id();
            app.update();
            let got = &app.world().get::<Finished>(e).unwrap().0.guard_agent;
            assert_eq!(
                got,
                &replayed.then(|| counts.clone()),
                "replayed {replayed}"
            );
        }
    }

    #[test]
    fn a_fault_is_recorded_with_the_common_prefix_and_a_reply_by_the_role() {
        let fault = ChatOutcome::Fault(dynaplan_llm::AgentFault {
            kind: dynaplan_llm::FaultKind::Timeout,
            attempts: 3,
            message: "timed out".into(),
            latency_ms: 9,
        });
        assert_eq!(
            outcome_text::<Echo>(&fault),
            "agent fault after 3 attempt(s): timed out"
        );
        let model = ChatModel::<Echo>::Replay(Replies::new(
            "m",
            Arc::new([((1, 2), ("x".to_string(), true))].into()),
        ));
        assert_eq!(model.model(), Some("m"));
        assert!(model.is_chat_model() && model.live().is_none());
        assert_eq!(model.replay().unwrap().get(&(1, 2)).unwrap().0, "x");
        assert!(!ChatModel::<Echo>::default().is_chat_model());
    }
}
