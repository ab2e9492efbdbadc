//! Thermal building blocks of SPEC §1.3: the lumped, perfectly mixed volume
//! that every pipe segment is, the building's thermal mass, and the layout
//! of the plant's state vector.
//!
//! These are the only places the heat balances are written; the plant
//! ([`crate::Plant`]) and the controllers' prediction models assemble them.

/// A perfectly mixed water volume whose temperature is its outlet
/// temperature:
///
/// C dT/dt = Σ ṁ_in c_p T_in − ṁ_out c_p T − G (T − T_env)
///
/// with C = ρ c_p V and G = h A (SPEC §1.3, paper Eq. 1–5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Volume {
    /// Heat capacity of the water, C = ρ c_p V [J/K].
    pub heat_capacity_j_k: f64,
    /// Conductance to the surroundings, G = h A [W/K].
    pub conductance_w_k: f64,
}

/// One stream entering a [`Volume`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inflow {
    /// Mass flow [kg/s].
    pub mass_flow_kg_s: f64,
    /// Its temperature \[K\].
    pub temp_k: f64,
}

impl Volume {
    /// The volume of a pipe: C = ρ c_p V, G = h A.
    pub fn of_pipe(water: &crate::Water, pipe: &crate::Pipe) -> Self {
        Self::of_pipe_with(water.density_kg_m3, water.specific_heat_j_kg_k, pipe)
    }

    /// The volume of a pipe holding water of density ρ and specific heat
    /// c_p: C = ρ c_p V, G = h A.
    pub fn of_pipe_with(density_kg_m3: f64, specific_heat_j_kg_k: f64, pipe: &crate::Pipe) -> Self {
        Volume {
            heat_capacity_j_k: density_kg_m3 * specific_heat_j_kg_k * pipe.volume_m3(),
            conductance_w_k: pipe.conductance_w_k(),
        }
    }

    /// dT/dt [K/s] of the volume at temperature `temp_k` with the given
    /// inflows, total outflow `outflow_kg_s`, and surroundings at `env_k`.
    pub fn rate<'a>(
        &self,
        specific_heat_j_kg_k: f64,
        inflows: impl IntoIterator<Item = &'a Inflow>,
        outflow_kg_s: f64,
        temp_k: f64,
        env_k: f64,
    ) -> f64 {
        let advected: f64 = inflows
            .into_iter()
            .map(|s| s.mass_flow_kg_s * specific_heat_j_kg_k * s.temp_k)
            .sum();
        (advected - outflow_kg_s * specific_heat_j_kg_k * temp_k - self.exchange_w(temp_k, env_k))
            / self.heat_capacity_j_k
    }

    /// Heat given to the surroundings, G (T − T_env) \[W\].
    pub fn exchange_w(&self, temp_k: f64, env_k: f64) -> f64 {
        self.conductance_w_k * (temp_k - env_k)
    }

    /// What one inflow's product ṁ_in T_in adds to [`Volume::rate`] per
    /// unit, c_p / C [1/kg] (the controllers' streams of a node's mixed
    /// returns).
    pub fn inflow_coefficient(&self, specific_heat_j_kg_k: f64) -> f64 {
        specific_heat_j_kg_k / self.heat_capacity_j_k
    }
}

#[cfg(test)]
mod tests {
    use super::{Inflow, Volume};

    #[test]
    fn an_inflow_adds_its_coefficient_times_its_flow_and_temperature() {
        let v = Volume {
            heat_capacity_j_k: 3.7e6,
            conductance_w_k: 12.0,
        };
        let cp = 4186.0;
        let at = |temp_k: f64| {
            let inflows = [
                Inflow {
                    mass_flow_kg_s: 1.5,
                    temp_k: 330.0,
                },
                Inflow {
                    mass_flow_kg_s: 0.8,
                    temp_k,
                },
            ];
            v.rate(cp, &inflows, 2.3, 320.0, 281.0)
        };
        let slope = (at(345.0) - at(335.0)) / 10.0;
        let expected = v.inflow_coefficient(cp) * 0.8;
        assert!(
            (slope - expected).abs() <= 1e-9 * expected,
            "{slope} against {expected}"
        );
    }
}

