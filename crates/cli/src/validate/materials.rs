//! The checks of a `[[material]]` table: the keys its model takes, the moduli a double
//! can carry, and the rubber models' constants.

use super::{at, list, num, quoted, Invalid, Step, MODULUS_RANGE_PA};
use crate::scene::{MaterialModel, MaterialSpec};

/// The keys each model takes, beside `name`, `model`, `density` and `elements`.
fn model_keys(model: MaterialModel) -> &'static [&'static str] {
    match model {
        MaterialModel::Linear | MaterialModel::Neohookean => &["youngs", "poisson"],
        MaterialModel::MooneyRivlin => &["c10", "c01", "bulk", "poisson"],
        MaterialModel::Yeoh => &["c10", "c20", "c30", "bulk", "poisson"],
        MaterialModel::Ogden => &["mu", "alpha", "bulk", "poisson"],
    }
}

/// The checks of one `[[material]]`: its keys against its model, then its constants, the
/// rubber models' through their constructors so that the reason is the material crate's.
pub(super) fn material_spec(p: &[Step], m: &MaterialSpec, out: &mut Vec<Invalid>) {
    let model = m.model.key();
    let allowed = model_keys(m.model);
    let given: [(&str, Option<String>); 10] = [
        ("youngs", m.youngs.map(num)),
        ("poisson", m.poisson.map(num)),
        ("bulk", m.bulk.map(num)),
        ("c10", m.c10.map(num)),
        ("c01", m.c01.map(num)),
        ("c20", m.c20.map(num)),
        ("c30", m.c30.map(num)),
        ("mu", m.mu.as_deref().map(list)),
        ("alpha", m.alpha.as_deref().map(list)),
        ("density", m.density.map(num)),
    ];
    let before = out.len();
    for (key, value) in &given {
        if let Some(value) = value {
            if *key != "density" && !allowed.contains(key) {
                out.push(Invalid::new(
                    &at(p, key),
                    value.clone(),
                    format!("is not a constant of model = \"{model}\", which takes {}", allowed.join(", ")),
                ));
            }
        }
    }
    let model_value = quoted(model);
    let required: &[&str] = match m.model {
        MaterialModel::Linear | MaterialModel::Neohookean => &["youngs", "poisson"],
        MaterialModel::MooneyRivlin => &["c10", "c01"],
        MaterialModel::Yeoh => &["c10"],
        MaterialModel::Ogden => &["mu", "alpha"],
    };
    for key in required {
        if given.iter().any(|(k, v)| k == key && v.is_none()) {
            out.push(Invalid::new(
                &at(p, "model"),
                model_value.clone(),
                format!("needs `{key}` ({})", describe_key(key)),
            ));
        }
    }
    if m.model.is_rubber() {
        match (m.bulk, m.poisson) {
            (Some(k), Some(nu)) => out.push(Invalid::new(
                &at(p, "bulk"),
                num(k),
                format!(
                    "give exactly one of `bulk` (κ, Pa) or `poisson` (ν, setting κ from μ₀), not both \
                     (poisson = {} is given too)",
                    num(nu)
                ),
            )),
            (None, None) => out.push(Invalid::new(
                &at(p, "model"),
                model_value.clone(),
                "needs exactly one of `bulk` (the bulk modulus κ, Pa) or `poisson` (ν, giving κ = 2μ₀(1 + ν) / \
                 (3(1 − 2ν)); 0.4995 gives κ ≈ 1000 μ₀)",
            )),
            _ => {}
        }
    }
    if out.len() > before {
        return;
    }
    match m.model {
        MaterialModel::Linear | MaterialModel::Neohookean => {
            let (Some(youngs), Some(poisson)) = (m.youngs, m.poisson) else { return };
            material(p, youngs, poisson, m.density, out);
        }
        _ => {
            rubber(p, m, out);
            check_density(p, m.density, out);
        }
    }
}

/// What a material key holds, for the message that it is missing.
fn describe_key(key: &str) -> &'static str {
    match key {
        "youngs" => "Young's modulus, Pa",
        "poisson" => "Poisson's ratio",
        "c10" => "C₁₀, Pa",
        "c01" => "C₀₁, Pa",
        "mu" => "the moduli μₚ in Pa, a list paired with `alpha`",
        "alpha" => "the exponents αₚ, a list paired with `mu`",
        _ => "a constant",
    }
}

