//! Reading a server's answer: the chat-completions body (content, reasoning, finish reason,
//! usage), HTTP error attempts, and `Retry-After` in its three forms.

use std::time::Duration;

use reqwest::header::HeaderMap;
use serde_json::Value;

use crate::cache::CachedReply;
use crate::outcome::{FINISH_LENGTH, FaultKind};

/// One failed attempt at a request.
pub(crate) struct AttemptError {
    pub(crate) kind: FaultKind,
    pub(crate) message: String,
    /// The whole response body of an HTTP error (for recognising what the server rejects).
    pub(crate) body: String,
    pub(crate) retryable: bool,
    pub(crate) retry_after: Option<Duration>,
}

impl AttemptError {
    pub(crate) fn fatal(kind: FaultKind, message: String) -> Self {
        Self {
            kind,
            message,
            body: String::new(),
            retryable: false,
            retry_after: None,
        }
    }

    pub(crate) fn retry(kind: FaultKind, message: String) -> Self {
        Self {
            retryable: true,
            ..Self::fatal(kind, message)
        }
    }
}

pub(crate) fn parse_chat_body(bytes: &[u8]) -> Result<CachedReply, AttemptError> {
    let bad = |m: String| AttemptError::fatal(FaultKind::BadBody, m);
    let value: Value = serde_json::from_slice(bytes)
        .map_err(|e| bad(format!("response is not JSON ({e}): {}", snippet(bytes))))?;
    if let Some(err) = value.get("error").filter(|e| !e.is_null()) {
        return Err(bad(format!("response carries an error: {err}")));
    }
    let choices = value
        .get("choices")
        .and_then(Value::as_array)
        .ok_or_else(|| {
            bad(format!(
                "response has no `choices` array: {}",
                snippet(bytes)
            ))
        })?;
    let Some(first) = choices.first() else {
        return Err(AttemptError::fatal(
            FaultKind::EmptyChoices,
            "response has an empty `choices` array".into(),
        ));
    };
    let finish_reason = first
        .get("finish_reason")
        .and_then(Value::as_str)
        .map(str::to_owned);
    let message = first.get("message");
    let reasoning = message
        .and_then(|m| {
            m.get("reasoning_content")
                .or_else(|| m.get("reasoning"))
                .and_then(Value::as_str)
        })
        .filter(|r| !r.is_empty())
        .map(str::to_owned);
    let content = match message.and_then(|m| m.get("content")) {
        Some(Value::String(s)) => s.clone(),
        // Some servers send content as an array of text parts.
        Some(Value::Array(parts)) => parts
            .iter()
            .filter_map(|p| p.get("text").and_then(Value::as_str))
            .collect(),
        // A reasoning model cut at the token limit before it answered: no content, the
        // reasoning so far beside it. A reply (cut) rather than a fault, so the caller sees why.
        Some(Value::Null) | None if finish_reason.as_deref() == Some(FINISH_LENGTH) => {
            String::new()
        }
        Some(other) => {
            return Err(bad(format!(
                "choices[0].message.content is not text: {other}"
            )));
        }
        None => return Err(bad("choices[0].message.content is missing".into())),
    };
    let usage = |k: &str| {
        value
            .get("usage")
            .and_then(|u| u.get(k))
            .and_then(Value::as_u64)
            .and_then(|n| u32::try_from(n).ok())
    };
    Ok(CachedReply {
        content,
        finish_reason,
        reasoning,
        prompt_tokens: usage("prompt_tokens"),
        completion_tokens: usage("completion_tokens"),
    })
}

/// `retry-after-ms` (milliseconds) or `Retry-After` (seconds, or an HTTP date: the wait until
/// then, zero if it has passed).
pub(crate) fn retry_after(headers: &HeaderMap) -> Option<Duration> {
    retry_after_at(headers, std::time::SystemTime::now())
}

pub(crate) fn retry_after_at(headers: &HeaderMap, now: std::time::SystemTime) -> Option<Duration> {
    let text = |name: &str| Some(headers.get(name)?.to_str().ok()?.trim().to_owned());
    let secs = |t: &str| {
        t.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0 && *v < 1e9)
    };
    if let Some(ms) = text("retry-after-ms").as_deref().and_then(secs) {
        return Some(Duration::from_secs_f64(ms / 1000.0));
    }
    let v = text("retry-after")?;
    if let Some(s) = secs(&v) {
        return Some(Duration::from_secs_f64(s));
    }
    let at = http_date(&v)?;
    Some(at.duration_since(now).unwrap_or(Duration::ZERO))
}

