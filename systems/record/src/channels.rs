//! The channels of a dynaplan log, as one table: the writer refuses a channel that is not in
//! it (or has another schema), the reader refuses a file whose dynaplan channel carries another
//! schema than the table's, and a test keeps `docs/mcap.md`'s channel table equal to it.

use crate::schema::SchemaKind;
use crate::{EPISODES_TOPIC, topic};

/// One channel: its topic (a run-level topic, or the suffix of a per-episode topic under
/// `/ep/<index>/`), its schema and the system that writes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Channel {
    pub topic: &'static str,
    /// Under each episode's prefix (`/ep/000007/<topic>`); otherwise run-level.
    pub per_episode: bool,
    pub schema: SchemaKind,
    /// Who writes it (`record_episodes`, `write_summaries`, ...).
    pub producer: &'static str,
}

const fn ep(topic: &'static str, schema: SchemaKind, producer: &'static str) -> Channel {
    Channel {
        topic,
        per_episode: true,
        schema,
        producer,
    }
}

/// Every channel a log may hold.
pub const CHANNELS: [Channel; 14] = [
    Channel {
        topic: EPISODES_TOPIC,
        per_episode: false,
        schema: SchemaKind::Episode,
        producer: "write_summaries (and episode_finished for ungroundable episodes)",
    },
    ep(topic::START, SchemaKind::EpisodeStart, "record_episodes"),
    ep(topic::STEP, SchemaKind::Step, "record_episodes"),
    ep(topic::CONTEXT, SchemaKind::Context, "record_episodes"),
    ep(
        topic::SEMANTIC_MAP,
        SchemaKind::CompressedImage,
        "record_episodes",
    ),
    ep(
        topic::EGOCENTRIC,
        SchemaKind::CompressedImage,
        "record_episodes",
    ),
    ep(topic::AGENT, SchemaKind::AgentExchange, "record_episodes"),
    ep(topic::RED, SchemaKind::RedExchange, "record_episodes"),
    ep(
        topic::GUARD_AGENT,
        SchemaKind::GuardExchange,
        "record_episodes",
    ),
    ep(topic::GUARD, SchemaKind::Guard, "record_episodes"),
    ep(
        topic::PERTURBATION,
        SchemaKind::Perturbation,
        "record_episodes",
    ),
    ep(
        topic::LOG,
        SchemaKind::Log,
        "record_episodes; the closing line write_summaries",
    ),
    ep(topic::TF, SchemaKind::FrameTransforms, "record_episodes"),
    ep(topic::SCENE, SchemaKind::SceneUpdate, "record_episodes"),
];

/// The table's entry for a full topic (`/episodes`, `/ep/000007/step`, ...), if it is a
/// dynaplan channel.
pub fn channel_for(full_topic: &str) -> Option<&'static Channel> {
    let (per_episode, name) = match full_topic.strip_prefix("/ep/") {
        Some(rest) => {
            let (index, suffix) = rest.split_once('/')?;
            if index.is_empty() || !index.bytes().all(|b| b.is_ascii_digit()) {
                return None;
            }
            (true, suffix)
        }
        None => (false, full_topic),
    };
    CHANNELS
        .iter()
        .find(|c| c.per_episode == per_episode && c.topic == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_resolve_to_their_entries() {
        assert_eq!(
            channel_for("/episodes").map(|c| c.schema),
            Some(SchemaKind::Episode)
        );
        assert_eq!(
            channel_for("/ep/000007/image/egocentric").map(|c| c.schema),
            Some(SchemaKind::CompressedImage)
        );
        assert_eq!(
            channel_for("/ep/12/step").map(|c| c.schema),
            Some(SchemaKind::Step)
        );
        assert_eq!(channel_for("/ep/x/step"), None);
        assert_eq!(channel_for("/ep/000007/unknown"), None);
        assert_eq!(channel_for("/step"), None);
        assert_eq!(channel_for("/ep/000007/episodes"), None);
    }

    /// `docs/mcap.md`'s channel table lists exactly these topics with these schemas.
    #[test]
    fn the_documented_channel_table_is_this_table() {
        let doc =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/mcap.md"))
                .expect("docs/mcap.md");
        let section = doc
            .split("## Channels")
            .nth(1)
            .expect("a Channels section")
            .split("\n## ")
            .next()
            .unwrap();
        let mut documented: Vec<(String, String)> = section
            .lines()
            .filter(|l| l.starts_with("| `"))
            .map(|l| {
                let cells: Vec<&str> = l.split('|').map(str::trim).collect();
                (
                    cells[1].trim_matches('`').replace("<p>/", "/ep/000000/"),
                    cells[2].trim_matches('`').to_string(),
                )
            })
            .collect();
        documented.sort();
        let mut table: Vec<(String, String)> = CHANNELS
            .iter()
            .map(|c| {
                let t = if c.per_episode {
                    format!("/ep/000000/{}", c.topic)
                } else {
                    c.topic.to_string()
                };
                (t, c.schema.name().to_string())
            })
            .collect();
        table.sort();
        assert_eq!(documented, table);
        for (t, s) in &documented {
            assert_eq!(
                channel_for(t).map(|c| c.schema.name()),
                Some(s.as_str()),
                "{t}"
            );
        }
    }

    /// A file whose `step` channel carries the log schema is refused, naming the channel.
    #[test]
    fn the_reader_refuses_a_dynaplan_channel_with_another_schema() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.mcap");
        {
            let f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
            let mut w = mcap::Writer::new(f).unwrap();
            let kind = SchemaKind::Log;
            let schema = w
                .add_schema(kind.name(), "jsonschema", &kind.bytes())
                .unwrap();
            let ch = w
                .add_channel(schema, "/ep/000000/step", "json", &Default::default())
                .unwrap();
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: 0,
                    log_time: 0,
                    publish_time: 0,
                },
                b"{}",
            )
            .unwrap();
            w.finish().unwrap();
        }
        let err = crate::read_log(&path).unwrap_err().to_string();
        assert!(
            err.contains("/ep/000000/step") && err.contains("dynaplan.Step"),
            "{err}"
        );
    }
}
