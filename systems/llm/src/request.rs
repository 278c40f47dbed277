//! Chat requests and their exact OpenAI wire body.

use std::sync::Arc;

use base64::Engine as _;
use serde::Serialize;
use serde_json::Value;

use crate::config::{ClientConfig, Constrain, ImageMode};

/// PNG image bytes, sent as a `data:image/png;base64,...` image content part.
///
/// Cheap to clone (the bytes are shared), so one rendered image can go to
/// several agents.
#[derive(Clone, PartialEq, Eq, Hash)]
pub struct ImagePng(Arc<[u8]>);

impl ImagePng {
    /// Wraps PNG bytes (not checked: the server judges them).
    pub fn new(bytes: impl Into<Arc<[u8]>>) -> Self {
        Self(bytes.into())
    }

    /// The PNG bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.0
    }

    /// The `data:` URL sent on the wire.
    pub fn data_url(&self) -> String {
        format!(
            "data:image/png;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&self.0)
        )
    }
}

impl std::fmt::Debug for ImagePng {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ImagePng({} bytes)", self.0.len())
    }
}

impl From<Vec<u8>> for ImagePng {
    fn from(bytes: Vec<u8>) -> Self {
        Self::new(bytes)
    }
}

/// A JSON schema the reply must follow ([`Constrain::Schema`]).
#[derive(Clone, Debug, PartialEq)]
pub struct JsonSchema {
    /// Schema name (`json_schema.name`): letters, digits, `_` and `-`.
    pub name: String,
    /// The schema itself.
    pub schema: Value,
}

/// One chat-completions request: a system message and one user message made of
/// a text part followed by zero or more image parts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ChatRequest {
    /// System message (plain text); omitted from the body when empty.
    pub system: String,
    /// Text of the user message.
    pub user_text: String,
    /// Images appended after the text part, in order.
    pub images: Vec<ImagePng>,
    /// The schema of the reply, sent under [`Constrain::Schema`] (ignored otherwise).
    pub schema: Option<Arc<JsonSchema>>,
}

impl ChatRequest {
    /// A text-only request.
    pub fn new(system: impl Into<String>, user_text: impl Into<String>) -> Self {
        Self {
            system: system.into(),
            user_text: user_text.into(),
            images: Vec::new(),
            schema: None,
        }
    }

    /// Adds an image part.
    pub fn with_image(mut self, image: ImagePng) -> Self {
        self.images.push(image);
        self
    }

    /// Sets the reply schema.
    pub fn with_schema(mut self, name: impl Into<String>, schema: Value) -> Self {
        self.schema = Some(Arc::new(JsonSchema {
            name: name.into(),
            schema,
        }));
        self
    }
}

/// How `response_format` carries a schema.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SchemaForm {
    /// `{"type": "json_schema", "json_schema": {"name", "schema", "strict": true}}` (OpenAI,
    /// vLLM, llama.cpp's server).
    #[default]
    JsonSchema,
    /// `{"type": "json_object", "schema": ...}` (llama-cpp-python's server).
    JsonObjectSchema,
}

/// What the client currently sends: the configuration as adjusted by what the server said
/// (image fallback, reasoning-model detection, schema form).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wire {
    /// Send image parts.
    pub images: bool,
    /// `max_completion_tokens`, no `temperature`.
    pub reasoning: bool,
    /// How a schema is sent.
    pub schema_form: SchemaForm,
}

impl Wire {
    /// The wire options a configuration starts with.
    pub fn of(config: &ClientConfig) -> Self {
        Self {
            images: config.images != ImageMode::Off,
            reasoning: config.reasoning_model,
            schema_form: SchemaForm::JsonSchema,
        }
    }
}

// Typed body: field order is fixed by these declarations, so the bytes (and the
// cache key) do not depend on serde_json's map features.
#[derive(Serialize)]
struct Body<'a> {
    model: &'a str,
    messages: Vec<Message<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    temperature: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_tokens: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_completion_tokens: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    response_format: Option<ResponseFormat<'a>>,
}

#[derive(Serialize)]
struct Message<'a> {
    role: &'static str,
    content: Content<'a>,
}

#[derive(Serialize)]
#[serde(untagged)]
enum Content<'a> {
    Text(&'a str),
    Parts(Vec<Part<'a>>),
}

#[derive(Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
enum Part<'a> {
    Text { text: &'a str },
    ImageUrl { image_url: ImageUrl },
}

#[derive(Serialize)]
struct ImageUrl {
    url: String,
}

#[derive(Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
enum ResponseFormat<'a> {
    JsonObject {
        #[serde(skip_serializing_if = "Option::is_none")]
        schema: Option<&'a Value>,
    },
    JsonSchema {
        json_schema: NamedSchema<'a>,
    },
}

#[derive(Serialize)]
struct NamedSchema<'a> {
    name: &'a str,
    schema: &'a Value,
    strict: bool,
}

/// The exact JSON body bytes POSTed for `req` under `config` (before the client has adjusted
/// anything to what a server said; see [`request_body_with`]).
pub fn request_body(config: &ClientConfig, req: &ChatRequest) -> Vec<u8> {
    request_body_with(config, req, Wire::of(config))
}

