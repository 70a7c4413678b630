//! Test data files: one homogeneous test (a mode) per CSV file, read into stretch and
//! nominal stress in pascals.

use crate::FitError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A homogeneous test of an incompressible (or nearly incompressible) specimen, stretched
/// by λ along direction 1 with direction 3 traction-free.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Simple tension or compression: λ₁ = λ, both lateral directions free.
    Uniaxial,
    /// Equal stretch λ in directions 1 and 2, direction 3 free; the stress is that along 1.
    Equibiaxial,
    /// Planar tension: λ₁ = λ, λ₂ = 1 held, direction 3 free.
    PureShear,
}

impl Mode {
    /// The three modes, in the order reports list them.
    pub const ALL: [Mode; 3] = [Mode::Uniaxial, Mode::Equibiaxial, Mode::PureShear];

    /// The name a data file and the reports spell it with.
    pub fn key(self) -> &'static str {
        match self {
            Mode::Uniaxial => "uniaxial",
            Mode::Equibiaxial => "equibiaxial",
            Mode::PureShear => "pure_shear",
        }
    }

    /// The mode a data file names, if it is one.
    pub fn from_key(key: &str) -> Option<Mode> {
        Mode::ALL.into_iter().find(|m| m.key() == key)
    }

    /// The principal stretches (λ₁, λ₂, λ₃) of the incompressible test at stretch `l`.
    pub fn incompressible_stretches(self, l: f64) -> [f64; 3] {
        match self {
            Mode::Uniaxial => {
                let t = l.sqrt().recip();
                [l, t, t]
            }
            Mode::Equibiaxial => [l, l, (l * l).recip()],
            Mode::PureShear => [l, 1.0, l.recip()],
        }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

/// One measured point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DataPoint {
    /// The stretch λ along the loaded direction (1 + engineering strain).
    pub stretch: f64,
    /// Nominal (first Piola, engineering) stress along it: force over undeformed area, Pa.
    pub stress: f64,
}

/// The points of one test and where they came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TestData {
    /// The file (or other origin) the points were read from, for reports and errors.
    pub source: String,
    /// The kind of test.
    pub mode: Mode,
    /// The points, in file order.
    pub points: Vec<DataPoint>,
}

impl TestData {
    /// Reads a data file (see [`TestData::parse`] for the format).
    ///
    /// # Errors
    /// [`FitError::Io`] if the file cannot be read, and the errors of [`TestData::parse`].
    pub fn read(path: &Path) -> Result<TestData, FitError> {
        let source = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| FitError::Io { file: source.clone(), source: e })?;
        TestData::parse(&text, &source)
    }

    /// Parses the text of a data file; `source` names it in errors.
    ///
    /// Lines starting with `#` and blank lines are skipped. The first other line is
    /// `mode,uniaxial` (or `equibiaxial`, `pure_shear`); the next is the header, `stretch`
    /// or `strain` (engineering, λ − 1) then `nominal_stress_pa`, `nominal_stress_kpa` or
    /// `nominal_stress_mpa`; then one `x,stress` row per point.
    ///
    /// # Errors
    /// [`FitError::Csv`] naming the file and the 1-based line: an unknown mode or header,
    /// a row without exactly two values, a value that is not a finite number, a stretch
    /// that is not positive, or a file without points.
    pub fn parse(text: &str, source: &str) -> Result<TestData, FitError> {
        let err = |line: usize, reason: String| FitError::Csv { file: source.to_string(), line, reason };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));

        let (n, line) = lines
            .next()
            .ok_or_else(|| err(0, "empty file: expected `mode,uniaxial` (or equibiaxial, pure_shear)".into()))?;
        let fields = split(line);
        let mode = match fields.as_slice() {
            ["mode", name] => Mode::from_key(name).ok_or_else(|| {
                err(n, format!("unknown mode `{name}`: expected uniaxial, equibiaxial or pure_shear"))
            })?,
            _ => return Err(err(n, format!("expected `mode,uniaxial` (or equibiaxial, pure_shear), found `{line}`"))),
        };

        let (n, line) = lines.next().ok_or_else(|| {
            err(n, "no column header after the mode: expected e.g. `stretch,nominal_stress_mpa`".into())
        })?;
        let fields = split(line);
        let (is_strain, unit) = match fields.as_slice() {
            [x, y] => {
                let is_strain = match *x {
                    "stretch" => false,
                    "strain" => true,
                    other => return Err(err(n, format!("first column `{other}`: expected `stretch` or `strain`"))),
                };
                let unit = match *y {
                    "nominal_stress_pa" => 1.0,
                    "nominal_stress_kpa" => 1e3,
                    "nominal_stress_mpa" => 1e6,
                    other => {
                        return Err(err(
                            n,
                            format!(
                                "second column `{other}`: expected nominal_stress_pa, nominal_stress_kpa or \
                                 nominal_stress_mpa"
                            ),
                        ))
                    }
                };
                (is_strain, unit)
            }
            _ => {
                return Err(err(
                    n,
                    format!("expected a header of two columns like `stretch,nominal_stress_mpa`, found `{line}`"),
                ))
            }
        };

        let mut points = Vec::new();
        for (n, line) in lines {
            let fields = split(line);
            let [x, y] = fields.as_slice() else {
                return Err(err(n, format!("expected two values (x,stress), found {} in `{line}`", fields.len())));
            };
            let number = |s: &str, what: &str| match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(err(n, format!("{what} `{s}` is not a finite number"))),
            };
            let x = number(x, if is_strain { "strain" } else { "stretch" })?;
            let stress = number(y, "stress")? * unit;
            let stretch = if is_strain { 1.0 + x } else { x };
            if stretch <= 0.0 {
                return Err(err(n, format!("stretch {stretch} is not positive (a strain must exceed -1)")));
            }
            points.push(DataPoint { stretch, stress });
        }
        if points.is_empty() {
            return Err(err(n, "no data rows after the header".into()));
        }
        Ok(TestData { source: source.to_string(), mode, points })
    }
}

