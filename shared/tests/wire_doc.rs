//! `docs/multiprocess.md` against the code: its tables of header fields (offsets, sizes, types),
//! of iceoryx2 type names, sizes and alignments, of services and constants, of the transition
//! record and of policy sizes are parsed and compared with `shared/src/wire/`, so that a
//! process written in another language from that page alone meets the Rust one.

use std::any::type_name_of_val;
use std::mem::{align_of, offset_of, size_of, size_of_val};

use hiu_shared::policy::{Composition, PolicyNet};
use hiu_shared::transition::TransitionLayout;
use hiu_shared::wire::{
    ActorAck, EvalRequestHeader, EvalResultHeader, LearnerStatus, PolicyWeightsHeader,
    TransitionBatchHeader, ENV_ID_LEN, MAX_ACTORS, MAX_EVAL_TASKS, WIRE_FORMAT,
};
use iceoryx2::prelude::ZeroCopySend;

const DOC: &str = include_str!("../../docs/multiprocess.md");
const TRANSPORT: &str = include_str!("../src/wire/services.rs");

/// One Markdown table: the heading above it, its header cells and its rows (backticks removed).
struct Table {
    heading: String,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

fn cells(line: &str) -> Vec<String> {
    let inner = line.trim().trim_start_matches('|').trim_end_matches('|');
    inner
        .split('|')
        .map(|c| c.trim().replace('`', ""))
        .collect()
}

fn tables(doc: &str) -> Vec<Table> {
    let mut found: Vec<Table> = Vec::new();
    let mut heading = String::new();
    let mut in_table = false;
    for line in doc.lines() {
        let line = line.trim();
        if line.starts_with('#') {
            heading = line.trim_start_matches('#').trim().replace('`', "");
        }
        if !line.starts_with('|') {
            in_table = false;
            continue;
        }
        if !in_table {
            found.push(Table {
                heading: heading.clone(),
                header: cells(line),
                rows: Vec::new(),
            });
            in_table = true;
        } else if !line.contains("---") {
            found.last_mut().expect("a table").rows.push(cells(line));
        }
    }
    found
}

/// The table whose first header cell is `first` (and, when given, under heading `heading`).
fn table<'a>(tables: &'a [Table], heading: Option<&str>, first: &str) -> &'a Table {
    tables
        .iter()
        .find(|t| t.header[0] == first && heading.is_none_or(|h| t.heading == h))
        .unwrap_or_else(|| {
            panic!("docs/multiprocess.md has no table starting with '{first}' under {heading:?}")
        })
}

fn number(cell: &str) -> usize {
    cell.parse()
        .unwrap_or_else(|_| panic!("'{cell}' in docs/multiprocess.md is not a number"))
}

/// A header field as the page's table states it.
#[derive(Debug, PartialEq)]
struct Field {
    offset: usize,
    size: usize,
    ty: String,
    name: String,
}

/// The fields of a header struct in declaration order, from the compiler: the pattern names
/// every field (no `..`), so adding or removing one breaks this test's build.
macro_rules! fields {
    ($ty:ident { $($f:ident),* $(,)? }) => {{
        let $ty { $($f),* } = $ty::default();
        vec![$(Field {
            offset: offset_of!($ty, $f),
            size: size_of_val(&$f),
            ty: type_name_of_val(&$f).to_string(),
            name: stringify!($f).to_string(),
        }),*]
    }};
}

/// The iceoryx2 type name a binary declares for `T` (what another language must match).
fn iceoryx2_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: only reads the declared name; every type here is `#[repr(C)]` plain data.
    unsafe { <T as ZeroCopySend>::type_name() }
}

