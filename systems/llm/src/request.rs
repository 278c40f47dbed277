//! Chat requests and their exact OpenAI wire body.

use std::sync::Arc;

use base64::Engine as _;
use serde::Serialize;

use crate::config::ClientConfig;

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

/// One chat-completions request: a system message and one user message made of
/// a text part followed by zero or more image parts.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct ChatRequest {
    /// System message (plain text); omitted from the body when empty.
    pub system: String,
    /// Text of the user message.
    pub user_text: String,
    /// Images appended after the text part, in order.
    pub images: Vec<ImagePng>,
}

impl ChatRequest {
    /// A text-only request.
    pub fn new(system: impl Into<String>, user_text: impl Into<String>) -> Self {
        Self {
            system: system.into(),
            user_text: user_text.into(),
            images: Vec::new(),
        }
    }

    /// Adds an image part.
    pub fn with_image(mut self, image: ImagePng) -> Self {
        self.images.push(image);
        self
    }
}

// Typed body: field order is fixed by these declarations, so the bytes (and the
// cache key) do not depend on serde_json's map features.
#[derive(Serialize)]
struct Body<'a> {
    model: &'a str,
    messages: Vec<Message<'a>>,
    temperature: f64,
    max_tokens: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    response_format: Option<ResponseFormat>,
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
struct ResponseFormat {
    #[serde(rename = "type")]
    kind: &'static str,
}

/// The exact JSON body bytes POSTed for `req` under `config`.
///
/// The user message content is a plain string when there are no images, and an
/// array of parts (`text` first, then one `image_url` per image) otherwise.
pub fn request_body(config: &ClientConfig, req: &ChatRequest) -> Vec<u8> {
    let mut messages = Vec::with_capacity(2);
    if !req.system.is_empty() {
        messages.push(Message {
            role: "system",
            content: Content::Text(&req.system),
        });
    }
    let content = if req.images.is_empty() {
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
    let body = Body {
        model: &config.model,
        messages,
        temperature: config.temperature,
        max_tokens: config.max_tokens,
        response_format: config.json_mode.then_some(ResponseFormat {
            kind: "json_object",
        }),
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
        cfg.json_mode = true;
        let body: Value =
            serde_json::from_slice(&request_body(&cfg, &ChatRequest::new("", "u"))).unwrap();
        assert_eq!(body["messages"].as_array().unwrap().len(), 1);
        assert_eq!(body["response_format"], json!({"type": "json_object"}));
    }

    #[test]
    fn body_bytes_are_deterministic() {
        let cfg = ClientConfig::new("http://x/v1", "m");
        let req = ChatRequest::new("s", "u").with_image(ImagePng::new(vec![1u8, 2, 3]));
        assert_eq!(request_body(&cfg, &req), request_body(&cfg, &req));
    }
}
