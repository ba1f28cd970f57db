//! `GET /openapi.json`, generated from the handlers' annotations and the body types of
//! [`crate::api`].

use axum::Json;
use utoipa::openapi::security::{Http, HttpAuthScheme, SecurityScheme};
use utoipa::{Modify, OpenApi};

use crate::api::{self, ErrorBody};
use crate::http;

#[derive(OpenApi)]
#[openapi(
    info(title = "grid-agent", description = "Operates a Grid2Op power grid with SMAAC (or a baseline): one observation in, one topology action out."),
    paths(http::act, http::create_episode, http::delete_episode, http::healthz, http::readyz, http::metrics, http::models, serve),
    components(schemas(api::ActRequest, api::ActResponse, api::Grid2OpObservation, api::Forecast, api::EpisodeRequest, api::EpisodeCreated,
                        api::ErrorBody, api::Readiness, api::Models, api::ModelInfo, agent::Reason, agent::DecisionKind)),
    modifiers(&BearerKey),
)]
struct ApiDoc;

/// The optional API key (`--api-key-file`): every route but the probes then needs it, and each
/// such operation says so. Every operation can also be answered 405 (another method on its path).
struct BearerKey;

/// The routes that never need the key (`http::authenticate`).
const OPEN: [&str; 2] = ["/healthz", "/readyz"];

impl Modify for BearerKey {
    fn modify(&self, doc: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::{security::SecurityRequirement, ContentBuilder, Ref, RefOr, ResponseBuilder};
        let components = doc.components.get_or_insert_with(Default::default);
        components.add_security_scheme("api_key", SecurityScheme::Http(Http::new(HttpAuthScheme::Bearer)));
        let error = || ContentBuilder::new().schema(Some(Ref::from_schema_name("ErrorBody"))).build();
        for (path, item) in doc.paths.paths.iter_mut() {
            for op in [&mut item.get, &mut item.post, &mut item.delete].into_iter().flatten() {
                if !OPEN.contains(&path.as_str()) {
                    op.security = Some(vec![SecurityRequirement::new("api_key", Vec::<String>::new())]);
                }
                let not_allowed =
                    ResponseBuilder::new().description("another method on this path").content("application/json", error()).build();
                op.responses.responses.entry("405".into()).or_insert(RefOr::T(not_allowed));
            }
        }
    }
}

pub fn document() -> utoipa::openapi::OpenApi {
    ApiDoc::openapi()
}

/// This document
#[utoipa::path(get, path = "/openapi.json", tag = "models",
    responses((status = 200, description = "OpenAPI 3.1", body = Object),
              (status = 401, description = "missing or wrong API key (when the server has one)", body = ErrorBody)))]
pub(crate) async fn serve() -> Json<utoipa::openapi::OpenApi> {
    Json(document())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_route_and_its_error_statuses_are_described() {
        let doc = serde_json::to_value(document()).unwrap();
        let paths = &doc["paths"];
        for (path, method) in [
            ("/act", "post"),
            ("/episodes", "post"),
            ("/episodes/{id}", "delete"),
            ("/healthz", "get"),
            ("/readyz", "get"),
            ("/metrics", "get"),
            ("/v1/models", "get"),
            ("/openapi.json", "get"),
        ] {
            assert!(paths[path][method].is_object(), "{method} {path}");
        }
        for status in ["200", "400", "401", "404", "408", "413", "415", "422", "500"] {
            let r = &paths["/act"]["post"]["responses"][status];
            assert!(r.is_object(), "/act {status}");
            if status != "200" {
                assert_eq!(r["content"]["application/json"]["schema"]["$ref"], "#/components/schemas/ErrorBody", "/act {status}");
            }
        }
        // what schemathesis found undocumented or unconstrained before the document was generated
        for status in ["400", "415", "422", "429"] {
            assert!(paths["/episodes"]["post"]["responses"][status].is_object(), "/episodes {status}");
        }
        assert_eq!(doc["components"]["schemas"]["ActRequest"]["properties"]["model"]["maxLength"], 256);
        assert_eq!(doc["components"]["schemas"]["EpisodeRequest"]["properties"]["model"]["maxLength"], 256);
        let schemas = &doc["components"]["schemas"];
        let obs_required: Vec<&str> =
            schemas["Grid2OpObservation"]["required"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
        for f in ["rho", "topo_vect", "month", "line_status", "time_next_maintenance"] {
            assert!(obs_required.contains(&f), "{f} required");
        }
        assert!(!obs_required.contains(&"delta_time"));
        assert_eq!(schemas["ActRequest"]["required"], serde_json::json!(["observation"]));
        let kinds = schemas["DecisionKind"]["enum"].as_array().unwrap();
        assert!(kinds.iter().any(|k| k == "prepare") && kinds.iter().any(|k| k == "do_nothing"));
        assert!(schemas["Reason"]["properties"]["simulated_max_rho"].is_object());
        assert_eq!(doc["info"]["version"], env!("CARGO_PKG_VERSION"));
        // the key's scheme on every protected operation, none on the probes; 405 everywhere
        for (path, item) in paths.as_object().unwrap() {
            for (method, op) in item.as_object().unwrap() {
                let secured = op["security"].as_array().is_some_and(|s| s.iter().any(|r| r.get("api_key").is_some()));
                assert_eq!(secured, !OPEN.contains(&path.as_str()), "{method} {path}: security");
                assert!(op["responses"]["405"].is_object(), "{method} {path}: 405");
            }
        }
        assert!(paths["/episodes/{id}"]["delete"]["responses"]["400"].is_object(), "an id that is not UTF-8 once decoded");
        assert!(paths["/act"]["post"]["responses"]["400"]["description"].as_str().unwrap().contains("duplicated key"));
    }
}