/// The comma-separated fields of `line`, trimmed; a trailing empty field (`1.2,3.4,`) is
/// dropped since spreadsheets write them.
fn split(line: &str) -> Vec<&str> {
    let mut fields: Vec<&str> = line.split(',').map(str::trim).collect();
    if fields.len() > 1 && fields.last() == Some(&"") {
        fields.pop();
    }
    fields
}

#[cfg(test)]
mod tests {
    use super::*;

    fn csv_error(text: &str) -> (usize, String) {
        match TestData::parse(text, "t.csv") {
            Err(FitError::Csv { file, line, reason }) => {
                assert_eq!(file, "t.csv");
                (line, reason)
            }
            other => panic!("expected a CSV error, got {other:?}"),
        }
    }

    #[test]
    fn reads_modes_units_and_strain() {
        let text = "# Treloar-like\n\nmode,uniaxial\nstretch,nominal_stress_mpa\n1.5,0.25\n2.0, 0.5 \n";
        let d = TestData::parse(text, "a.csv").unwrap();
        assert_eq!(d.mode, Mode::Uniaxial);
        assert_eq!(
            d.points,
            vec![DataPoint { stretch: 1.5, stress: 0.25e6 }, DataPoint { stretch: 2.0, stress: 0.5e6 }]
        );
        let d = TestData::parse("mode, pure_shear\nstrain,nominal_stress_kpa\n0.5,12,\n# end\n", "b.csv").unwrap();
        assert_eq!(d.mode, Mode::PureShear);
        assert_eq!(d.points, vec![DataPoint { stretch: 1.5, stress: 12e3 }]);
        let d = TestData::parse("mode,equibiaxial\nstretch,nominal_stress_pa\n0.8,-3e4\n", "c.csv").unwrap();
        assert_eq!((d.mode, d.points[0].stress), (Mode::Equibiaxial, -3e4));
    }

    #[test]
    fn errors_name_the_line() {
        let (line, reason) = csv_error("# c\nmode,biaxial\nstretch,nominal_stress_pa\n1.1,1\n");
        assert_eq!(line, 2);
        assert!(reason.contains("unknown mode `biaxial`"), "{reason}");

        let (line, reason) = csv_error("uniaxial\n");
        assert_eq!(line, 1);
        assert!(reason.contains("expected `mode,uniaxial`"), "{reason}");

        let (line, reason) = csv_error("mode,uniaxial\n# units\nstretch,stress_psi\n");
        assert_eq!(line, 3);
        assert!(reason.contains("second column `stress_psi`"), "{reason}");

        let (line, reason) = csv_error("mode,uniaxial\nlambda,nominal_stress_pa\n");
        assert_eq!(line, 2);
        assert!(reason.contains("first column `lambda`"), "{reason}");

        let (line, reason) = csv_error("mode,uniaxial\nstretch,nominal_stress_pa\n1.1,5\n\n1.2,abc\n");
        assert_eq!(line, 5);
        assert!(reason.contains("stress `abc` is not a finite number"), "{reason}");

        let (line, reason) = csv_error("mode,uniaxial\nstretch,nominal_stress_pa\n1.1,5,7\n");
        assert_eq!(line, 3);
        assert!(reason.contains("expected two values"), "{reason}");

        let (line, reason) = csv_error("mode,uniaxial\nstrain,nominal_stress_pa\n-1.5,5\n");
        assert_eq!(line, 3);
        assert!(reason.contains("not positive"), "{reason}");

        let (line, reason) = csv_error("mode,uniaxial\nstretch,nominal_stress_pa\n1.2,NaN\n");
        assert_eq!(line, 3);
        assert!(reason.contains("`NaN` is not a finite number"), "{reason}");

        let (line, reason) = csv_error("mode,uniaxial\nstretch,nominal_stress_pa\n# nothing\n");
        assert_eq!(line, 2);
        assert!(reason.contains("no data rows"), "{reason}");

        let (_, reason) = csv_error("# only comments\n");
        assert!(reason.contains("empty file"), "{reason}");
        let e = TestData::parse("mode,uniaxial\nstretch,x\n", "dir/t.csv").unwrap_err().to_string();
        assert!(e.starts_with("dir/t.csv, line 2:"), "{e}");
    }

    #[test]
    fn missing_file_names_it() {
        let e = TestData::read(Path::new("/nonexistent/tetfem-fit.csv")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/tetfem-fit.csv"), "{e}");
    }
}
