//! The FMU's GUID: a name-based UUID (v5) of the network file shipped in
//! `resources/` and of this crate's version, so the same network always
//! gives the same GUID and any change of network or binary gives another.

/// The network file's name inside the FMU's `resources/` folder.
pub const NETWORK_RESOURCE: &str = "network.json";

/// The `modelIdentifier` (and the shared library's file stem).
pub const MODEL_IDENTIFIER: &str = "dhn_plant";

/// Namespace of the GUIDs (a fixed random UUID of this project).
const NAMESPACE: uuid::Uuid = uuid::Uuid::from_u128(0x6f1d_2c4e_8a3b_4f7d_9e21_5b0c_d3a4_7e19);

/// The GUID, in braces, of an FMU whose `resources/network.json` holds
/// exactly `network_json`.
pub fn guid(network_json: &str) -> String {
    let mut name = format!("{MODEL_IDENTIFIER}/{}/", env!("CARGO_PKG_VERSION")).into_bytes();
    name.extend_from_slice(network_json.as_bytes());
    format!("{{{}}}", uuid::Uuid::new_v5(&NAMESPACE, &name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_network_same_guid_other_network_other_guid() {
        assert_eq!(guid("{}"), guid("{}"));
        assert_ne!(guid("{}"), guid("{ }"));
        assert!(guid("{}").starts_with('{') && guid("{}").ends_with('}'));
    }
}