/// A rubber model's constants: the material crate's refusal, put on the key it names, and
/// μ₀ and κ within [`MODULUS_RANGE_PA`].
fn rubber(p: &[Step], m: &MaterialSpec, out: &mut Vec<Invalid>) {
    use tetfem_material::MaterialError;
    let given = |key: &str| -> Option<f64> {
        match key {
            "c10" => m.c10,
            "c01" => m.c01,
            "c20" => m.c20,
            "c30" => m.c30,
            "bulk" => m.bulk,
            "poisson" => m.poisson,
            _ => None,
        }
    };
    match m.build() {
        Ok(built) => {
            let (lo, hi) = MODULUS_RANGE_PA;
            let mu0 = built.lame.mu;
            let kappa = built.lame.lambda + 2.0 * mu0 / 3.0;
            let first = if m.model == MaterialModel::Ogden { "mu" } else { "c10" };
            for (what, value, key) in [
                ("initial shear modulus μ₀", mu0, first),
                ("bulk modulus κ", kappa, if m.bulk.is_some() { "bulk" } else { "poisson" }),
            ] {
                if !(lo..=hi).contains(&value) {
                    let shown =
                        given(key).map_or_else(|| m.mu.as_deref().map(|v| format!("{v:?}")).unwrap_or_default(), num);
                    out.push(Invalid::new(
                        &at(p, key),
                        shown,
                        format!(
                            "gives {what} = {} Pa: it must lie between {} and {} Pa, where the squared stresses \
                             and energies the solver compares neither under- nor overflow double precision",
                            num(value),
                            num(lo),
                            num(hi)
                        ),
                    ));
                }
            }
        }
        Err(MaterialError::InvalidConstant { name, value, allowed, .. }) => {
            // The crate names a constant (`c10`, `mu[2]`) or a derived modulus
            // (`initial shear modulus 2 (c10 + c01)`), which is put on the first constant.
            let indexed = name
                .strip_suffix(']')
                .and_then(|n| n.split_once('['))
                .and_then(|(k, i)| Some((k.to_string(), i.parse::<usize>().ok()?)));
            let (path, shown, allowed) = if let Some((key, i)) = indexed {
                let mut q = at(p, &key);
                q.push(Step::Index(i));
                (q, num(value), allowed)
            } else if given(&name).is_some() {
                (at(p, &name), num(value), allowed)
            } else {
                let key = if m.model == MaterialModel::Ogden { "mu" } else { "c10" };
                let shown = match m.model {
                    MaterialModel::Ogden => {
                        m.mu.as_deref()
                            .map(|v| format!("[{}]", v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", ")))
                            .unwrap_or_default()
                    }
                    _ => given(key).map(num).unwrap_or_default(),
                };
                (at(p, key), shown, format!("gives {name} = {} Pa, which {allowed}", num(value)))
            };
            out.push(Invalid::new(&path, shown, allowed));
        }
        Err(MaterialError::OgdenTerms { mu, alpha }) => out.push(Invalid::new(
            &at(p, "alpha"),
            list(m.alpha.as_deref().unwrap_or_default()),
            format!(
                "holds {alpha} exponents and mu {mu} moduli: `mu` and `alpha` must pair up into 1 to 6 terms \
                 (the material crate: {})",
                MaterialError::OgdenTerms { mu, alpha }
            ),
        )),
        Err(e) => out.push(Invalid::new(&at(p, "model"), quoted(m.model.key()), e.to_string())),
    }
}

fn check_density(p: &[Step], density: Option<f64>, out: &mut Vec<Invalid>) {
    if let Some(rho) = density {
        if !(rho.is_finite() && rho > 0.0) {
            out.push(Invalid::new(&at(p, "density"), num(rho), "must be a positive, finite density in kg/m³"));
        }
    }
}

/// The checks of one material's constants: `p` is its path (`material` › index).
pub(super) fn material(p: &[Step], youngs: f64, poisson: f64, density: Option<f64>, out: &mut Vec<Invalid>) {
    let (lo, hi) = MODULUS_RANGE_PA;
    let range = format!(
        "must lie between {} and {} Pa: no solid is that {}, and at its stress scale the squared residuals and \
         energies the solver compares {} double precision, so it would report an equilibrium that is wrong \
         (E is in pascals: 1 MPa = 1e6)",
        num(lo),
        num(hi),
        if youngs < lo { "soft" } else { "stiff" },
        if youngs < lo { "underflow to 0 in" } else { "overflow" }
    );
    let e_ok = youngs.is_finite() && youngs > 0.0;
    if !e_ok {
        out.push(Invalid::new(
            &at(p, "youngs"),
            num(youngs),
            "Young's modulus must be positive and finite, in pascals",
        ));
    } else if !(lo..=hi).contains(&youngs) {
        out.push(Invalid::new(&at(p, "youngs"), num(youngs), range));
    }
    if !(poisson.is_finite() && poisson > -1.0 && poisson < 0.5) {
        out.push(Invalid::new(
            &at(p, "poisson"),
            num(poisson),
            "Poisson's ratio must lie strictly between -1 and 0.5 (0.5 is incompressible, which a \
             displacement-only model cannot represent)",
        ));
    } else if e_ok && (lo..=hi).contains(&youngs) {
        // ν near −1 or 0.5 makes μ or λ arbitrarily large even for a modest E.
        let mu = youngs / (2.0 * (1.0 + poisson));
        let lambda = youngs * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson));
        if mu > hi || lambda.abs() > hi {
            out.push(Invalid::new(
                &at(p, "poisson"),
                num(poisson),
                format!(
                    "gives Lamé constants μ = {} Pa and λ = {} Pa with youngs = {}: both must stay below {} Pa, \
                     where squared stresses overflow double precision; move ν away from {}",
                    num(mu),
                    num(lambda),
                    num(youngs),
                    num(hi),
                    if poisson > 0.0 { "0.5" } else { "-1" }
                ),
            ));
        }
    }
    check_density(p, density, out);
}
