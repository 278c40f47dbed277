//! `--constrain schema`: every planner request carries the answer's JSON schema, with
//! `primitive` an enum of the registered primitives and `args` an enum of the episode's object
//! list; replies that follow it run.

mod support;
use dynaplan_llm::Constrain;
use support::*;

#[test]
fn planner_requests_carry_the_episode_schema() {
    let lib = lib();
    let ci = combo(&lib, "clean_microwave");
    let server = plan_server(reference_plan(&lib, ci));
    let mut cfg = client(&server.base_url());
    cfg.constrain = Constrain::Schema;
    let r = run_openai(&lib, cfg, vec![ci], 1).remove(0);
    assert!(r.success);
    let app = dynaplan::runner::build_app(dynaplan_core::prelude::ExecMode::Symbolic);
    let registry = app
        .world()
        .resource::<dynaplan_core::prelude::PrimitiveRegistry>();
    let names: Vec<&str> = registry.iter().map(|p| p.name()).collect();
    assert_eq!(names.len(), 21);
    let reqs = server.requests();
    assert_eq!(reqs.len(), r.steps.len());
    for req in &reqs {
        let body = req.json().unwrap();
        let rf = &body["response_format"];
        assert_eq!(rf["type"], "json_schema", "{rf}");
        assert_eq!(rf["json_schema"]["name"], "dynaplan_action");
        let schema = &rf["json_schema"]["schema"];
        let prims: Vec<&str> = schema["properties"]["primitive"]["enum"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(prims, names);
        let objects = &context_of(req)["object_list"];
        assert_eq!(&schema["properties"]["args"]["items"]["enum"], objects);
        assert_eq!(schema["properties"]["args"]["maxItems"], 2);
        assert_eq!(
            schema["required"],
            serde_json::json!(["primitive", "args", "confidence", "rationale"])
        );
        assert_eq!(schema["additionalProperties"], false);
    }
}
