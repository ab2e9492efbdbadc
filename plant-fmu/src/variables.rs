//! The FMU's variables (SPEC §2), generated from the network: one table that
//! both the C API and the modelDescription read, so value references and
//! names cannot drift apart.
//!
//! Value references are the 0-based positions in the table; the
//! modelDescription's 1-based `ModelVariables` index is `vr + 1`.
//!
//! Order: inputs; state outputs (per building T_F, T_S1, T_S2, T_b, T_S3,
//! T_R, then `bypass.T`); derived outputs; the local producer lag
//! `HP.T_lag`; the state derivatives `der(...)`; parameters; start values of
//! the states (`..._start`).

use models::{Network, ProducerMode, Segment, StateLayout};

/// FMI causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set before initialization.
    Parameter,
    /// Set by the importer during simulation.
    Input,
    /// Computed by the FMU, visible to the importer.
    Output,
    /// Computed by the FMU, internal (states, derivatives).
    Local,
}

/// FMI variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// Fixed after initialization.
    Fixed,
    /// Changes continuously in time.
    Continuous,
}

/// FMI `initial` attribute (`None`: the attribute is not written).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    /// No attribute (inputs).
    None,
    /// The start value is the initial value.
    Exact,
    /// Computed during initialization.
    Calculated,
}

/// Physical unit of a variable (declared in `UnitDefinitions`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Kelvin, displayed in degC.
    Kelvin,
    /// Kelvin per second (derivatives).
    KelvinPerSecond,
    /// kg/s.
    KilogramPerSecond,
    /// W.
    Watt,
    /// kg/m3.
    KilogramPerCubicMetre,
    /// J/(kg.K).
    JoulePerKilogramKelvin,
    /// J/K.
    JoulePerKelvin,
    /// W/(m2.K).
    WattPerSquareMetreKelvin,
    /// m.
    Metre,
    /// m2.
    SquareMetre,
    /// Pa.
    Pascal,
    /// s.
    Second,
    /// Dimensionless.
    One,
}

impl Unit {
    /// Every unit, in `UnitDefinitions` order.
    pub const ALL: [Unit; 13] = [
        Unit::Kelvin,
        Unit::KelvinPerSecond,
        Unit::KilogramPerSecond,
        Unit::Watt,
        Unit::KilogramPerCubicMetre,
        Unit::JoulePerKilogramKelvin,
        Unit::JoulePerKelvin,
        Unit::WattPerSquareMetreKelvin,
        Unit::Metre,
        Unit::SquareMetre,
        Unit::Pascal,
        Unit::Second,
        Unit::One,
    ];

    /// The unit's name in the modelDescription.
    pub fn name(self) -> &'static str {
        match self {
            Unit::Kelvin => "K",
            Unit::KelvinPerSecond => "K/s",
            Unit::KilogramPerSecond => "kg/s",
            Unit::Watt => "W",
            Unit::KilogramPerCubicMetre => "kg/m3",
            Unit::JoulePerKilogramKelvin => "J/(kg.K)",
            Unit::JoulePerKelvin => "J/K",
            Unit::WattPerSquareMetreKelvin => "W/(m2.K)",
            Unit::Metre => "m",
            Unit::SquareMetre => "m2",
            Unit::Pascal => "Pa",
            Unit::Second => "s",
            Unit::One => "1",
        }
    }

    /// SI base-unit exponents (kg, m, s, K) of the `BaseUnit` element.
    pub fn exponents(self) -> [i32; 4] {
        match self {
            Unit::Kelvin => [0, 0, 0, 1],
            Unit::KelvinPerSecond => [0, 0, -1, 1],
            Unit::KilogramPerSecond => [1, 0, -1, 0],
            Unit::Watt => [1, 2, -3, 0],
            Unit::KilogramPerCubicMetre => [1, -3, 0, 0],
            Unit::JoulePerKilogramKelvin => [0, 2, -2, -1],
            Unit::JoulePerKelvin => [1, 2, -2, -1],
            Unit::WattPerSquareMetreKelvin => [1, 0, -3, -1],
            Unit::Metre => [0, 1, 0, 0],
            Unit::SquareMetre => [0, 2, 0, 0],
            Unit::Pascal => [1, -1, -2, 0],
            Unit::Second => [0, 0, 1, 0],
            Unit::One => [0, 0, 0, 0],
        }
    }
}