/// An HTTP date (RFC 9110 §5.6.7): the IMF-fixdate `Sun, 06 Nov 1994 08:49:37 GMT`, and the
/// obsolete RFC 850 (`Sunday, 06-Nov-94 08:49:37 GMT`) and asctime (`Sun Nov  6 08:49:37 1994`)
/// forms.
pub(crate) fn http_date(s: &str) -> Option<std::time::SystemTime> {
    const MONTHS: [&str; 12] = [
        "jan", "feb", "mar", "apr", "may", "jun", "jul", "aug", "sep", "oct", "nov", "dec",
    ];
    let month = |m: &str| {
        MONTHS
            .iter()
            .position(|x| m.eq_ignore_ascii_case(x))
            .map(|i| i as u32 + 1)
    };
    let words: Vec<&str> = s.split_whitespace().collect();
    let (day, mon, year, time): (u32, u32, i64, &str) = match words.as_slice() {
        // IMF-fixdate: Sun, 06 Nov 1994 08:49:37 GMT
        [_, d, m, y, t, "GMT"] => (d.parse().ok()?, month(m)?, y.parse::<i64>().ok()?, *t),
        // RFC 850: Sunday, 06-Nov-94 08:49:37 GMT
        [_, dmy, t, "GMT"] => {
            let mut p = dmy.split('-');
            let d = p.next()?.parse().ok()?;
            let m = month(p.next()?)?;
            let y: i64 = p.next()?.parse().ok()?;
            (d, m, if y < 70 { 2000 + y } else { 1900 + y }, *t)
        }
        // asctime: Sun Nov  6 08:49:37 1994
        [_, m, d, t, y] => (d.parse().ok()?, month(m)?, y.parse::<i64>().ok()?, *t),
        _ => return None,
    };
    let mut hms = time.split(':').map(|x| x.parse::<i64>().ok());
    let (h, mi, se) = (hms.next()??, hms.next()??, hms.next()??);
    if hms.next().is_some()
        || !(1..=31).contains(&day)
        || !(0..24).contains(&h)
        || !(0..60).contains(&mi)
        || !(0..=60).contains(&se)
        || !(1970..=9999).contains(&year)
    {
        return None;
    }
    // Days since 1970-01-01 (civil-from-days inverse, proleptic Gregorian).
    let (y, m) = if mon <= 2 {
        (year - 1, mon + 9)
    } else {
        (year, mon - 3)
    };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * i64::from(m) + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    let secs = days * 86_400 + h * 3600 + mi * 60 + se;
    let secs = u64::try_from(secs).ok()?;
    Some(std::time::UNIX_EPOCH + Duration::from_secs(secs))
}

pub(crate) fn snippet(bytes: &[u8]) -> String {
    const MAX: usize = 300;
    let text = String::from_utf8_lossy(bytes);
    if text.chars().count() <= MAX {
        text.into_owned()
    } else {
        let cut: String = text.chars().take(MAX).collect();
        format!("{cut}...")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use reqwest::header::HeaderValue;

    #[test]
    fn retry_after_prefers_ms_then_seconds_then_dates() {
        let mut h = HeaderMap::new();
        assert_eq!(retry_after(&h), None);
        h.insert("retry-after", HeaderValue::from_static("2"));
        assert_eq!(retry_after(&h), Some(Duration::from_secs(2)));
        h.insert("retry-after-ms", HeaderValue::from_static("250"));
        assert_eq!(retry_after(&h), Some(Duration::from_millis(250)));
        // 2015-10-21T07:28:00Z is 1445412480 s after the epoch.
        let at = std::time::UNIX_EPOCH + Duration::from_secs(1_445_412_480);
        for date in [
            "Wed, 21 Oct 2015 07:28:00 GMT",
            "Wednesday, 21-Oct-15 07:28:00 GMT",
            "Wed Oct 21 07:28:00 2015",
        ] {
            assert_eq!(http_date(date), Some(at), "{date}");
            let mut d = HeaderMap::new();
            d.insert("retry-after", HeaderValue::from_str(date).unwrap());
            let now = at - Duration::from_secs(7);
            assert_eq!(retry_after_at(&d, now), Some(Duration::from_secs(7)));
            // A date in the past: retry at once.
            let later = at + Duration::from_secs(60);
            assert_eq!(retry_after_at(&d, later), Some(Duration::ZERO));
        }
        for bad in [
            "soon",
            "Wed, 32 Oct 2015 07:28:00 GMT",
            "Wed, 21 Foo 2015 07:28:00 GMT",
            "-3",
        ] {
            let mut d = HeaderMap::new();
            d.insert("retry-after", HeaderValue::from_str(bad).unwrap());
            assert_eq!(retry_after(&d), None, "{bad}");
        }
    }

    #[test]
    fn null_content_cut_at_the_limit_is_a_cut_reply_with_its_reasoning() {
        let r = parse_chat_body(
            br#"{"choices":[{"message":{"content":null,"reasoning_content":"let me think"},"finish_reason":"length"}],"usage":{"prompt_tokens":900,"completion_tokens":64}}"#,
        )
        .ok()
        .unwrap();
        assert_eq!(r.content, "");
        assert_eq!(r.finish_reason.as_deref(), Some("length"));
        assert_eq!(r.reasoning.as_deref(), Some("let me think"));
        assert_eq!(
            (r.prompt_tokens, r.completion_tokens),
            (Some(900), Some(64))
        );
        let r = parse_chat_body(
            br#"{"choices":[{"message":{"content":"{}","reasoning":"r"},"finish_reason":"stop"}]}"#,
        )
        .ok()
        .unwrap();
        assert_eq!(r.reasoning.as_deref(), Some("r"));
    }

    #[test]
    fn parses_content_parts_and_rejects_null_content() {
        let ok = parse_chat_body(
            br#"{"choices":[{"message":{"content":[{"type":"text","text":"a"},{"type":"text","text":"b"}]},"finish_reason":"stop"}]}"#,
        )
        .ok()
        .unwrap();
        assert_eq!(ok.content, "ab");
        let err = parse_chat_body(br#"{"choices":[{"message":{"content":null}}]}"#)
            .err()
            .unwrap();
        assert_eq!(err.kind, FaultKind::BadBody);
    }
}
