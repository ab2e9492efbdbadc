//! Tests of the plots: what is drawn where, from data alone.

use super::*;

#[test]
fn held_inputs_are_drawn_over_the_interval_they_applied_to() {
    let hours = [0.0, 0.25, 0.5];
    // ṁ read at t_1 applied over [t_0, t_1).
    assert_eq!(
        stairs_from_end(&hours, &[9.0, 1.0, 2.0]),
        vec![(0.0, 1.0), (0.25, 1.0), (0.25, 2.0), (0.5, 2.0)]
    );
    assert_eq!(
        stairs_from_start(&hours, &[1.0, 2.0, 3.0], |v| v),
        vec![(0.0, 1.0), (0.25, 1.0), (0.25, 2.0), (0.5, 2.0), (0.5, 3.0)]
    );
}

#[test]
fn the_envelope_is_min_median_max_over_the_finite_values() {
    let a = [1.0, 5.0, f64::NAN];
    let b = [3.0, 4.0, f64::NAN];
    let c = [2.0, f64::NAN, f64::NAN];
    let d = [9.0, 0.0, f64::NAN];
    let e = Envelope::of(&[&a, &b, &c, &d]);
    // Four values: the median is the mean of the middle two.
    assert_eq!((e.min[0], e.median[0], e.max[0]), (1.0, 2.5, 9.0));
    // NaN left out: three values.
    assert_eq!((e.min[1], e.median[1], e.max[1]), (0.0, 4.0, 5.0));
    assert!(e.min[2].is_nan() && e.median[2].is_nan() && e.max[2].is_nan());
}

#[test]
fn heat_maps_grow_with_many_buildings_only() {
    assert_eq!(heat_map_size(3), SIZE);
    assert_eq!(heat_map_size(100), SIZE);
    assert_eq!(heat_map_size(1000), (SIZE.0, 3150));
    assert_eq!(heat_map_size(usize::MAX), (SIZE.0, 3200));
}

/// The text elements of an SVG, trimmed.
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = &t[t.find('>')? + 1..t.find("</text>")?];
            Some(body.trim().to_owned())
        })
        .collect()
}

#[test]
fn axis_labels_are_tidy() {
    assert_eq!(tidy(0.6000000000000001), "0.6");
    assert_eq!(tidy(2.0), "2");
    assert_eq!(tidy(-0.0001), "0");
    assert_eq!(tidy(-2.5), "-2.5");
    assert_eq!(tidy(0.125), "0.125");
}

#[test]
fn a_hundred_rows_are_labelled_every_fifth_from_the_first() {
    let dir = tempfile::tempdir().expect("temp dir");
    register().expect("font");
    let map = HeatMap {
        title: "rows".to_owned(),
        value_label: "v [K]".to_owned(),
        rows: (0..100).map(models::generate::spreadsheet_name).collect(),
        edges_h: vec![0.0, 0.5, 1.0],
        values: (0..100).map(|i| vec![f64::from(i) - 50.0, 0.0]).collect(),
        scale: Scale::Diverging,
        x_max_h: 1.0,
    };
    let files = save(&map, dir.path(), "rows", heat_map_size(100)).expect("drawn");
    let (_, svg) = read(&files, "rows");
    let texts = svg_texts(&svg);
    let has = |name: &str| texts.iter().any(|t| t == name);
    // ≈ 5 px per row: every 5th building, A, F, K, …, CR.
    for name in ["A", "F", "K", "CR"] {
        assert!(has(name), "{name} is not labelled: {texts:?}");
    }
    for name in ["B", "E", "CV"] {
        assert!(!has(name), "{name} is labelled: {texts:?}");
    }
    // 100 × 2 cells and the colour bar's strips.
    assert!(svg.matches("<rect").count() >= 200);
}

/// The files of `written` with this stem: (PNG bytes, SVG text).
fn read(written: &[PathBuf], stem: &str) -> (Vec<u8>, String) {
    let path = |ext: &str| {
        written
            .iter()
            .find(|p| p.file_name().and_then(|n| n.to_str()) == Some(&format!("{stem}.{ext}")))
            .unwrap_or_else(|| panic!("{stem}.{ext} not written: {written:?}"))
    };
    let png = std::fs::read(path("png")).expect("PNG");
    assert!(
        png.starts_with(b"\x89PNG\r\n\x1a\n"),
        "{stem}.png is not a PNG"
    );
    assert!(png.len() > 1000, "{stem}.png is {} bytes", png.len());
    let svg = std::fs::read_to_string(path("svg")).expect("SVG text");
    assert!(
        svg.contains("<svg") && svg.trim_end().ends_with("</svg>"),
        "{stem}.svg is not an SVG"
    );
    (png, svg)
}

#[test]
fn plots_render_with_the_embedded_font() {
    let dir = tempfile::tempdir().expect("temp dir");
    let t = [0.0, 900.0, 1800.0];
    let temp = [289.15, 290.0, 291.0];
    let set = [291.15, 291.15, 296.15];
    let flow = [0.0, 4.0, 5.0];
    let data = PlotData {
        time_s: &t,
        duration_s: 1800.0,
        buildings: vec![BuildingTrace {
            name: "A",
            temp_k: &temp,
            setpoint_k: &set,
            user_flow_kg_s: &flow,
        }],
        supply_temp_k: &temp,
        producer_flow_kg_s: &flow,
    };
    let mut files = draw(dir.path(), &data).expect("plots");
    assert_eq!(files.len(), 8);
    let (_, temperatures) = read(&files, "temperatures");
    assert!(temperatures.contains("T_b A"), "one line per building");
    let (_, flows) = read(&files, "user_flows");
    assert!(flows.contains("ṁ_U A"), "one line per building");
    let (_, deviation) = read(&files, "temperature_deviation");
    assert!(deviation.contains("T_b − T_set [K]"));
    let admm = CoordinationPlotData {
        method: "ADMM",
        time_s: &t[..2],
        duration_s: 1800.0,
        primal_temp_k: &[0.5, 0.02],
        primal_flow_kg_s: &[0.0, 1e-3],
        iterations: &[24.0, 9.0],
        max_iterations: 30,
    };
    files.extend(draw_coordination(dir.path(), "admm", &admm).expect("admm plot"));
    assert_eq!(files.len(), 10);
    read(&files, "admm");
}