/// The pipes of the network that carry parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PipeId {
    /// A segment (not `Building`) of building `i`.
    Building(usize, Segment),
    /// The bypass.
    Bypass,
}

/// A pipe parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PipeParam {
    /// Length L [m].
    Length,
    /// Diameter D [m].
    Diameter,
    /// Heat-transfer coefficient h [W/(m² K)].
    HeatTransfer,
}

/// A building parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BuildingParam {
    /// Heat capacity C_b [J/K].
    HeatCapacity,
    /// Envelope area A_b [m²].
    EnvelopeArea,
    /// Envelope coefficient h_b [W/(m² K)].
    EnvelopeCoefficient,
    /// Δp_max [Pa].
    MaxDifferentialPressure,
}

/// A parameter of SPEC §1.4–1.5, addressing one field of the [`Network`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Param {
    /// ρ.
    Density,
    /// c_p.
    SpecificHeat,
    /// f.
    FrictionFactor,
    /// ṁ_HP^max.
    ProducerMaxFlow,
    /// Lowest supply temperature.
    ProducerMinTemp,
    /// Highest supply temperature.
    ProducerMaxTemp,
    /// T_nom.
    NominalSupplyTemp,
    /// T_ret^set.
    ReturnTempSetpoint,
    /// K_T.
    TempGain,
    /// τ_HP.
    TimeConstant,
    /// ṁ_nom.
    NominalFlow,
    /// ṁ_B^nom.
    NominalBypassFlow,
    /// K_m.
    FlowGain,
    /// A building's parameter.
    Building(usize, BuildingParam),
    /// A pipe's parameter.
    Pipe(PipeId, PipeParam),
}

/// Expands to the place of a parameter in a network, borrowed shared or
/// mutably (`$($m)?` is empty or `mut`): one match serves both accessors.
macro_rules! param_place {
    ($param:expr, $network:expr $(, $m:tt)?) => {{
        let network = $network;
        match $param {
            Param::Density => &$($m)? network.water.density_kg_m3,
            Param::SpecificHeat => &$($m)? network.water.specific_heat_j_kg_k,
            Param::FrictionFactor => &$($m)? network.water.friction_factor,
            Param::ProducerMaxFlow => &$($m)? network.producer.max_flow_kg_s,
            Param::ProducerMinTemp => &$($m)? network.producer.min_supply_temp_k,
            Param::ProducerMaxTemp => &$($m)? network.producer.max_supply_temp_k,
            Param::NominalSupplyTemp => &$($m)? network.producer.reactive.nominal_supply_temp_k,
            Param::ReturnTempSetpoint => &$($m)? network.producer.reactive.return_temp_setpoint_k,
            Param::TempGain => &$($m)? network.producer.reactive.temp_gain,
            Param::TimeConstant => &$($m)? network.producer.reactive.time_constant_s,
            Param::NominalFlow => &$($m)? network.producer.reactive.nominal_flow_kg_s,
            Param::NominalBypassFlow => &$($m)? network.producer.reactive.nominal_bypass_flow_kg_s,
            Param::FlowGain => &$($m)? network.producer.reactive.flow_gain,
            Param::Building(i, bp) => {
                let b = &$($m)? network.buildings[i];
                match bp {
                    BuildingParam::HeatCapacity => &$($m)? b.heat_capacity_j_k,
                    BuildingParam::EnvelopeArea => &$($m)? b.envelope_area_m2,
                    BuildingParam::EnvelopeCoefficient => &$($m)? b.envelope_coefficient_w_m2_k,
                    BuildingParam::MaxDifferentialPressure => &$($m)? b.max_differential_pressure_pa,
                }
            }
            Param::Pipe(id, pp) => {
                let pipe = match id {
                    PipeId::Bypass => &$($m)? network.bypass,
                    PipeId::Building(i, s) => {
                        let pipes = &$($m)? network.buildings[i].pipes;
                        match s {
                            Segment::F => &$($m)? pipes.supply,
                            Segment::S1 => &$($m)? pipes.service_supply,
                            Segment::S2 => &$($m)? pipes.exchanger,
                            Segment::S3 => &$($m)? pipes.service_return,
                            Segment::R | Segment::Building => &$($m)? pipes.ret,
                        }
                    }
                };
                match pp {
                    PipeParam::Length => &$($m)? pipe.length_m,
                    PipeParam::Diameter => &$($m)? pipe.diameter_m,
                    PipeParam::HeatTransfer => &$($m)? pipe.heat_transfer_w_m2_k,
                }
            }
        }
    }};
}

