//! `GET /openapi.json`.

use serde_json::{json, Value};

pub fn document() -> Value {
    let error = json!({"type": "object", "properties": {"error": {"type": "string"}, "kind": {"type": "string"}}, "required": ["error"]});
    let err = |d: &str| json!({"description": d, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}});
    json!({
        "openapi": "3.0.3",
        "info": {"title": "grid-agent", "version": env!("CARGO_PKG_VERSION"),
                 "description": "Operates a Grid2Op power grid with SMAAC (or a baseline): one observation in, one topology action out."},
        "paths": {
            "/act": {"post": {
                "summary": "Decide on an observation",
                "description": "Without episode_id the call is stateless: the agent's history is this observation repeated and no goal is pending. With one, the server keeps that episode's history and pending goal.",
                "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ActRequest"}}}},
                "responses": {
                    "200": {"description": "the action", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/ActResponse"}}}},
                    "400": err("malformed JSON"),
                    "404": err("unknown episode"),
                    "408": err("the decision took longer than --request-timeout"),
                    "413": err("body larger than --body-limit"),
                    "415": err("a body whose Content-Type is not application/json"),
                    "422": err("observation or forecast that does not fit the model's grid, non-finite or out-of-range values (calendar fields, delta_time, rho, negative cooldowns), bad topology, unknown model"),
                    "500": err("agent failure (a generic message; the server logs the cause)")
                }}},
            "/episodes": {"post": {
                "summary": "Start an episode",
                "requestBody": {"required": false, "content": {"application/json": {"schema": {"type": "object", "properties": {"model": {"type": "string"}}}}}},
                "responses": {"201": {"description": "created", "content": {"application/json": {"schema": {"type": "object", "properties": {"episode_id": {"type": "string"}, "ttl_s": {"type": "integer"}}}}}},
                              "422": err("unknown model"), "429": err("too many episodes held")}}},
            "/episodes/{id}": {"delete": {"summary": "End an episode", "parameters": [{"name": "id", "in": "path", "required": true, "schema": {"type": "string"}}],
                                          "responses": {"204": {"description": "deleted"}, "404": err("unknown episode")}}},
            "/healthz": {"get": {"summary": "Liveness", "responses": {"200": {"description": "ok"}}}},
            "/readyz": {"get": {"summary": "Readiness (models loaded)", "responses": {"200": {"description": "ready"}, "503": {"description": "not ready"}}}},
            "/metrics": {"get": {"summary": "Prometheus metrics", "responses": {"200": {"description": "text exposition format"}}}},
            "/v1/models": {"get": {"summary": "Loaded models", "responses": {"200": {"description": "the models"}}}},
            "/openapi.json": {"get": {"summary": "This document", "responses": {"200": {"description": "OpenAPI 3"}}}}
        },
        "components": {"schemas": {
            "Error": error,
            "ActRequest": {"type": "object", "required": ["observation"], "properties": {
                "observation": {"type": "object", "description": "Grid2Op's obs.to_json()"},
                "forecast": {"type": "object", "nullable": true, "required": ["load_p", "load_q", "prod_p", "prod_v"],
                    "description": "optional horizon-1 forecast, as Grid2Op's obs.get_forecasted_inj() (prod_v in kV): the search agents simulate with it instead of the current injections",
                    "properties": {"load_p": {"type": "array", "items": {"type": "number"}}, "load_q": {"type": "array", "items": {"type": "number"}},
                                   "prod_p": {"type": "array", "items": {"type": "number"}}, "prod_v": {"type": "array", "items": {"type": "number"}}}},
                "episode_id": {"type": "string"},
                "model": {"type": "string", "description": "model name (its environment); default: the first loaded"}}},
            "ActResponse": {"type": "object", "properties": {
                "action": {"type": "object", "description": "Grid2Op action dict, as act.as_serializable_dict() writes it ({} = do nothing)"},
                "episode_id": {"type": "string", "nullable": true},
                "model": {"type": "string"},
                "reason": {"type": "object", "properties": {"kind": {"type": "string", "enum": ["do_nothing", "reconnect", "goal_step", "greedy", "fallback", "recover", "prepare"]},
                    "hazard": {"type": "boolean"}, "max_rho": {"type": "number"}, "goal_active": {"type": "boolean"}, "new_goal": {"type": "boolean"},
                    "queue_len": {"type": "integer"}, "simulated_max_rho": {"type": "number", "nullable": true}, "note": {"type": "string", "nullable": true},
                    "forecast": {"type": "boolean", "description": "the decision's lookaheads used the forecast sent with the observation"}}},
                "latency_us": {"type": "integer"}}}
        }}
    })
}
