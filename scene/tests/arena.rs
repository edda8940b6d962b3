//! `arena-10k` is the playground's cell ten times over: each of its cells
//! is the playground's props, spawn points and settings moved to the cell's
//! centre, so the arena has the playground's density and what the server
//! costs per player there compares with the playground's.

use quiver_scene::library;
use toml::{Table, Value};

/// The cells' centres (x, z): a 5 × 2 grid 100 m apart.
fn centres() -> Vec<[f64; 2]> {
    let mut centres = Vec::new();
    for z in [-50.0, 50.0] {
        for k in 0..5 {
            centres.push([-200.0 + 100.0 * f64::from(k), z]);
        }
    }
    centres
}

fn table(name: &str) -> Table {
    let text = library::builtin(name).expect("a built-in scene");
    text.parse::<Table>().expect("the scene is TOML")
}

fn tables<'t>(scene: &'t Table, key: &str) -> Vec<&'t Table> {
    scene
        .get(key)
        .and_then(Value::as_array)
        .expect("an array of tables")
        .iter()
        .map(|v| v.as_table().expect("a table"))
        .collect()
}

/// Keys whose values are points in the world, which move with the cell.
const POINTS: [&str; 5] = ["position", "start", "end", "a", "b"];

/// `value` moved by `by` if it is a point (or a list of points).
fn moved(value: &Value, by: [f64; 2]) -> Value {
    let number = |v: &Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    match value.as_array() {
        Some(items) if items.len() == 3 && items.iter().all(|v| number(v).is_some()) => {
            let p: Vec<f64> = items.iter().filter_map(number).collect();
            Value::Array(vec![
                Value::Float(p[0] + by[0]),
                Value::Float(p[1]),
                Value::Float(p[2] + by[1]),
            ])
        }
        Some(items) => Value::Array(items.iter().map(|v| moved(v, by)).collect()),
        None => value.clone(),
    }
}

/// Whether two TOML values are equal, numbers to within rounding.
fn same(a: &Value, b: &Value) -> bool {
    let number = |v: &Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    match (a, b) {
        (Value::Array(a), Value::Array(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(a, b)| same(a, b))
        }
        (Value::Table(a), Value::Table(b)) => {
            a.len() == b.len() && a.iter().all(|(k, v)| b.get(k).is_some_and(|w| same(v, w)))
        }
        _ => match (number(a), number(b)) {
            (Some(a), Some(b)) => (a - b).abs() < 1e-9,
            _ => a == b,
        },
    }
}

/// The playground's `thing` as cell `cell` (at `by`) holds it: moved, and
/// named with the cell's number.
fn in_cell(thing: &Table, cell: usize, by: [f64; 2]) -> Table {
    thing
        .iter()
        .map(|(key, value)| {
            let value = if POINTS.contains(&key.as_str()) {
                moved(value, by)
            } else if key == "name" {
                Value::String(format!("{}-{cell}", value.as_str().expect("a name")))
            } else {
                value.clone()
            };
            (key.clone(), value)
        })
        .collect()
}

#[test]
fn every_cell_of_the_arena_is_the_playground_moved_to_its_place() {
    let playground = table("playground");
    let arena = table("arena-10k");
    let centres = centres();

    assert_eq!(arena.get("collision"), playground.get("collision"));
    let settings = |t: &Table| {
        let mut world = t["world"].as_table().expect("[world]").clone();
        world.remove("name");
        world.remove("description");
        world
    };
    assert_eq!(settings(&arena), settings(&playground), "[world]");

    // The ground is one plane; every other collider and every body is one
    // cell's copy of the playground's, cell by cell.
    let (ground, posts) = tables(&playground, "collider")
        .split_first()
        .map(|(g, rest)| (*g, rest.to_vec()))
        .expect("the playground has a ground");
    let arena_colliders = tables(&arena, "collider");
    assert_eq!(arena_colliders[0], ground);
    let bodies = tables(&playground, "body");
    let arena_bodies = tables(&arena, "body");
    assert_eq!(arena_colliders.len(), 1 + posts.len() * centres.len());
    assert_eq!(arena_bodies.len(), bodies.len() * centres.len());
    for (cell, &by) in centres.iter().enumerate() {
        for (i, post) in posts.iter().enumerate() {
            let theirs = arena_colliders[1 + cell * posts.len() + i];
            let ours = in_cell(post, cell, by);
            assert!(
                same(&Value::Table(ours.clone()), &Value::Table(theirs.clone())),
                "cell {cell} collider {i}: {theirs:?}, the playground's moved: {ours:?}"
            );
        }
        for (i, body) in bodies.iter().enumerate() {
            let theirs = arena_bodies[cell * bodies.len() + i];
            let ours = in_cell(body, cell, by);
            assert!(
                same(&Value::Table(ours.clone()), &Value::Table(theirs.clone())),
                "cell {cell} body {i}: {theirs:?}, the playground's moved: {ours:?}"
            );
        }
    }

    // The avatar: the playground's, with its spawn points in every cell and
    // room for as many players per cell.
    let avatar = |t: &Table| t["avatar"].as_table().expect("[avatar]").clone();
    let (mut ours, mut theirs) = (avatar(&playground), avatar(&arena));
    let spawn = ours.remove("spawn").expect("spawn points");
    let capacity = ours["max_players"].as_integer().expect("max_players");
    ours.insert(
        "max_players".into(),
        Value::Integer(capacity * centres.len() as i64),
    );
    let every_cell: Vec<Value> = centres
        .iter()
        .flat_map(|&by| {
            moved(&spawn, by)
                .as_array()
                .expect("a list of points")
                .clone()
        })
        .collect();
    assert!(
        same(
            &Value::Array(every_cell),
            &theirs.remove("spawn").expect("spawn points")
        ),
        "the arena's spawn points are not the playground's in each cell"
    );
    assert_eq!(ours, theirs, "[avatar]");
}