impl Param {
    /// The parameter's value in `network`.
    pub fn get(self, network: &Network) -> f64 {
        *param_place!(self, network)
    }

    /// Sets the parameter in `network`.
    pub fn set(self, network: &mut Network, value: f64) {
        *param_place!(self, network, mut) = value;
    }

    /// Whether the parameter may be zero (gains and heat-transfer
    /// coefficients may; geometry and properties may not).
    pub fn may_be_zero(self) -> bool {
        matches!(
            self,
            Param::TempGain
                | Param::NominalFlow
                | Param::NominalBypassFlow
                | Param::FlowGain
                | Param::Building(_, BuildingParam::EnvelopeCoefficient)
                | Param::Pipe(_, PipeParam::HeatTransfer)
        )
    }
}

/// An input of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputSlot {
    /// `T_amb`.
    AmbientTemp,
    /// `HP.T_supply_set`.
    SupplyTempSet,
    /// `HP.m_flow_set`.
    ProducerFlowSet,
    /// `<b>.m_flow_set` of building `i`.
    FlowRequest(usize),
}

/// A derived output (SPEC §1.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Derived {
    /// `<b>.m_F`.
    SupplyFlow(usize),
    /// `<b>.m_U`.
    UserFlow(usize),
    /// `<b>.m_R`.
    ReturnFlow(usize),
    /// `<b>.Q_b`.
    BuildingHeat(usize),
    /// `bypass.m_flow`.
    BypassFlow,
    /// `HP.T_supply`.
    SupplyTemp,
    /// `HP.m_flow`.
    ProducerFlow,
    /// `HP.T_return`.
    ReturnTemp,
    /// `HP.Q`.
    ProducerHeat,
}

/// What a variable stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// An input.
    Input(InputSlot),
    /// State `i` of the state vector (an output or the local lag).
    State(usize),
    /// The time derivative of state `i`.
    Derivative(usize),
    /// A derived output.
    Derived(Derived),
    /// A physical parameter (Real).
    Param(Param),
    /// The producer mode (Enumeration `ProducerMode`: 1 setpoint, 2 reactive).
    Mode,
    /// The initial value of state `i`.
    Start(usize),
}

/// One variable of the FMU.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Structured name.
    pub name: String,
    /// Value reference.
    pub vr: u32,
    /// One-line description.
    pub description: String,
    /// FMI causality.
    pub causality: Causality,
    /// FMI variability.
    pub variability: Variability,
    /// FMI initial.
    pub initial: Initial,
    /// Unit (`None` for the Enumeration).
    pub unit: Option<Unit>,
    /// Start value written in the modelDescription, if any.
    pub start: Option<f64>,
    /// What the variable stands for.
    pub kind: Kind,
}

/// Enumeration value of [`ProducerMode::Setpoint`].
pub const MODE_SETPOINT: i32 = 1;
/// Enumeration value of [`ProducerMode::Reactive`].
pub const MODE_REACTIVE: i32 = 2;

/// The Enumeration value of a producer mode.
pub fn mode_value(mode: ProducerMode) -> i32 {
    match mode {
        ProducerMode::Setpoint => MODE_SETPOINT,
        ProducerMode::Reactive => MODE_REACTIVE,
    }
}

/// The producer mode of an Enumeration value.
pub fn mode_from_value(value: i32) -> Option<ProducerMode> {
    match value {
        MODE_SETPOINT => Some(ProducerMode::Setpoint),
        MODE_REACTIVE => Some(ProducerMode::Reactive),
        _ => None,
    }
}