/// The building as one lumped heat capacity, heated by its exchanger S2 and
/// losing heat through its envelope:
///
/// C_b dT_b/dt = G_S2 (T_S2 − T_b) − h_b A_b (T_b − T_amb)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalMass {
    /// Heat capacity C_b [J/K].
    pub heat_capacity_j_k: f64,
    /// Envelope conductance h_b A_b [W/K].
    pub envelope_conductance_w_k: f64,
}

impl ThermalMass {
    /// dT_b/dt [K/s] given the heat received from the exchanger.
    pub fn rate(&self, heat_in_w: f64, temp_k: f64, ambient_k: f64) -> f64 {
        (heat_in_w - self.envelope_conductance_w_k * (temp_k - ambient_k)) / self.heat_capacity_j_k
    }
}

/// The six states every building owns, in state-vector order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Segment {
    /// Supply main segment.
    F,
    /// Hot service pipe.
    S1,
    /// Heat exchanger.
    S2,
    /// The building's thermal mass.
    Building,
    /// Cold service pipe.
    S3,
    /// Return main segment.
    R,
}

impl Segment {
    /// All segments in state-vector order.
    pub const ALL: [Segment; 6] = [
        Segment::F,
        Segment::S1,
        Segment::S2,
        Segment::Building,
        Segment::S3,
        Segment::R,
    ];

    /// The name used in FMU variables (`<b>.T_<label>`).
    pub fn label(self) -> &'static str {
        match self {
            Segment::F => "F",
            Segment::S1 => "S1",
            Segment::S2 => "S2",
            Segment::Building => "b",
            Segment::S3 => "S3",
            Segment::R => "R",
        }
    }

    fn offset(self) -> usize {
        self as usize
    }
}

/// Positions in the plant's state vector: six states per building
/// (F, S1, S2, b, S3, R) in file order, then one bypass per leaf in
/// [`crate::Topology::leaves`] order, then the producer's supply
/// temperature lag (used in reactive mode; constant otherwise):
/// 6 N + L + 1 (6 N + 2 for a line).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateLayout {
    buildings: usize,
    bypasses: usize,
}

impl StateLayout {
    /// The layout of a line of `buildings` buildings (one bypass); a tree's
    /// is [`crate::Topology::state_layout`].
    pub fn line(buildings: usize) -> Self {
        StateLayout {
            buildings,
            bypasses: 1,
        }
    }

    /// The layout of a network of `buildings` buildings of which `leaves`
    /// are leaves (one bypass each).
    pub fn with_leaves(buildings: usize, leaves: usize) -> Self {
        StateLayout {
            buildings,
            bypasses: leaves,
        }
    }

    /// Number of buildings N.
    pub fn buildings(&self) -> usize {
        self.buildings
    }

    /// Number of bypasses (leaves) L.
    pub fn bypasses(&self) -> usize {
        self.bypasses
    }

    /// Index of `segment` of building `building`.
    pub fn at(&self, building: usize, segment: Segment) -> usize {
        6 * building + segment.offset()
    }

    /// Index of the temperature T_B of bypass `leaf` (the leaf's position
    /// among the leaves; 0 on a line).
    pub fn bypass(&self, leaf: usize) -> usize {
        6 * self.buildings + leaf
    }

    /// Index of the producer's lagged supply temperature.
    pub fn producer_lag(&self) -> usize {
        6 * self.buildings + self.bypasses
    }

    /// Length of the state vector.
    pub fn len(&self) -> usize {
        6 * self.buildings + self.bypasses + 1
    }

    /// Whether the network has no buildings (never true for a valid one).
    pub fn is_empty(&self) -> bool {
        self.buildings == 0
    }
}
