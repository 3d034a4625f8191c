//! Reports a reader can hand on: figures as `NAME.svg` and `NAME.png` (plotters; text in Noto
//! Sans from the `notosans` crate, so no system font is needed) and one self-contained HTML page
//! per run, for the sensor ([`sensor_page`]) and for the N-theodolite system ([`ntheo_page`]).
//!
//! Every file a report writes goes through [`write_output`].

use std::path::{Path, PathBuf};

use anyhow::Context;
use sha2::Digest as _;

pub mod figure;
pub mod html;
pub mod ntheo;
pub mod ntheo_page;
pub mod sensor;
pub mod sensor_page;

pub use figure::Rendered;

/// Writes `bytes` to `path` atomically ([`crate::output::write`]), creating its directory,
/// naming the file in the error. The command claimed `path` first ([`Report::write`]).
pub fn write_output(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    create_parent(path)?;
    crate::output::write(path, bytes)
}

fn create_parent(path: &Path) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    Ok(())
}

/// The files [`write_figures`] writes for `figures` into `dir`.
fn figure_paths(dir: &Path, figures: &[Rendered]) -> Vec<PathBuf> {
    figures
        .iter()
        .flat_map(|figure| ["svg", "png"].map(|ext| dir.join(format!("{}.{ext}", figure.name))))
        .collect()
}

/// Writes every figure into `dir` as `NAME.svg` and `NAME.png`; returns the paths written.
pub fn write_figures(dir: &Path, figures: &[Rendered]) -> anyhow::Result<Vec<PathBuf>> {
    let written = figure_paths(dir, figures);
    for (figure, pair) in figures.iter().zip(written.chunks(2)) {
        write_output(&pair[0], figure.svg.as_bytes())?;
        write_output(&pair[1], &figure.png)?;
    }
    Ok(written)
}

/// A report: its figures and its page.
pub trait Report {
    /// Draws every figure.
    fn figures(&self) -> anyhow::Result<Vec<Rendered>>;

    /// The page, with `figures` (from [`Report::figures`]).
    fn html(&self, figures: &[Rendered]) -> String;

    /// Draws the figures once and writes them into the directory `plots` (as SVG and PNG) and
    /// the page to `html`, each if given; returns the paths written. Before writing any, every
    /// output is claimed ([`crate::output::Outputs::claim`]): none may be one of `inputs`, be
    /// written by another process, or exist without `force`.
    fn write(
        &self,
        plots: Option<&Path>,
        html: Option<&Path>,
        inputs: &[&Path],
        force: bool,
    ) -> anyhow::Result<Vec<PathBuf>> {
        let figures = self.figures()?;
        let mut outputs = plots.map_or_else(Vec::new, |dir| figure_paths(dir, &figures));
        outputs.extend(html.map(Path::to_owned));
        for path in &outputs {
            create_parent(path)?;
        }
        let claimed: Vec<&Path> = outputs.iter().map(PathBuf::as_path).collect();
        let _outputs = crate::output::Outputs::claim(&claimed, inputs, force)?;
        let mut written = match plots {
            Some(dir) => write_figures(dir, &figures)?,
            None => Vec::new(),
        };
        if let Some(path) = html {
            write_output(path, self.html(&figures).as_bytes())?;
            written.push(path.to_owned());
        }
        Ok(written)
    }
}

/// Which tool wrote a report, when, and from what command line.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Provenance {
    /// `tscal` and its version.
    pub tool: String,
    /// When, UTC, `YYYY-MM-DD HH:MM`; from `SOURCE_DATE_EPOCH` when that is set (reproducible
    /// reports), else the clock.
    pub date_utc: String,
    /// The command line.
    pub command: String,
}

impl Provenance {
    /// This process's.
    pub fn now() -> Self {
        let seconds = std::env::var("SOURCE_DATE_EPOCH")
            .ok()
            .and_then(|s| s.trim().parse::<u64>().ok())
            .unwrap_or_else(|| {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs())
            });
        Self {
            tool: format!("tscal {}", env!("CARGO_PKG_VERSION")),
            date_utc: utc_date(seconds),
            // The program by its name, not the path it was started from.
            command: std::env::args()
                .enumerate()
                .map(|(k, arg)| match k {
                    0 => Path::new(&arg)
                        .file_name()
                        .map_or(arg.clone(), |n| n.to_string_lossy().into_owned()),
                    _ => arg,
                })
                .collect::<Vec<_>>()
                .join(" "),
        }
    }

    /// The page's last section: the tool, the date and the command line.
    pub fn section(&self, page: &mut html::Page) {
        page.section("provenance", "Tool");
        page.definitions(
            "tool",
            &[
                ("tool".to_owned(), self.tool.clone()),
                ("date (UTC)".to_owned(), self.date_utc.clone()),
                ("command".to_owned(), self.command.clone()),
            ],
        );
    }

    /// The line a page shows under its title.
    pub fn line(&self) -> String {
        format!("{}, {} UTC: {}", self.tool, self.date_utc, self.command)
    }
}

/// `YYYY-MM-DD HH:MM` of a Unix time (the proleptic Gregorian calendar; days from the epoch
/// to civil dates by Hinnant's algorithm).
fn utc_date(seconds: u64) -> String {
    let days = (seconds / 86_400) as i64;
    let minutes = (seconds % 86_400) / 60;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}",
        minutes / 60,
        minutes % 60
    )
}

/// A file a report is about: where it is, its size and its content hash.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct FileIdentity {
    /// The path as given.
    pub path: String,
    /// Its size, bytes.
    pub bytes: u64,
    /// SHA-256 of its content, hex.
    pub sha256: String,
}

impl FileIdentity {
    /// Reads `path` and hashes it.
    pub fn of(path: &Path) -> anyhow::Result<Self> {
        let content = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let digest = sha2::Sha256::digest(&content);
        Ok(Self {
            path: path.display().to_string(),
            bytes: content.len() as u64,
            sha256: digest.iter().fold(String::new(), |mut s, b| {
                use std::fmt::Write as _;
                let _ = write!(s, "{b:02x}");
                s
            }),
        })
    }

    /// One line: path, size and hash.
    pub fn line(&self) -> String {
        format!(
            "{} ({} bytes, SHA-256 {})",
            self.path, self.bytes, self.sha256
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unix_times_become_utc_dates() {
        assert_eq!(utc_date(0), "1970-01-01 00:00");
        // 2000-02-29 12:34 UTC, a leap day in a year divisible by 400.
        assert_eq!(utc_date(951_827_640), "2000-02-29 12:34");
        // 2026-12-21 21:05 UTC.
        assert_eq!(utc_date(1_797_887_100), "2026-12-21 21:05");
    }

    #[test]
    fn a_file_is_identified_by_its_sha256() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("abc.txt");
        write_output(&path, b"abc").expect("written");
        let id = FileIdentity::of(&path).expect("hashed");
        assert_eq!(id.bytes, 3);
        // FIPS 180-2, appendix B.1: SHA-256("abc").
        assert_eq!(
            id.sha256,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
