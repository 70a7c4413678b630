//! Scale invariance of the nonlinear solve: a Neo-Hookean bar bent by a force, or moved
//! at its end, written in m/Pa, in the numbers of mm/MPa (lengths ×1000, E ÷1e6, forces
//! in N unchanged, so that every stress number is ÷1e6), with `unit = "mm"`, and with E
//! from 1e-2 to 1e12 Pa (forces ∝ E). In exact arithmetic these are one problem: the
//! strains are the same and the displacements scale with the lengths. So Newton must take
//! the same iterations and reach the same (scaled) state to roundoff: a tolerance, floor,
//! shift or line-search threshold in absolute units would show here.

use crate::extremes::{num, run_scene, Run};

/// The load of the bar's free end.
#[derive(Clone, Copy, PartialEq)]
enum Load {
    /// `total_force` [0, 0, −4 N] at E = 1 MPa: a tip deflection of about a fifth of the length.
    Force,
    /// The end moved by [10, 0, −15] mm: 20 % stretch and a transverse offset.
    Displacement,
}

/// One way of writing the scene.
struct Variant {
    label: String,
    /// The `spacing` number and the `unit` key.
    spacing: f64,
    unit: &'static str,
    youngs: f64,
    /// The force number (N) and the displacement numbers (in the scene's length numbers).
    force: f64,
    displacement: [f64; 3],
    /// What the displacements written (always in metres after `unit`) are, in units of
    /// the reference's.
    length_scale: f64,
    /// What the forces are, in units of the reference's.
    force_scale: f64,
}

fn variants() -> Vec<Variant> {
    let base = |label: &str, youngs: f64| Variant {
        label: label.to_string(),
        spacing: 0.01,
        unit: "m",
        youngs,
        force: 4.0 * youngs / 1e6,
        displacement: [0.01, 0.0, -0.015],
        length_scale: 1.0,
        force_scale: youngs / 1e6,
    };
    let mut v = vec![
        base("m, Pa", 1e6),
        Variant {
            label: "mm, MPa (numbers)".into(),
            spacing: 10.0,
            youngs: 1.0,
            force: 4.0,
            displacement: [10.0, 0.0, -15.0],
            length_scale: 1000.0,
            force_scale: 1.0,
            ..base("", 1e6)
        },
        // The unit key converts to metres at reading: the same SI problem.
        Variant { label: "unit = mm, Pa".into(), spacing: 10.0, unit: "mm", ..base("", 1e6) },
    ];
    for youngs in [1e-2, 1.0, 1e3, 1e9, 1e12] {
        v.push(base(&format!("E = {youngs:e} Pa"), youngs));
    }
    v
}

fn bar_scene(load: Load, v: &Variant) -> String {
    let Variant { spacing, unit, youngs, force, displacement: [dx, dy, dz], .. } = v;
    let end = match load {
        Load::Force => format!("[[load]]\nselection = \"end\"\ntotal_force = [0, 0, {:e}]\n", -force),
        Load::Displacement => {
            format!("[[fix]]\nselection = \"end\"\ndisplacement = [{dx:e}, {dy:e}, {dz:e}]\n")
        }
    };
    format!(
        "[mesh]\nbox = {{ vertices = [6, 3, 3], spacing = {spacing:e} }}\nunit = \"{unit}\"\n\n\
         [selection.root]\nside = \"x_min\"\n[selection.end]\nside = \"x_max\"\n\n\
         [[material]]\nmodel = \"neohookean\"\nyoungs = {youngs:e}\npoisson = 0.3\n\n\
         [[fix]]\nselection = \"root\"\n{end}\n\
         [analysis]\nmodel = \"nonlinear\"\nload_steps = 2\n\n[output]\npicture = false\n"
    )
}

/// Iterations per attempted step.
fn iterations(run: &Run) -> Vec<u64> {
    run.analysis()["load_steps_attempted"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["iterations"].as_u64().unwrap())
        .collect()
}

fn check_invariance(load: Load, tag: &str) {
    let mut reference: Option<(Vec<u64>, Vec<f64>, Vec<f64>)> = None;
    for (i, v) in variants().iter().enumerate() {
        let run = run_scene("scale", &format!("{tag}-{i}"), &bar_scene(load, v));
        assert_eq!(run.output.status.code(), Some(0), "{}: {}", v.label, run.stderr());
        let a = run.analysis();
        assert_eq!(a["status"]["status"], "converged", "{}", v.label);
        let (_, u) = run.displacements();
        let u: Vec<f64> = u.iter().map(|x| x / v.length_scale).collect();
        // Per fix: the total of a scene held and moved by fixes alone is zero.
        let reaction: Vec<f64> = a["reactions"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| (0..3).map(|c| num(&r["force_n"][c]) / v.force_scale))
            .collect();
        let its = iterations(&run);
        eprintln!("{tag} {:<18}: iterations per step {its:?}, max |u| {:.6e}", v.label, num(&a["max_displacement_m"]));
        match &reference {
            None => {
                assert!(its.iter().sum::<u64>() >= 4, "{}: too easy a problem to test ({its:?})", v.label);
                assert!(reaction.iter().any(|r| r.abs() > 0.1), "{}: no reaction to compare ({reaction:?})", v.label);
                reference = Some((its, u, reaction));
            }
            Some((its0, u0, r0)) => {
                assert_eq!(&its, its0, "{}: Newton iterations per step differ from m/Pa's", v.label);
                let scale = u0.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                let diff = u.iter().zip(u0).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                assert!(
                    diff <= 1e-10 * scale,
                    "{}: displacements differ by {:e} of the largest",
                    v.label,
                    diff / scale
                );
                let r_scale = r0.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                assert_eq!(reaction.len(), r0.len());
                let r_diff = reaction.iter().zip(r0).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                assert!(r_diff <= 1e-10 * r_scale, "{}: reactions differ by {:e}", v.label, r_diff / r_scale);
                eprintln!(
                    "{tag} {:<18}: off m/Pa by {:.1e} (displacements), {:.1e} (reactions)",
                    v.label,
                    diff / scale,
                    r_diff / r_scale
                );
            }
        }
    }
}

#[test]
fn neohookean_bar_under_a_force_is_the_same_in_any_units_and_at_any_modulus() {
    check_invariance(Load::Force, "force");
}

#[test]
fn neohookean_bar_moved_at_its_end_is_the_same_in_any_units_and_at_any_modulus() {
    check_invariance(Load::Displacement, "displacement");
}