#[test]
fn thirty_buildings_are_drawn_as_a_band_and_heat_maps() {
    let dir = tempfile::tempdir().expect("temp dir");
    let n = 30;
    let steps = 8;
    let t: Vec<f64> = (0..=steps).map(|k| 900.0 * k as f64).collect();
    // Building i starts at 15, 16, 17 °C and drifts by (i − 15) / 20 K
    // per step; the set-point is 18 °C for all but the last building.
    let temps: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..=steps)
                .map(|k| 288.15 + (i % 3) as f64 + (i as f64 - 15.0) / 20.0 * k as f64)
                .collect()
        })
        .collect();
    let sets: Vec<Vec<f64>> = (0..n)
        .map(|i| vec![if i + 1 == n { 293.15 } else { 291.15 }; steps + 1])
        .collect();
    let flows: Vec<Vec<f64>> = (0..n)
        .map(|i| vec![8.0 * (n - i) as f64 / n as f64; steps + 1])
        .collect();
    let names: Vec<String> = (0..n).map(models::generate::spreadsheet_name).collect();
    let supply = vec![323.15; steps + 1];
    let producer = vec![150.0; steps + 1];
    let data = PlotData {
        time_s: &t,
        duration_s: 7200.0,
        buildings: (0..n)
            .map(|i| BuildingTrace {
                name: &names[i],
                temp_k: &temps[i],
                setpoint_k: &sets[i],
                user_flow_kg_s: &flows[i],
            })
            .collect(),
        supply_temp_k: &supply,
        producer_flow_kg_s: &producer,
    };
    let files = draw(dir.path(), &data).expect("plots");
    assert_eq!(files.len(), 8);
    // A later run into the same folder clears them.
    for f in &files {
        let name = f.file_name().and_then(|n| n.to_str()).expect("a name");
        assert!(
            super::super::folder::OUTPUT_FILES.contains(&name),
            "{name} is not in folder::OUTPUT_FILES"
        );
    }

    let (_, temperatures) = read(&files, "temperatures");
    for text in [
        "min, median, max over 30 buildings",
        "T_b min … max (30 buildings)",
        "T_b median",
        // The set-points differ: their band.
        "T_set highest",
        "T_set lowest",
    ] {
        assert!(
            temperatures.contains(text),
            "temperatures.svg lacks {text:?}"
        );
    }
    assert!(
        !svg_texts(&temperatures).iter().any(|t| t == "T_b A"),
        "no line per building at N = 30"
    );

    let (_, deviation) = read(&files, "temperature_deviation");
    let texts = svg_texts(&deviation);
    for text in [
        "Building temperature deviation from the set-point",
        "T_b − T_set [K]",
        "Building (network order)",
        // 30 rows of ≈ 17 px: every building is labelled.
        "A",
        "B",
        "AD",
        // The colour bar: −10 … +10 K (the deviations reach −8.25 K).
        "-10",
        "+10",
    ] {
        assert!(
            texts.iter().any(|t| t == text),
            "temperature_deviation.svg lacks {text:?}: {texts:?}"
        );
    }
    // One cell per building and interval, plus the colour bar's strips.
    let cells = deviation.matches("<rect").count();
    assert!(
        cells >= n * steps,
        "{cells} rectangles for {n} × {steps} cells"
    );

    let (_, flows) = read(&files, "user_flows");
    assert!(
        flows.contains("ṁ_U [kg/s]"),
        "user_flows.svg is the heat map"
    );
    assert!(
        !svg_texts(&flows).iter().any(|t| t == "ṁ_U A"),
        "no line per building at N = 30"
    );
    read(&files, "producer");
}

#[test]
fn a_tree_gets_one_panel_per_branch() {
    let dir = tempfile::tempdir().expect("temp dir");
    let t = [0.0, 900.0];
    let temp = [289.15, 290.0];
    let set = [291.15, 291.15];
    let flow = [0.0, 4.0];
    let names = ["A", "B", "C"];
    let data = PlotData {
        time_s: &t,
        duration_s: 900.0,
        buildings: names
            .iter()
            .map(|name| BuildingTrace {
                name,
                temp_k: &temp,
                setpoint_k: &set,
                user_flow_kg_s: &flow,
            })
            .collect(),
        supply_temp_k: &temp,
        producer_flow_kg_s: &flow,
    };
    let branches = [
        Branch {
            root: "B".to_owned(),
            buildings: vec![1],
        },
        Branch {
            root: "C".to_owned(),
            buildings: vec![2],
        },
    ];
    let files = draw_branches(dir.path(), &data, &branches).expect("plots");
    assert_eq!(files.len(), 2);
    let (_, svg) = read(&files, "branches");
    assert!(
        svg.contains("Branch B") && svg.contains("Branch C"),
        "a panel each"
    );
    assert!(
        svg.contains("T_b C") && !svg.contains("T_b A"),
        "the root is in no branch"
    );
}