/// The JSON body bytes for `req` under `config` with the wire options `wire`.
///
/// The user message content is a plain string when no images are sent (none attached, or
/// `wire.images` off), and an array of parts (`text` first, then one `image_url` per image)
/// otherwise.
pub fn request_body_with(config: &ClientConfig, req: &ChatRequest, wire: Wire) -> Vec<u8> {
    let mut messages = Vec::with_capacity(2);
    if !req.system.is_empty() {
        messages.push(Message {
            role: "system",
            content: Content::Text(&req.system),
        });
    }
    let content = if req.images.is_empty() || !wire.images {
        Content::Text(&req.user_text)
    } else {
        let mut parts = Vec::with_capacity(1 + req.images.len());
        parts.push(Part::Text {
            text: &req.user_text,
        });
        parts.extend(req.images.iter().map(|img| Part::ImageUrl {
            image_url: ImageUrl {
                url: img.data_url(),
            },
        }));
        Content::Parts(parts)
    };
    messages.push(Message {
        role: "user",
        content,
    });
    let response_format = match (config.constrain, req.schema.as_deref()) {
        (Constrain::None, _) => None,
        (Constrain::Json, _) | (Constrain::Schema, None) => {
            Some(ResponseFormat::JsonObject { schema: None })
        }
        (Constrain::Schema, Some(s)) => Some(match wire.schema_form {
            SchemaForm::JsonSchema => ResponseFormat::JsonSchema {
                json_schema: NamedSchema {
                    name: &s.name,
                    schema: &s.schema,
                    strict: true,
                },
            },
            SchemaForm::JsonObjectSchema => ResponseFormat::JsonObject {
                schema: Some(&s.schema),
            },
        }),
    };
    let body = Body {
        model: &config.model,
        messages,
        temperature: (!wire.reasoning).then_some(config.temperature),
        max_tokens: (!wire.reasoning).then_some(config.max_tokens),
        max_completion_tokens: wire.reasoning.then_some(config.max_tokens),
        response_format,
    };
    serde_json::to_vec(&body).expect("serialising a chat body cannot fail")
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{Value, json};

    #[test]
    fn text_only_body_has_plain_string_content_and_no_response_format() {
        let cfg = ClientConfig::new("http://x/v1", "m");
        let body: Value =
            serde_json::from_slice(&request_body(&cfg, &ChatRequest::new("sys", "hello"))).unwrap();
        assert_eq!(
            body,
            json!({
                "model": "m",
                "messages": [
                    {"role": "system", "content": "sys"},
                    {"role": "user", "content": "hello"}
                ],
                "temperature": 0.0,
                "max_tokens": 512
            })
        );
    }

    #[test]
    fn empty_system_is_omitted_and_json_mode_adds_response_format() {
        let mut cfg = ClientConfig::new("http://x/v1", "m");
        cfg.constrain = Constrain::Json;
        let body: Value =
            serde_json::from_slice(&request_body(&cfg, &ChatRequest::new("", "u"))).unwrap();
        assert_eq!(body["messages"].as_array().unwrap().len(), 1);
        assert_eq!(body["response_format"], json!({"type": "json_object"}));
    }

    #[test]
    fn images_off_sends_a_plain_string_and_reasoning_drops_temperature() {
        let mut cfg = ClientConfig::new("http://x/v1", "m");
        cfg.images = ImageMode::Off;
        cfg.reasoning_model = true;
        cfg.max_tokens = 99;
        let req = ChatRequest::new("s", "u").with_image(ImagePng::new(vec![1u8]));
        let body: Value = serde_json::from_slice(&request_body(&cfg, &req)).unwrap();
        assert_eq!(body["messages"][1]["content"], json!("u"));
        assert_eq!(body["max_completion_tokens"], 99);
        assert!(body.get("max_tokens").is_none() && body.get("temperature").is_none());
    }

    #[test]
    fn schema_is_sent_in_either_form() {
        let mut cfg = ClientConfig::new("http://x/v1", "m");
        cfg.constrain = Constrain::Schema;
        let schema = json!({"type": "object", "properties": {"a": {"enum": ["x"]}}});
        let req = ChatRequest::new("s", "u").with_schema("act", schema.clone());
        let openai: Value = serde_json::from_slice(&request_body(&cfg, &req)).unwrap();
        assert_eq!(
            openai["response_format"],
            json!({"type": "json_schema", "json_schema": {"name": "act", "schema": schema, "strict": true}})
        );
        let wire = Wire {
            schema_form: SchemaForm::JsonObjectSchema,
            ..Wire::of(&cfg)
        };
        let llama: Value = serde_json::from_slice(&request_body_with(&cfg, &req, wire)).unwrap();
        assert_eq!(
            llama["response_format"],
            json!({"type": "json_object", "schema": schema})
        );
        // No schema on the request: plain JSON mode.
        let plain: Value =
            serde_json::from_slice(&request_body(&cfg, &ChatRequest::new("s", "u"))).unwrap();
        assert_eq!(plain["response_format"], json!({"type": "json_object"}));
    }

    #[test]
    fn body_bytes_are_deterministic() {
        let cfg = ClientConfig::new("http://x/v1", "m");
        let req = ChatRequest::new("s", "u").with_image(ImagePng::new(vec![1u8, 2, 3]));
        assert_eq!(request_body(&cfg, &req), request_body(&cfg, &req));
    }
}
