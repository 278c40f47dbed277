//! The SFT files lay a sample out exactly as the live `openai` request does: the same user
//! text (header and context encoding), then the same images in the same order (semantic map,
//! first-person view, episodic frames oldest first). messages.jsonl: every content an array of
//! parts, `file://` or `data:` image URLs, an `images` column; sharegpt.jsonl: the text, then
//! one `<image>` per image.

mod support;
use dynaplan::jobs;
use dynaplan::runner::{GuardKind, PlannerKind, RunConfig};
use dynaplan::sft::ImageUrls;
use serde_json::Value;
use support::*;

fn synthesize(
    urls: ImageUrls,
    dir: &std::path::Path,
) -> Vec<dynaplan_llm::testing::RecordedRequest> {
    let lib = lib();
    let ci = combo(&lib, "clean_microwave");
    let server = plan_server(reference_plan(&lib, ci));
    let mut c = client(&server.base_url());
    c.images = dynaplan_llm::ImageMode::On;
    let base = RunConfig {
        planner: PlannerKind::OpenAi(Box::new(c)),
        episodes: 1,
        combos: Some(vec![ci]),
        image_urls: urls,
        ..Default::default()
    };
    let cfg = jobs::synthesis_config(base, 1, GuardKind::Builtin);
    let (results, _) = jobs::synthesize(&lib, &cfg, dir, |_| {}).unwrap();
    assert!(results[0].success);
    server.requests()
}

/// The data URL of PNG bytes, as the live request sends them.
fn data_url(png: Vec<u8>) -> String {
    dynaplan_llm::ImagePng::new(png).data_url()
}

fn check(urls: ImageUrls) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s1");
    let reqs = synthesize(urls, &dir);
    let live: Vec<(String, Vec<String>)> = reqs
        .iter()
        .map(|r| {
            let body = r.json().unwrap();
            let parts = body["messages"][1]["content"].as_array().unwrap().clone();
            assert_eq!(parts[0]["type"], "text");
            let images = parts[1..]
                .iter()
                .map(|p| p["image_url"]["url"].as_str().unwrap().to_string())
                .collect();
            (parts[0]["text"].as_str().unwrap().to_string(), images)
        })
        .collect();
    let sft = dir.join("sft");
    let messages = std::fs::read_to_string(sft.join("messages.jsonl")).unwrap();
    let sharegpt = std::fs::read_to_string(sft.join("sharegpt.jsonl")).unwrap();
    let mut n = 0;
    for (m, g) in messages.lines().zip(sharegpt.lines()) {
        let m: Value = serde_json::from_str(m).unwrap();
        let g: Value = serde_json::from_str(g).unwrap();
        for turn in m["messages"].as_array().unwrap() {
            assert!(turn["content"].is_array(), "{turn}");
        }
        let parts = m["messages"][1]["content"].as_array().unwrap();
        let text = parts[0]["text"].as_str().unwrap();
        let (_, live_images) = live
            .iter()
            .find(|(t, _)| t == text)
            .expect("the sample's text is a live request's text");
        let images: Vec<String> = parts[1..]
            .iter()
            .map(|p| {
                let url = p["image_url"]["url"].as_str().unwrap();
                match urls {
                    ImageUrls::Data => url.to_string(),
                    ImageUrls::File => {
                        let path = url.strip_prefix("file://").unwrap();
                        assert!(std::path::Path::new(path).is_absolute());
                        data_url(std::fs::read(path).unwrap())
                    }
                }
            })
            .collect();
        assert_eq!(&images, live_images, "same images in the same order");
        let column: Vec<&str> = m["images"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(column.len(), images.len());
        if urls == ImageUrls::File {
            for (p, url) in column.iter().zip(&parts[1..]) {
                assert_eq!(
                    format!("file://{p}"),
                    url["image_url"]["url"].as_str().unwrap()
                );
            }
        }
        let human = g["conversations"][1]["value"].as_str().unwrap();
        assert_eq!(human, format!("{text}{}", "<image>".repeat(images.len())));
        let rel: Vec<String> = g["images"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap().to_string())
            .collect();
        for (r, img) in rel.iter().zip(&images) {
            assert_eq!(&data_url(std::fs::read(sft.join(r)).unwrap()), img, "{r}");
        }
        n += 1;
    }
    assert!(n >= 3, "{n} samples");
}

#[test]
fn file_urls_follow_the_live_request_layout() {
    check(ImageUrls::File);
}

#[test]
fn data_urls_follow_the_live_request_layout() {
    check(ImageUrls::Data);
}