/// Every header struct: its iceoryx2 type name, its size and its fields, from the compiler.
fn headers() -> [(&'static str, usize, Vec<Field>); 6] {
    [
        (
            iceoryx2_name::<TransitionBatchHeader>(),
            size_of::<TransitionBatchHeader>(),
            fields!(TransitionBatchHeader {
                format,
                actor_id,
                incarnation,
                obs_dim,
                action_dim,
                n_tasks,
                record_len,
                count,
                policy_version,
                sequence,
                env_id,
            }),
        ),
        (
            iceoryx2_name::<PolicyWeightsHeader>(),
            size_of::<PolicyWeightsHeader>(),
            fields!(PolicyWeightsHeader {
                version,
                grad_steps,
                param_count,
            }),
        ),
        (
            iceoryx2_name::<LearnerStatus>(),
            size_of::<LearnerStatus>(),
            fields!(LearnerStatus {
                insert_limit,
                inserted,
                grad_steps,
                policy_version,
                stopping,
                n_acks,
            }),
        ),
        (
            iceoryx2_name::<ActorAck>(),
            size_of::<ActorAck>(),
            fields!(ActorAck {
                actor_id,
                incarnation,
                next_sequence,
                transitions,
                publisher_low,
                publisher_high,
                refused,
                reserved,
            }),
        ),
        (
            iceoryx2_name::<EvalRequestHeader>(),
            size_of::<EvalRequestHeader>(),
            fields!(EvalRequestHeader {
                format,
                n_tasks,
                episodes,
                horizon,
                iteration,
                grad_steps,
                request_id,
                param_count,
                seed,
                ignore_done,
                policy_of_task,
            }),
        ),
        (
            iceoryx2_name::<EvalResultHeader>(),
            size_of::<EvalResultHeader>(),
            fields!(EvalResultHeader {
                format,
                n_tasks,
                episodes,
                evaluator_pid,
                iteration,
                grad_steps,
                request_id,
            }),
        ),
    ]
}

#[test]
fn every_header_table_gives_the_struct_fields_offsets_sizes_and_types() {
    let all = tables(DOC);
    for (name, size, code) in headers() {
        let doc: Vec<Field> = table(&all, Some(name), "offset")
            .rows
            .iter()
            .map(|r| Field {
                offset: number(&r[0]),
                size: number(&r[1]),
                ty: r[2].clone(),
                name: r[3].clone(),
            })
            .collect();
        assert_eq!(doc, code, "the field table of {name}");
        // The page promises no padding: the fields tile the struct.
        let mut end = 0;
        for f in &code {
            assert_eq!(
                f.offset, end,
                "{name}.{} follows the previous field",
                f.name
            );
            end += f.size;
        }
        assert_eq!(end, size, "{name}'s fields fill its {size} bytes");
    }
}

#[test]
fn type_names_sizes_and_alignments_are_those_iceoryx2_sees() {
    let all = tables(DOC);
    let summary = table(&all, None, "type name");
    let code = [
        (
            iceoryx2_name::<TransitionBatchHeader>(),
            "TransitionBatchHeader",
            size_of::<TransitionBatchHeader>(),
            align_of::<TransitionBatchHeader>(),
        ),
        (
            iceoryx2_name::<PolicyWeightsHeader>(),
            "PolicyWeightsHeader",
            size_of::<PolicyWeightsHeader>(),
            align_of::<PolicyWeightsHeader>(),
        ),
        (
            iceoryx2_name::<LearnerStatus>(),
            "LearnerStatus",
            size_of::<LearnerStatus>(),
            align_of::<LearnerStatus>(),
        ),
        (
            iceoryx2_name::<ActorAck>(),
            "ActorAck",
            size_of::<ActorAck>(),
            align_of::<ActorAck>(),
        ),
        (
            iceoryx2_name::<EvalRequestHeader>(),
            "EvalRequestHeader",
            size_of::<EvalRequestHeader>(),
            align_of::<EvalRequestHeader>(),
        ),
        (
            iceoryx2_name::<EvalResultHeader>(),
            "EvalResultHeader",
            size_of::<EvalResultHeader>(),
            align_of::<EvalResultHeader>(),
        ),
        (
            iceoryx2_name::<f32>(),
            "f32",
            size_of::<f32>(),
            align_of::<f32>(),
        ),
        (
            iceoryx2_name::<f64>(),
            "f64",
            size_of::<f64>(),
            align_of::<f64>(),
        ),
    ];
    let doc: Vec<(String, String, usize, usize)> = summary
        .rows
        .iter()
        .map(|r| (r[0].clone(), r[1].clone(), number(&r[2]), number(&r[3])))
        .collect();
    let code: Vec<(String, String, usize, usize)> = code
        .iter()
        .map(|&(n, rust, size, align)| (n.to_string(), rust.to_string(), size, align))
        .collect();
    assert_eq!(doc, code);
    // The names are explicit, not Rust paths that differ between crates.
    assert_eq!(code[0].0, "HiuTransitionBatchHeader");
}

/// The value of `const NAME: TYPE = VALUE;` in services.rs.
fn transport_const(name: &str) -> &'static str {
    let start = TRANSPORT
        .find(&format!("const {name}:"))
        .unwrap_or_else(|| panic!("services.rs declares no {name}"));
    let line = TRANSPORT[start..].lines().next().expect("a line");
    let value = line.split('=').nth(1).expect("an initialiser");
    value.trim().trim_end_matches(';').trim_matches('"')
}

