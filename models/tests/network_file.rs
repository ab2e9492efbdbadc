//! Loading and validating network files: clear errors that name the field.

mod common;

use common::{paper_network, scenario_path};
use models::{ModelError, Network};

fn paper_json() -> serde_json::Value {
    let text = std::fs::read_to_string(scenario_path("networks/paper-3.json")).expect("readable");
    serde_json::from_str(&text).expect("json")
}

fn error_of(value: &serde_json::Value) -> String {
    Network::from_json(&value.to_string())
        .expect_err("invalid network")
        .to_string()
}

#[test]
fn the_benchmark_loads_with_three_identical_buildings() {
    let network = paper_network();
    let names: Vec<_> = network.buildings.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["A", "B", "C"]);
    assert_eq!(network.buildings[0], network.buildings[1].clone_named("A"));
    // The derived values of SPEC §1.5.
    let b = &network.buildings[0];
    assert!((b.pipes.exchanger.conductance_w_k() - 1099.6).abs() < 0.05);
    assert!((b.pipes.supply.conductance_w_k() - 75.40).abs() < 0.005);
    assert!((b.pipes.service_supply.conductance_w_k() - 2.356).abs() < 0.0005);
}

trait CloneNamed {
    fn clone_named(&self, name: &str) -> Self;
}

impl CloneNamed for models::Building {
    fn clone_named(&self, name: &str) -> Self {
        let mut b = self.clone();
        b.name = name.to_owned();
        b
    }
}

#[test]
fn json_round_trips() {
    let network = paper_network();
    let again = Network::from_json(&network.to_json()).expect("round trip");
    assert_eq!(network, again);
}

#[test]
fn unknown_field_is_named() {
    let mut v = paper_json();
    v["buildings"][1]["colour"] = "red".into();
    let err = error_of(&v);
    assert!(err.contains("colour") && err.contains("line"), "{err}");
}

#[test]
fn negative_length_is_named_with_its_path() {
    let mut v = paper_json();
    v["buildings"][2]["pipes"]["F"]["length_m"] = (-40.0).into();
    let err = error_of(&v);
    assert!(err.contains("buildings[2].pipes.F.length_m = -40"), "{err}");
    assert!(err.contains("a number in (0, 100000] m"), "{err}");
}

/// Issue 8, item 7: a heat-transfer coefficient of 1e30 ran to a
/// "completed" run with T_b = 1e-11 K; it is out of its range now, and the
/// file, the field, the value (shortest form) and the range are named.
#[test]
fn an_implausible_parameter_names_file_field_value_and_range() {
    let mut v = paper_json();
    v["buildings"][0]["pipes"]["S2"]["heat_transfer_w_m2_k"] = 1e30.into();
    let dir = std::env::temp_dir().join(format!("models-range-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("hot.json");
    std::fs::write(&path, v.to_string()).expect("write");
    let err = Network::from_file(&path)
        .expect_err("implausible")
        .to_string();
    std::fs::remove_dir_all(&dir).ok();
    assert!(err.contains("hot.json: "), "{err}");
    assert!(
        err.contains("buildings[0].pipes.S2.heat_transfer_w_m2_k = 1e30: expected a number in [0, 10000] W/(m² K)"),
        "{err}"
    );
}

/// Every number of the network has a range: 1e30 anywhere is refused,
/// naming that field.
#[test]
fn every_number_of_the_network_has_a_plausible_range() {
    fn leaves(value: &serde_json::Value, path: String, out: &mut Vec<String>) {
        match value {
            serde_json::Value::Object(map) => {
                for (key, v) in map {
                    let sub = if path.is_empty() {
                        key.clone()
                    } else {
                        format!("{path}.{key}")
                    };
                    leaves(v, sub, out);
                }
            }
            serde_json::Value::Array(items) => {
                for (i, v) in items.iter().enumerate() {
                    leaves(v, format!("{path}[{i}]"), out);
                }
            }
            serde_json::Value::Number(_) => out.push(path),
            _ => {}
        }
    }
    fn at<'a>(value: &'a mut serde_json::Value, path: &str) -> &'a mut serde_json::Value {
        path.split('.')
            .fold(value, |v, part| match part.split_once('[') {
                Some((key, index)) => {
                    let i: usize = index.trim_end_matches(']').parse().expect("an index");
                    &mut v[key][i]
                }
                None => &mut v[part],
            })
    }
    let original = paper_json();
    let mut fields = Vec::new();
    leaves(&original, String::new(), &mut fields);
    assert_eq!(
        fields.len(),
        73,
        "3 × 19 + bypass 3 + water 3 + producer 10"
    );
    for field in fields {
        for bad in [1e30, -1e30] {
            let mut v = original.clone();
            *at(&mut v, &field) = bad.into();
            let err = error_of(&v);
            assert!(
                err.contains(&format!("{field} = ")),
                "{field} = {bad}: {err}"
            );
        }
    }
}

