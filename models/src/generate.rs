//! Generated networks (SPEC §6.1): `line-N`, a line of N identical
//! buildings built from a template network (paper-3).
//!
//! [`line`] keeps the numbers in one place, the template: every building is
//! a copy of the template's first building (its pipes F, S1, S2, S3, R, its
//! thermal mass and its valve limit), the water and the bypass at the end of
//! the line are the template's, and so is the producer but for its flows.
//! The producer scales with the network: its limit is
//! ṁ_HP^max = [`PRODUCER_FLOW_PER_BUILDING_KG_S`] · N (5 kg/s per
//! building: 50 kg/s at N = 10, 500 kg/s at N = 100), and the reactive
//! mode's nominal flows ṁ_nom and ṁ_B^nom scale by the same factor
//! ṁ_HP^max / ṁ_HP,template^max, so a reactive producer on `line-N` runs
//! at the template's operating point per unit of capacity (paper-3's
//! 15 kg/s and 1.5 kg/s become 5N and 0.5N kg/s). Temperatures, gains and
//! the time constant are the template's.
//!
//! Buildings are named in spreadsheet order ([`spreadsheet_name`]): A … Z,
//! then AA, AB, …, AZ, BA, …, ZZ, AAA, ….

use crate::error::ModelError;
use crate::limits::ParamKind;
use crate::network::{Building, Network};

/// Producer flow limit per building of a generated line [kg/s] (SPEC §6.1).
pub const PRODUCER_FLOW_PER_BUILDING_KG_S: f64 = 5.0;

/// The largest line [`line`] generates: 200 buildings, whose producer limit
/// of 5 kg/s each (1000 kg/s) is the most [`ParamKind::ProducerMaxFlow`]
/// finds plausible. That is twice the largest network the controllers and
/// the co-simulation have been run at (N = 100; the plant then has
/// 6 N + 2 = 1202 states); a larger N is almost surely a typing mistake.
// A whole number of buildings well inside usize: the cast is exact.
pub const MAX_LINE_BUILDINGS: usize =
    (ParamKind::ProducerMaxFlow.range().max / PRODUCER_FLOW_PER_BUILDING_KG_S) as usize;

/// The name of the building at position `index` (from 0) in spreadsheet
/// order: 0 → A, 25 → Z, 26 → AA, 51 → AZ, 52 → BA, 701 → ZZ, 702 → AAA
/// (bijective base 26).
pub fn spreadsheet_name(index: usize) -> String {
    let mut letters = Vec::new();
    let mut rest = index + 1;
    while rest > 0 {
        rest -= 1;
        // rest % 26 < 26: the cast cannot truncate.
        letters.push(b'A' + (rest % 26) as u8);
        rest /= 26;
    }
    letters.iter().rev().map(|&b| char::from(b)).collect()
}

/// `line-N`: `buildings` copies of the template's first building, named
/// A, B, … in spreadsheet order, the template's water and bypass, and its
/// producer with the flow limit 5 kg/s per building and the reactive
/// nominal flows scaled alike (see the module's documentation).
///
/// Errors: `buildings` outside 1 ..= [`MAX_LINE_BUILDINGS`]; a template
/// without buildings or with a non-positive flow limit; and whatever
/// [`Network::validate`] finds in the result.
pub fn line(template: &Network, buildings: usize) -> Result<Network, ModelError> {
    if !(1..=MAX_LINE_BUILDINGS).contains(&buildings) {
        return Err(ModelError::invalid(
            "buildings",
            &buildings.to_string(),
            &format!("a number of buildings from 1 to {MAX_LINE_BUILDINGS}"),
        ));
    }
    let Some(first) = template.buildings.first() else {
        return Err(ModelError::invalid(
            "template.buildings",
            "[]",
            "a template with at least one building (its first is copied)",
        ));
    };
    let template_max = template.producer.max_flow_kg_s;
    if !(template_max.is_finite() && template_max > 0.0) {
        return Err(ModelError::invalid(
            "template.producer.max_flow_kg_s",
            &template_max.to_string(),
            "a finite number > 0 (the reactive flows scale by it)",
        ));
    }
    // At most 200 buildings: the conversion is exact.
    let max_flow_kg_s = PRODUCER_FLOW_PER_BUILDING_KG_S * buildings as f64;
    // Multiply first: paper-3's 15 and 1.5 kg/s then scale exactly.
    let scale = |flow_kg_s: f64| flow_kg_s * max_flow_kg_s / template_max;

    let mut producer = template.producer;
    producer.max_flow_kg_s = max_flow_kg_s;
    producer.reactive.nominal_flow_kg_s = scale(producer.reactive.nominal_flow_kg_s);
    producer.reactive.nominal_bypass_flow_kg_s = scale(producer.reactive.nominal_bypass_flow_kg_s);

    let network = Network {
        water: template.water,
        producer,
        buildings: (0..buildings)
            .map(|i| Building {
                name: spreadsheet_name(i),
                ..first.clone()
            })
            .collect(),
        bypass: template.bypass,
    };
    network.validate()?;
    Ok(network)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spreadsheet_names_count_in_bijective_base_26() {
        let cases = [
            (0, "A"),
            (1, "B"),
            (25, "Z"),
            (26, "AA"),
            (27, "AB"),
            (51, "AZ"),
            (52, "BA"),
            (701, "ZZ"),
            (702, "AAA"),
            (703, "AAB"),
        ];
        for (index, name) in cases {
            assert_eq!(spreadsheet_name(index), name, "index {index}");
        }
    }

    #[test]
    fn spreadsheet_names_are_distinct_and_ordered_by_length_then_letters() {
        let names: Vec<String> = (0..20_000).map(spreadsheet_name).collect();
        for pair in names.windows(2) {
            let (a, b) = (&pair[0], &pair[1]);
            assert!(
                (a.len(), a) < (b.len(), b),
                "{a} is not before {b} in spreadsheet order"
            );
        }
    }
}