/// Default initial temperatures when the importer sets none: pipes 50 °C,
/// buildings 16 °C (the benchmark's, SPEC §5), the producer lag at T_nom.
pub const DEFAULT_PIPE_START_K: f64 = 323.15;
/// See [`DEFAULT_PIPE_START_K`].
pub const DEFAULT_BUILDING_START_K: f64 = 289.15;

/// Default input values (start values of the inputs).
pub const DEFAULT_AMBIENT_K: f64 = 268.15;
/// See [`DEFAULT_AMBIENT_K`].
pub const DEFAULT_SUPPLY_SET_K: f64 = 323.15;

/// The name of state `i` (`A.T_F`, `bypass.T`, `HP.T_lag`).
pub fn state_name(network: &Network, layout: StateLayout, i: usize) -> String {
    if i == layout.bypass() {
        "bypass.T".to_owned()
    } else if i == layout.producer_lag() {
        "HP.T_lag".to_owned()
    } else {
        let seg = Segment::ALL[i % 6];
        format!("{}.T_{}", network.buildings[i / 6].name, seg.label())
    }
}

/// Builds the variable table of a network.
pub fn variables(network: &Network) -> Vec<Variable> {
    let layout = StateLayout::new(network.building_count());
    let mut t = Table::default();
    let real = |causality, variability, initial, unit, start| Spec {
        causality,
        variability,
        initial,
        unit: Some(unit),
        start,
    };
    use Causality as C;
    use Initial as I;
    use Variability as V;

    let input = |unit, start| real(C::Input, V::Continuous, I::None, unit, Some(start));
    t.push(
        "T_amb",
        "ambient temperature",
        input(Unit::Kelvin, DEFAULT_AMBIENT_K),
        Kind::Input(InputSlot::AmbientTemp),
    );
    t.push(
        "HP.T_supply_set",
        "requested supply temperature (setpoint mode)",
        input(Unit::Kelvin, DEFAULT_SUPPLY_SET_K),
        Kind::Input(InputSlot::SupplyTempSet),
    );
    t.push(
        "HP.m_flow_set",
        "requested producer flow (setpoint mode)",
        input(Unit::KilogramPerSecond, network.producer.max_flow_kg_s),
        Kind::Input(InputSlot::ProducerFlowSet),
    );
    for (i, b) in network.buildings.iter().enumerate() {
        t.push(
            &format!("{}.m_flow_set", b.name),
            &format!("valve flow request of building {}", b.name),
            input(Unit::KilogramPerSecond, 0.0),
            Kind::Input(InputSlot::FlowRequest(i)),
        );
    }

    let state_out = real(C::Output, V::Continuous, I::Calculated, Unit::Kelvin, None);
    for (i, b) in network.buildings.iter().enumerate() {
        for seg in Segment::ALL {
            let what = match seg {
                Segment::F => "supply main segment",
                Segment::S1 => "hot service pipe",
                Segment::S2 => "heat exchanger",
                Segment::Building => "building",
                Segment::S3 => "cold service pipe",
                Segment::R => "return main segment",
            };
            t.push(
                &format!("{}.T_{}", b.name, seg.label()),
                &format!("temperature of the {what} of building {}", b.name),
                state_out,
                Kind::State(layout.at(i, seg)),
            );
        }
    }
    t.push(
        "bypass.T",
        "temperature of the bypass",
        state_out,
        Kind::State(layout.bypass()),
    );

    let derived = |unit| real(C::Output, V::Continuous, I::Calculated, unit, None);
    for (i, b) in network.buildings.iter().enumerate() {
        let n = &b.name;
        t.push(
            &format!("{n}.m_F"),
            &format!("supply main flow into building {n}"),
            derived(Unit::KilogramPerSecond),
            Kind::Derived(Derived::SupplyFlow(i)),
        );
        t.push(
            &format!("{n}.m_U"),
            &format!("user flow through building {n}"),
            derived(Unit::KilogramPerSecond),
            Kind::Derived(Derived::UserFlow(i)),
        );
        t.push(
            &format!("{n}.m_R"),
            &format!("return main flow out of building {n}"),
            derived(Unit::KilogramPerSecond),
            Kind::Derived(Derived::ReturnFlow(i)),
        );
        t.push(
            &format!("{n}.Q_b"),
            &format!("heat to building {n}"),
            derived(Unit::Watt),
            Kind::Derived(Derived::BuildingHeat(i)),
        );
    }
    t.push(
        "bypass.m_flow",
        "bypass flow",
        derived(Unit::KilogramPerSecond),
        Kind::Derived(Derived::BypassFlow),
    );
    t.push(
        "HP.T_supply",
        "supply temperature delivered",
        derived(Unit::Kelvin),
        Kind::Derived(Derived::SupplyTemp),
    );
    t.push(
        "HP.m_flow",
        "producer flow",
        derived(Unit::KilogramPerSecond),
        Kind::Derived(Derived::ProducerFlow),
    );
    t.push(
        "HP.T_return",
        "return temperature at the producer",
        derived(Unit::Kelvin),
        Kind::Derived(Derived::ReturnTemp),
    );
    t.push(
        "HP.Q",
        "heat fed by the producer",
        derived(Unit::Watt),
        Kind::Derived(Derived::ProducerHeat),
    );

    t.push(
        "HP.T_lag",
        "lagged supply temperature of the reactive producer (state; constant in setpoint mode)",
        real(C::Local, V::Continuous, I::Calculated, Unit::Kelvin, None),
        Kind::State(layout.producer_lag()),
    );
    for i in 0..layout.len() {
        let name = state_name(network, layout, i);
        t.push(
            &format!("der({name})"),
            &format!("time derivative of {name}"),
            real(
                C::Local,
                V::Continuous,
                I::Calculated,
                Unit::KelvinPerSecond,
                None,
            ),
            Kind::Derivative(i),
        );
    }

    let param = |unit, value| real(C::Parameter, V::Fixed, I::Exact, unit, Some(value));
    let add_param = |t: &mut Table, name: &str, description: &str, unit, p: Param| {
        t.push(
            name,
            description,
            param(unit, p.get(network)),
            Kind::Param(p),
        );
    };
    add_param(
        &mut t,
        "water.rho",
        "water density",
        Unit::KilogramPerCubicMetre,
        Param::Density,
    );
    add_param(
        &mut t,
        "water.cp",
        "water specific heat",
        Unit::JoulePerKilogramKelvin,
        Param::SpecificHeat,
    );
    add_param(
        &mut t,
        "water.f",
        "Darcy friction factor of every pipe",
        Unit::One,
        Param::FrictionFactor,
    );
    t.push(
        "HP.mode",
        "producer mode: 1 setpoint, 2 reactive",
        Spec {
            causality: C::Parameter,
            variability: V::Fixed,
            initial: I::Exact,
            unit: None,
            start: Some(f64::from(mode_value(network.producer.mode))),
        },
        Kind::Mode,
    );
    add_param(
        &mut t,
        "HP.m_flow_max",
        "maximum producer flow",
        Unit::KilogramPerSecond,
        Param::ProducerMaxFlow,
    );
    add_param(
        &mut t,
        "HP.T_supply_min",
        "lowest supply temperature",
        Unit::Kelvin,
        Param::ProducerMinTemp,
    );
    add_param(
        &mut t,
        "HP.T_supply_max",
        "highest supply temperature",
        Unit::Kelvin,
        Param::ProducerMaxTemp,
    );
    add_param(
        &mut t,
        "HP.T_nominal",
        "reactive mode: nominal supply temperature",
        Unit::Kelvin,
        Param::NominalSupplyTemp,
    );
    add_param(
        &mut t,
        "HP.T_return_set",
        "reactive mode: return temperature set-point",
        Unit::Kelvin,
        Param::ReturnTempSetpoint,
    );
    add_param(
        &mut t,
        "HP.K_T",
        "reactive mode: supply temperature gain",
        Unit::One,
        Param::TempGain,
    );
    add_param(
        &mut t,
        "HP.tau",
        "reactive mode: supply temperature time constant",
        Unit::Second,
        Param::TimeConstant,
    );
    add_param(
        &mut t,
        "HP.m_flow_nominal",
        "reactive mode: nominal producer flow",
        Unit::KilogramPerSecond,
        Param::NominalFlow,
    );
    add_param(
        &mut t,
        "HP.m_flow_bypass_nominal",
        "reactive mode: bypass flow set-point",
        Unit::KilogramPerSecond,
        Param::NominalBypassFlow,
    );
    add_param(
        &mut t,
        "HP.K_m",
        "reactive mode: producer flow gain",
        Unit::One,
        Param::FlowGain,
    );
    for (i, b) in network.buildings.iter().enumerate() {
        let n = &b.name;
        add_param(
            &mut t,
            &format!("{n}.C"),
            &format!("heat capacity of building {n}"),
            Unit::JoulePerKelvin,
            Param::Building(i, BuildingParam::HeatCapacity),
        );
        add_param(
            &mut t,
            &format!("{n}.A_envelope"),
            &format!("envelope area of building {n}"),
            Unit::SquareMetre,
            Param::Building(i, BuildingParam::EnvelopeArea),
        );
        add_param(
            &mut t,
            &format!("{n}.h_envelope"),
            &format!("envelope heat-transfer coefficient of building {n}"),
            Unit::WattPerSquareMetreKelvin,
            Param::Building(i, BuildingParam::EnvelopeCoefficient),
        );
        add_param(
            &mut t,
            &format!("{n}.dp_max"),
            &format!("maximum differential pressure over the service line of building {n}"),
            Unit::Pascal,
            Param::Building(i, BuildingParam::MaxDifferentialPressure),
        );
        for seg in [
            Segment::F,
            Segment::S1,
            Segment::S2,
            Segment::S3,
            Segment::R,
        ] {
            let s = seg.label();
            let id = PipeId::Building(i, seg);
            add_param(
                &mut t,
                &format!("{n}.{s}.L"),
                &format!("length of pipe {s} of building {n}"),
                Unit::Metre,
                Param::Pipe(id, PipeParam::Length),
            );
            add_param(
                &mut t,
                &format!("{n}.{s}.D"),
                &format!("diameter of pipe {s} of building {n}"),
                Unit::Metre,
                Param::Pipe(id, PipeParam::Diameter),
            );
            add_param(
                &mut t,
                &format!("{n}.{s}.h"),
                &format!("heat-transfer coefficient of pipe {s} of building {n}"),
                Unit::WattPerSquareMetreKelvin,
                Param::Pipe(id, PipeParam::HeatTransfer),
            );
        }
    }
    add_param(
        &mut t,
        "bypass.L",
        "length of the bypass",
        Unit::Metre,
        Param::Pipe(PipeId::Bypass, PipeParam::Length),
    );
    add_param(
        &mut t,
        "bypass.D",
        "diameter of the bypass",
        Unit::Metre,
        Param::Pipe(PipeId::Bypass, PipeParam::Diameter),
    );
    add_param(
        &mut t,
        "bypass.h",
        "heat-transfer coefficient of the bypass",
        Unit::WattPerSquareMetreKelvin,
        Param::Pipe(PipeId::Bypass, PipeParam::HeatTransfer),
    );

    for i in 0..layout.len() {
        let name = state_name(network, layout, i);
        let start = if i == layout.producer_lag() {
            network.producer.reactive.nominal_supply_temp_k
        } else if i < layout.bypass() && Segment::ALL[i % 6] == Segment::Building {
            DEFAULT_BUILDING_START_K
        } else {
            DEFAULT_PIPE_START_K
        };
        t.push(
            &format!("{name}_start"),
            &format!("initial value of {name}"),
            param(Unit::Kelvin, start),
            Kind::Start(i),
        );
    }
    t.vars
}

#[derive(Debug, Clone, Copy)]
struct Spec {
    causality: Causality,
    variability: Variability,
    initial: Initial,
    unit: Option<Unit>,
    start: Option<f64>,
}

#[derive(Debug, Default)]
struct Table {
    vars: Vec<Variable>,
}

impl Table {
    fn push(&mut self, name: &str, description: &str, spec: Spec, kind: Kind) {
        let vr = u32::try_from(self.vars.len()).unwrap_or(u32::MAX);
        self.vars.push(Variable {
            name: name.to_owned(),
            vr,
            description: description.to_owned(),
            causality: spec.causality,
            variability: spec.variability,
            initial: spec.initial,
            unit: spec.unit,
            start: spec.start,
            kind,
        });
    }
}