#[test]
fn services_settings_and_constants_are_the_transports() {
    let all = tables(DOC);
    let services = table(&all, None, "service");
    let names: Vec<&str> = services.rows.iter().map(|r| r[0].as_str()).collect();
    let code = [
        transport_const("TRANSITIONS"),
        transport_const("WEIGHTS"),
        transport_const("STATUS"),
        transport_const("TAP"),
        transport_const("EVAL_REQUESTS"),
        transport_const("EVAL_RESULTS"),
    ];
    assert_eq!(names, code);
    let elements = [
        "f32",
        "f32",
        iceoryx2_name::<ActorAck>(),
        "f32",
        "f32",
        "f64",
    ];
    let user_headers = [
        iceoryx2_name::<TransitionBatchHeader>(),
        iceoryx2_name::<PolicyWeightsHeader>(),
        iceoryx2_name::<LearnerStatus>(),
        iceoryx2_name::<TransitionBatchHeader>(),
        iceoryx2_name::<EvalRequestHeader>(),
        iceoryx2_name::<EvalResultHeader>(),
    ];
    for (i, row) in services.rows.iter().enumerate() {
        assert_eq!(
            (row[1].as_str(), row[2].as_str()),
            (elements[i], user_headers[i])
        );
    }

    let settings = all
        .iter()
        .find(|t| t.header[0] == "service" && t.header[1] == "max publishers")
        .expect("the services' settings table");
    let spare: usize = number(transport_const("SPARE_PORTS"));
    let queue: usize = number(transport_const("TRANSITION_QUEUE"));
    let tap_queue: usize = number(transport_const("TAP_QUEUE"));
    let eval_queue: usize = number(transport_const("EVAL_QUEUE"));
    let ports = MAX_ACTORS + spare;
    // max publishers, max subscribers, max nodes, history, subscriber max buffer, subscriber
    // max borrowed samples ("-": iceoryx2's default), safe overflow.
    let expected = [
        [ports, 1, ports, 0, queue],
        [1, ports, ports, 1, 1],
        [1, ports, ports, 1, 1],
        [1, spare, ports, 0, tap_queue],
        [1, spare, ports, 0, eval_queue],
        [spare, 1, ports, 0, eval_queue],
    ];
    let borrowed = ["1", "-", "-", "-", "-", "-"];
    let overflow = ["off", "on", "on", "on", "on", "on"];
    for (i, (row, want)) in settings.rows.iter().zip(expected).enumerate() {
        let got: Vec<usize> = row[1..6].iter().map(|c| number(c)).collect();
        assert_eq!(got, want, "settings of {}", row[0]);
        assert_eq!(row[6], borrowed[i], "borrowed samples of {}", row[0]);
        assert!(
            row[7].starts_with(overflow[i]),
            "safe overflow of {}: {}",
            row[0],
            row[7]
        );
    }
    assert_eq!(settings.rows.len(), 6);
    // The values above are those the transport's builders set.
    for setting in [
        ".max_subscribers(1)",
        ".subscriber_max_borrowed_samples(1)",
        ".subscriber_max_buffer_size(TRANSITION_QUEUE)",
        ".max_publishers(MAX_ACTORS + SPARE_PORTS)",
        "publishers: 1,\n        subscribers: SPARE_PORTS,\n        buffer: TAP_QUEUE,",
        "publishers: 1,\n        subscribers: SPARE_PORTS,\n        buffer: EVAL_QUEUE,",
        "publishers: SPARE_PORTS,\n        subscribers: 1,\n        buffer: EVAL_QUEUE,",
        ".history_size(0)\n        .enable_safe_overflow(true)",
    ] {
        assert!(TRANSPORT.contains(setting), "services.rs sets {setting}");
    }

    let constants = table(&all, None, "constant");
    let values: Vec<(String, usize)> = constants
        .rows
        .iter()
        .map(|r| (r[0].clone(), number(&r[1])))
        .collect();
    let code = [
        ("WIRE_FORMAT", WIRE_FORMAT as usize),
        ("ENV_ID_LEN", ENV_ID_LEN),
        ("MAX_ACTORS", MAX_ACTORS),
        ("MAX_EVAL_TASKS", MAX_EVAL_TASKS),
    ]
    .map(|(n, v)| (n.to_string(), v));
    assert_eq!(values, code);
}

#[test]
fn the_record_tables_are_the_transition_layout() {
    let all = tables(DOC);
    let example = all
        .iter()
        .find(|t| t.header[..2] == ["field", "offset"])
        .expect("the Reacher record table");
    let l = TransitionLayout::new(8, 3, 3);
    let code = [
        ("obs", l.obs()),
        ("action", l.action()),
        ("reward", l.reward()),
        ("done", l.done()),
        ("next_obs", l.next_obs()),
        ("truncated", l.truncated()..l.truncated() + 1),
    ]
    .map(|(name, r)| (name.to_string(), r.start, r.len()));
    let doc: Vec<(String, usize, usize)> = example
        .rows
        .iter()
        .map(|r| (r[0].clone(), number(&r[1]), number(&r[2])))
        .collect();
    assert_eq!(doc, code);
    assert_eq!(l.record_len(), 26);

    let lengths = table(&all, None, "env");
    assert_eq!(lengths.header[4], "record_len");
    for r in &lengths.rows {
        let (o, a, t) = (number(&r[1]), number(&r[2]), number(&r[3]));
        let layout = TransitionLayout::new(o, a, t);
        assert_eq!(number(&r[4]), layout.record_len(), "record of {}", r[0]);
    }
}

#[test]
fn the_policy_sizes_are_the_networks_parameter_counts() {
    let all = tables(DOC);
    let sizes = all
        .iter()
        .find(|t| t.header[0] == "env" && t.header.last().is_some_and(|h| h == "parameters"))
        .expect("the policy size table");
    assert!(!sizes.rows.is_empty());
    for r in &sizes.rows {
        let (o, a, k, h) = (number(&r[1]), number(&r[2]), number(&r[3]), number(&r[4]));
        for composition in [Composition::WeightedSum, Composition::Product] {
            let net = PolicyNet::new(o, a, h, k, Some(composition)).expect("a policy");
            assert_eq!(number(&r[5]), net.n_params(), "policy of {}", r[0]);
        }
    }
}