#[test]
fn no_buildings_is_rejected() {
    let mut v = paper_json();
    v["buildings"] = serde_json::json!([]);
    assert!(error_of(&v).contains("at least one building"));
}

#[test]
fn duplicate_and_malformed_names_are_rejected() {
    let mut v = paper_json();
    v["buildings"][1]["name"] = "A".into();
    assert!(error_of(&v).contains("buildings[1].name"));
    v["buildings"][1]["name"] = "1st".into();
    assert!(error_of(&v).contains("identifier"));
    v["buildings"][1]["name"] = "HP".into();
    assert!(error_of(&v).contains("other than HP"));
}

#[test]
fn inverted_supply_limits_are_rejected() {
    let mut v = paper_json();
    v["producer"]["min_supply_temp_k"] = 360.0.into();
    assert!(error_of(&v).contains("producer.max_supply_temp_k"));
}

#[test]
fn file_errors_name_the_file_and_position() {
    let dir = std::env::temp_dir().join(format!("models-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("broken.json");
    std::fs::write(&path, "{\n  \"water\": {,\n}").expect("write");
    let err = Network::from_file(&path).expect_err("malformed");
    assert!(matches!(err, ModelError::Json { line: 2, .. }), "{err:?}");
    assert!(err.to_string().contains("broken.json"), "{err}");
    let missing = Network::from_file(&dir.join("missing.json")).expect_err("missing");
    assert!(missing.to_string().contains("missing.json"));
    std::fs::remove_dir_all(&dir).ok();
}

/// paper-3 with parents given by name (`None`: no `parent` field).
fn with_parents(parents: [Option<&str>; 3]) -> serde_json::Value {
    let mut v = paper_json();
    for (i, p) in parents.iter().enumerate() {
        if let Some(p) = p {
            v["buildings"][i]["parent"] = (*p).into();
        }
    }
    v
}

#[test]
fn tree_errors_name_the_building_and_the_problem() {
    let unknown = error_of(&with_parents([None, Some("A"), Some("Q")]));
    assert!(
        unknown.contains("buildings[2].parent") && unknown.contains("\"Q\""),
        "{unknown}"
    );
    let cycle = error_of(&with_parents([None, Some("C"), Some("B")]));
    assert!(
        cycle.contains("buildings[1].parent") && cycle.contains("cycle"),
        "{cycle}"
    );
    let two_roots = error_of(&with_parents([None, None, Some("A")]));
    assert!(
        two_roots.contains("buildings[1].parent") && two_roots.contains("root"),
        "{two_roots}"
    );
    let itself = error_of(&with_parents([None, Some("B"), Some("A")]));
    assert!(itself.contains("cannot feed itself"), "{itself}");
    let mut twin = with_parents([None, Some("A"), Some("A")]);
    twin["buildings"][2]["name"] = "B".into();
    let twin = error_of(&twin);
    assert!(twin.contains("buildings[2].name"), "{twin}");
    // Only a leaf owns a bypass.
    let mut split_bypass = with_parents([None, Some("A"), Some("A")]);
    split_bypass["buildings"][0]["bypass"] = paper_json()["bypass"].clone();
    let split_bypass = error_of(&split_bypass);
    assert!(
        split_bypass.contains("buildings[0].bypass"),
        "{split_bypass}"
    );
}

#[test]
fn the_file_names_itself_in_tree_errors() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let path = dir.path().join("bad-tree.json");
    let text = with_parents([None, Some("A"), Some("Nowhere")]).to_string();
    std::fs::write(&path, text).expect("written");
    let err = Network::from_file(&path)
        .expect_err("unknown parent")
        .to_string();
    assert!(
        err.contains("bad-tree.json") && err.contains("Nowhere"),
        "{err}"
    );
}

#[test]
fn a_split_node_and_a_leaf_bypass_load() {
    let mut v = with_parents([None, Some("A"), Some("A")]);
    let mut own = paper_json()["bypass"].clone();
    own["length_m"] = 20.0.into();
    v["buildings"][2]["bypass"] = own;
    let network = Network::from_json(&v.to_string()).expect("a tree");
    let t = network.topology().expect("a tree");
    assert_eq!(t.children(0), &[1, 2]);
    assert_eq!(t.leaves(), &[1, 2]);
    assert_eq!(network.bypass_of(1).length_m, network.bypass.length_m);
    assert_eq!(network.bypass_of(2).length_m, 20.0);
    let again = Network::from_json(&network.to_json()).expect("round trip");
    assert_eq!(network, again);
}
